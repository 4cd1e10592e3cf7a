import numpy as np
import pytest

from minigps.dynamics import (DynamicsPrior, fit_dynamics, fit_linear_gaussian, fit_prior, initial_state,
                              step_prior)
from minigps.gmm import GMM, log_density
from minigps.linear_gaussian import LinearGaussianDynamics

DX, DU, T = 10, 3, 20


def system(rng, dX=DX, dU=DU, T=T):
    """A time-varying linear system x_{t+1} = A_t x_t + B u_t + c_t, A_t varying smoothly."""
    A0 = np.eye(dX) + 0.1 * rng.standard_normal((dX, dX)) / np.sqrt(dX)
    A1 = 0.1 * rng.standard_normal((dX, dX)) / np.sqrt(dX)
    A = np.array([A0 + np.sin(np.pi * t / T) * A1 for t in range(T - 1)])
    B = rng.standard_normal((dX, dU)) / np.sqrt(dX)
    return A, B, 0.1 * rng.standard_normal((T - 1, dX))


def rollouts(rng, A, B, c, N, noise=0.01):
    """N trajectories under random actions u ~ N(0, I) from x0 ~ N(1, 0.3^2 I)."""
    dX, dU = B.shape
    X, U = np.zeros((N, len(A) + 1, dX)), rng.standard_normal((N, len(A) + 1, dU))
    X[:, 0] = 1.0 + 0.3 * rng.standard_normal((N, dX))
    for t in range(len(A)):
        X[:, t + 1] = X[:, t] @ A[t].T + U[:, t] @ B.T + c[t] + noise * rng.standard_normal((N, dX))
    return X, U


def error(dyn, A, B):
    """Mean over steps of ||F_t - [A_t B]|| relative to ||[A_t B]||."""
    F = np.concatenate([A, np.repeat(B[None], len(A), 0)], axis=2)
    return np.mean(np.linalg.norm(dyn.F - F, axis=(1, 2)) / np.linalg.norm(F, axis=(1, 2)))


def test_regression_recovers_a_time_varying_system_as_N_grows():
    rng = np.random.default_rng(0)
    A, B, c = system(rng)
    errors = []
    for N in (20, 100, 1000):
        dyn = fit_dynamics(*rollouts(rng, A, B, c, N))
        assert isinstance(dyn, LinearGaussianDynamics) and dyn.F.shape == (T - 1, DX, DX + DU)
        errors.append(error(dyn, A, B))
    print("regression error for N = 20, 100, 1000:", np.round(errors, 4))
    assert errors[0] > errors[1] > errors[2] and errors[2] < 0.01
    np.testing.assert_allclose(dyn.f, c, atol=0.02)
    np.testing.assert_allclose(dyn.noise, np.broadcast_to(1e-4 * np.eye(DX), dyn.noise.shape), atol=2e-5)
    np.testing.assert_allclose(fit_linear_gaussian(*rollouts(rng, A, B, c, 30)).F, dyn.F, atol=0.1)


def test_regression_is_defined_with_fewer_samples_than_dimensions():
    rng = np.random.default_rng(1)
    A, B, c = system(rng)
    for N in (1, 2, 5):
        X, U = rollouts(rng, A, B, c, N)
        dyn = fit_dynamics(X, U)
        assert np.all(np.isfinite(dyn.F)) and np.all(np.isfinite(dyn.noise))
        # it interpolates the samples it was given
        pred = np.einsum("tij,ntj->nti", dyn.F, np.concatenate([X[:, :-1], U[:, :-1]], axis=2)) + dyn.f
        np.testing.assert_allclose(pred, X[:, 1:], atol=1e-3)


def test_gmm_prior_beats_regression_with_fewer_samples_than_states():
    rng = np.random.default_rng(2)
    A, B, c = system(rng)
    prior = fit_prior(*rollouts(rng, A, B, c, 20), rng)  # earlier iterations: 20 trajectories
    assert isinstance(prior, DynamicsPrior) and prior.gmm.K == 20 * (T - 1) // 40
    X, U = rollouts(rng, A, B, c, 5)  # the current iteration: N = 5 < dX = 10
    e_reg, e_prior = error(fit_dynamics(X, U), A, B), error(fit_dynamics(X, U, prior), A, B)
    print(f"\nN=5, dX={DX}: relative error of F, regression {e_reg:.3f}, GMM prior {e_prior:.3f}")
    assert e_prior < 0.3 * e_reg and e_prior < 0.25
    # with plenty of samples the data dominates the prior
    X, U = rollouts(rng, A, B, c, 500)
    assert abs(error(fit_dynamics(X, U, prior), A, B) - error(fit_dynamics(X, U), A, B)) < 0.01


def test_prior_from_a_similar_system_still_helps():
    rng = np.random.default_rng(3)
    A, B, c = system(rng)
    A_old = A + 0.02 * rng.standard_normal(A.shape)  # the dynamics a few iterations ago
    prior = fit_prior(*rollouts(rng, A_old, B, c, 20), rng)
    X, U = rollouts(rng, A, B, c, 5)
    assert error(fit_dynamics(X, U, prior), A, B) < 0.3 * error(fit_dynamics(X, U), A, B)


def test_step_prior_moments():
    rng = np.random.default_rng(4)
    A, B, c = system(rng)
    prior = fit_prior(*rollouts(rng, A, B, c, 20), rng)
    X, U = rollouts(rng, A, B, c, 5)
    mu, Sigma = step_prior(prior, X, U)
    assert mu.shape == (T - 1, 2 * DX + DU) and Sigma.shape == (T - 1, 2 * DX + DU, 2 * DX + DU)
    np.linalg.cholesky(Sigma)
    # a prior with one cluster gives back that cluster
    g = prior.gmm
    one = DynamicsPrior(GMM([1.0], g.means[:1], g.covariances[:1]), DX, DU, prior.x0_mean, prior.x0_cov)
    mu1, Sigma1 = step_prior(one, X, U)
    np.testing.assert_allclose(mu1, np.broadcast_to(g.means[0], mu1.shape))
    np.testing.assert_allclose(Sigma1, np.broadcast_to(g.covariances[0], Sigma1.shape), atol=1e-12)


def test_warm_started_prior_needs_few_em_iterations():
    cold, warm = [], []
    for seed in range(3):
        rng = np.random.default_rng(seed)
        A, B, c = system(rng)
        X, U = rollouts(rng, A, B, c, 20)
        first = fit_prior(X, U, rng, tol=1e-4, reg=1e-6, max_iter=50, kmeans_iter=0)  # EM to convergence, from seeds
        X2, U2 = rollouts(rng, A, B, c, 5)  # next iteration: drop the 5 oldest, add 5 new
        second = fit_prior(np.concatenate([X[5:], X2]), np.concatenate([U[5:], U2]), rng, init=first, tol=1e-4, reg=1e-6,
                           warm_iter=50)
        cold.append(first.info["iterations"])
        warm.append(second.info["iterations"])
        assert second.info["converged"]
    print(f"\nEM iterations: cold {cold}, warm {warm}")
    assert max(warm) <= 10 and sum(warm) < 0.5 * sum(cold)


def test_prior_em_is_short_and_deterministic_given_the_rng():
    rng = np.random.default_rng(5)
    A, B, c = system(rng)
    X, U = rollouts(rng, A, B, c, 25)
    cold = fit_prior(X[:20], U[:20], np.random.default_rng(1))
    again = fit_prior(X[:20], U[:20], np.random.default_rng(1))
    warm = fit_prior(X[5:], U[5:], np.random.default_rng(2), init=cold)
    assert 1 <= cold.info["iterations"] <= 3 and warm.info["iterations"] == 1
    for a, b in ((cold.gmm.means, again.gmm.means), (cold.gmm.covariances, again.gmm.covariances)):
        np.testing.assert_array_equal(a, b)
    # the warm step moved the clusters towards the new window's points: its likelihood is higher
    P = np.concatenate([X[5:, :-1], U[5:, :-1], X[5:, 1:]], axis=2).reshape(-1, 2 * DX + DU)
    assert log_density(warm.gmm, P).mean() > log_density(cold.gmm, P).mean()


def test_zero_variance_state_dimension_gives_finite_dynamics():
    rng = np.random.default_rng(6)
    A, B, c = system(rng)
    A[:, 0, :], A[:, :, 0], B[0], c[:, 0] = 0.0, 0.0, 0.0, 0.0  # x[0] stays 0 after t = 0
    X, U = rollouts(rng, A, B, c, 20)
    X[:, :, 0] = 0.0
    prior = fit_prior(X, U, rng)
    dyn = fit_dynamics(X[:5], U[:5], prior)
    for a in (dyn.F, dyn.f, dyn.noise, dyn.mu0, dyn.Sigma0):
        assert np.all(np.isfinite(a))
    np.linalg.cholesky(dyn.Sigma0)


def test_initial_state():
    rng = np.random.default_rng(7)
    mu, L = rng.standard_normal(DX), rng.standard_normal((DX, DX)) / 3
    X0 = mu + rng.standard_normal((20000, DX)) @ L.T
    m, S = initial_state(X0)
    np.testing.assert_allclose(m, mu, atol=0.05)
    np.testing.assert_allclose(S, L @ L.T, atol=0.05)
    # few samples, or a deterministic reset: still positive definite
    for X0 in (X0[:3], np.tile(mu, (4, 1)), X0[:1]):
        m, S = initial_state(X0)
        np.linalg.cholesky(S)
        np.testing.assert_allclose(S, S.T)
    # with a prior: NIW posterior normalised by N + strength (not the prior simply added)
    A, B, c = system(rng)
    prior = fit_prior(*rollouts(rng, A, B, c, 20), rng)
    m, S = initial_state(prior.x0_mean[None], prior)  # one sample at the prior's mean
    np.testing.assert_allclose(m, prior.x0_mean)
    np.testing.assert_allclose(S, prior.x0_cov / 2, rtol=1e-4)
    dyn = fit_dynamics(*rollouts(rng, A, B, c, 5), prior)
    np.linalg.cholesky(dyn.Sigma0)
    np.testing.assert_allclose(dyn.mu0, 1.0, atol=0.4)


@pytest.mark.parametrize("N", [3, 5, 10])
@pytest.mark.parametrize("with_prior", [False, True], ids=["regression", "prior"])
def test_fit_does_not_depend_on_the_units_of_the_states(N, with_prior):
    # the same samples with the states in millimetres: F, f, noise in the new units, up to rounding
    rng = np.random.default_rng(9)
    A, B, c = system(rng)
    X_hist, U_hist = rollouts(rng, A, B, c, 20)
    X, U = X_hist[-N:], U_hist[-N:]
    X[:, 0] = 1.0  # a deterministic reset: no spread at t = 0
    fits = {}
    for k in (1.0, 1e3, 1e5):
        prior = fit_prior(k * X_hist, U_hist, np.random.default_rng(0)) if with_prior else None
        fits[k] = fit_dynamics(k * X, U, prior)
    for k in (1e3, 1e5):
        a, b = fits[1.0], fits[k]
        scale = np.r_[np.ones(DX), np.full(DU, k)]  # F_x is unitless, F_u is in state units per action
        np.testing.assert_allclose(b.F / scale, a.F, rtol=1e-6, atol=1e-9 * np.abs(a.F).max())
        np.testing.assert_allclose(b.f / k, a.f, rtol=1e-6, atol=1e-9 * np.abs(a.f).max())
        # (without a prior and N <= dX the noise is ~1e-11 of Var[x]: rounding, compared at that scale)
        np.testing.assert_allclose(b.noise / k**2, a.noise, rtol=1e-5, atol=1e-12 * X.var())
        np.testing.assert_allclose(b.Sigma0 / k**2, a.Sigma0, rtol=1e-5, atol=1e-8 * np.abs(a.Sigma0).max())


def test_noise_is_positive_semi_definite_when_samples_are_fitted_exactly():
    # N <= dX without a prior: the residual covariance is ~0 and rounding makes eigenvalues < 0;
    # they are clipped (the states are large, so the rounding is too)
    rng = np.random.default_rng(10)
    A, B, c = system(rng)
    for N in (2, 5, 10):
        X, U = rollouts(rng, A, B, c, N)
        dyn = fit_dynamics(1e3 * X, U)
        assert np.linalg.eigvalsh(dyn.noise).min() >= -1e-12 * np.abs(dyn.noise).max()
        pred = np.einsum("tij,ntj->nti", dyn.F, np.concatenate([1e3 * X[:, :-1], U[:, :-1]], axis=2)) + dyn.f
        np.testing.assert_allclose(pred, 1e3 * X[:, 1:], atol=1.0)  # mm: it still interpolates


def _bad_cases():
    rng = np.random.default_rng(8)
    A, B, c = system(rng)
    X, U = rollouts(rng, A, B, c, 20)
    prior = fit_prior(X, U, rng)
    other = fit_prior(X[:, :, :5], U, rng)
    nan = X.copy()
    nan[0, 3, 2] = np.nan
    g = prior.gmm
    cases = {
        "fit_dynamics_X_nan": (lambda: fit_dynamics(nan, U), ValueError, "X"),
        "fit_dynamics_X_inf": (lambda: fit_dynamics(np.inf * X, U), ValueError, "X"),
        "fit_dynamics_X_2d": (lambda: fit_dynamics(X[:, :, 0], U), ValueError, "X"),
        "fit_dynamics_X_one_step": (lambda: fit_dynamics(X[:, :1], U[:, :1]), ValueError, "X"),
        "fit_dynamics_X_empty": (lambda: fit_dynamics(X[:0], U[:0]), ValueError, "X"),
        "fit_dynamics_X_strings": (lambda: fit_dynamics("X", U), ValueError, "X"),
        "fit_dynamics_U_short": (lambda: fit_dynamics(X, U[:, :-1]), ValueError, "U"),
        "fit_dynamics_U_fewer": (lambda: fit_dynamics(X, U[:5]), ValueError, "U"),
        "fit_dynamics_U_no_actions": (lambda: fit_dynamics(X, U[:, :, :0]), ValueError, "U"),
        "fit_dynamics_U_nan": (lambda: fit_dynamics(X, np.where(U > 2, np.nan, U)), ValueError, "U"),
        "fit_dynamics_reg_negative": (lambda: fit_dynamics(X, U, reg=-1.0), ValueError, "reg"),
        "fit_dynamics_reg_nan": (lambda: fit_dynamics(X, U, reg=np.nan), ValueError, "reg"),
        "fit_dynamics_prior_dX": (lambda: fit_dynamics(X[:, :, :5], U, prior), ValueError, "dX"),
        "fit_dynamics_prior_dU": (lambda: fit_dynamics(X, U[:, :, :2], prior), ValueError, "dU"),
        "fit_dynamics_prior_gmm": (lambda: fit_dynamics(X, U, prior.gmm), TypeError, "prior"),
        "fit_dynamics_prior_dict": (lambda: fit_dynamics(X, U, {"gmm": g}), TypeError, "prior"),
        "fit_linear_gaussian_X_nan": (lambda: fit_linear_gaussian(nan, U), ValueError, "X"),
        "fit_linear_gaussian_reg_zero": (lambda: fit_linear_gaussian(X, U, reg=0.0), ValueError, "reg"),
        "fit_prior_X_nan": (lambda: fit_prior(nan, U, rng), ValueError, "X"),
        "fit_prior_U_shape": (lambda: fit_prior(X, U[:, 1:], rng), ValueError, "U"),
        "fit_prior_rng_int": (lambda: fit_prior(X, U, 0), TypeError, "rng"),
        "fit_prior_rng_none": (lambda: fit_prior(X, U, None), TypeError, "rng"),
        "fit_prior_max_clusters_zero": (lambda: fit_prior(X, U, rng, max_clusters=0), ValueError, "max_clusters"),
        "fit_prior_max_clusters_float": (lambda: fit_prior(X, U, rng, max_clusters=2.5), ValueError, "max_clusters"),
        "fit_prior_min_points_zero": (lambda: fit_prior(X, U, rng, min_points_per_cluster=0), ValueError,
                                      "min_points_per_cluster"),
        "fit_prior_strength_zero": (lambda: fit_prior(X, U, rng, strength=0.0), ValueError, "strength"),
        "fit_prior_strength_inf": (lambda: fit_prior(X, U, rng, strength=np.inf), ValueError, "strength"),
        "fit_prior_reg_zero": (lambda: fit_prior(X, U, rng, reg=0.0), ValueError, "reg"),
        "fit_prior_tol_negative": (lambda: fit_prior(X, U, rng, tol=-1e-3), ValueError, "tol"),
        "fit_prior_max_iter_negative": (lambda: fit_prior(X, U, rng, max_iter=-1), ValueError, "max_iter"),
        "fit_prior_kmeans_iter_float": (lambda: fit_prior(X, U, rng, kmeans_iter=0.5), ValueError, "kmeans_iter"),
        "fit_prior_warm_iter_zero": (lambda: fit_prior(X, U, rng, warm_iter=0), ValueError, "warm_iter"),
        "fit_prior_init_dimension": (lambda: fit_prior(X[:, :, :5], U, rng, init=prior), ValueError, "init"),
        "fit_prior_init_array": (lambda: fit_prior(X, U, rng, init=g.means), TypeError, "init"),
        "step_prior_not_a_prior": (lambda: step_prior(g, X, U), TypeError, "prior"),
        "step_prior_dX": (lambda: step_prior(other, X, U), ValueError, "dX"),
        "step_prior_X_nan": (lambda: step_prior(prior, nan, U), ValueError, "X"),
        "initial_state_X0_nan": (lambda: initial_state(nan[:, 3]), ValueError, "X0"),
        "initial_state_X0_1d": (lambda: initial_state(X[0, 0]), ValueError, "X0"),
        "initial_state_X0_empty": (lambda: initial_state(X[:0, 0]), ValueError, "X0"),
        "initial_state_prior_dX": (lambda: initial_state(X[:, 0, :5], prior), ValueError, "X0"),
        "initial_state_prior_gmm": (lambda: initial_state(X[:, 0], g), TypeError, "prior"),
        "initial_state_reg_zero": (lambda: initial_state(X[:, 0], reg=0.0), ValueError, "reg"),
        "initial_state_variances_shape": (lambda: initial_state(X[:, 0], variances=np.ones(3)), ValueError, "variances"),
        "DynamicsPrior_gmm_dimension": (lambda: DynamicsPrior(g, DX + 1, DU, prior.x0_mean, prior.x0_cov), ValueError,
                                        "gmm"),
        "DynamicsPrior_gmm_type": (lambda: DynamicsPrior(g.means, DX, DU, prior.x0_mean, prior.x0_cov), TypeError, "gmm"),
        "DynamicsPrior_dX_zero": (lambda: DynamicsPrior(g, 0, 2 * DX + DU, prior.x0_mean, prior.x0_cov), ValueError,
                                  "dX"),
        "DynamicsPrior_dU_float": (lambda: DynamicsPrior(g, DX, 3.5, prior.x0_mean, prior.x0_cov), ValueError, "dU"),
        "DynamicsPrior_x0_mean_shape": (lambda: DynamicsPrior(g, DX, DU, prior.x0_mean[:3], prior.x0_cov), ValueError,
                                        "x0_mean"),
        "DynamicsPrior_x0_cov_negative": (lambda: DynamicsPrior(g, DX, DU, prior.x0_mean, -prior.x0_cov), ValueError,
                                          "x0_cov"),
        "DynamicsPrior_x0_cov_asymmetric": (lambda: DynamicsPrior(g, DX, DU, prior.x0_mean,
                                                                  prior.x0_cov + np.triu(np.ones((DX, DX)), 1)),
                                            ValueError, "x0_cov"),
        "DynamicsPrior_strength_negative": (lambda: DynamicsPrior(g, DX, DU, prior.x0_mean, prior.x0_cov, -1.0),
                                            ValueError, "strength"),
    }
    return cases


BAD = _bad_cases()


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_names_the_argument(case):
    call, error, name = BAD[case]
    with pytest.raises(error, match=name):
        call()
