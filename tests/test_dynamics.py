import numpy as np
import pytest

from minigps.dynamics import (DynamicsPrior, fit_dynamics, fit_linear_gaussian, fit_prior, initial_state,
                              step_prior)
from minigps.gmm import GMM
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
                           max_iter=50)
        cold.append(first.info["iterations"])
        warm.append(second.info["iterations"])
        assert second.info["converged"]
    print(f"\nEM iterations: cold {cold}, warm {warm}")
    assert max(warm) <= 10 and sum(warm) < 0.5 * sum(cold)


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


def test_bad_input_names_the_argument():
    rng = np.random.default_rng(8)
    A, B, c = system(rng)
    X, U = rollouts(rng, A, B, c, 20)
    prior = fit_prior(X, U, rng)
    bad = X.copy()
    bad[0, 3, 2] = np.nan
    for call, name in [
        (lambda: fit_dynamics(bad, U), "X"),
        (lambda: fit_dynamics(np.inf * X, U), "X"),
        (lambda: fit_dynamics(X[:, :, 0], U), "X"),
        (lambda: fit_dynamics(X[:, :1], U[:, :1]), "X"),
        (lambda: fit_dynamics(X, U[:, :-1]), "U"),
        (lambda: fit_dynamics(X, U[:5]), "U"),
        (lambda: fit_dynamics(X, U, reg=-1.0), "reg"),
        (lambda: fit_dynamics(X[:, :, :5], U, prior), "dX"),
        (lambda: fit_prior(bad, U, rng), "X"),
        (lambda: fit_prior(X, U, rng, max_clusters=0), "max_clusters"),
        (lambda: fit_prior(X, U, rng, min_points_per_cluster=0), "min_points_per_cluster"),
        (lambda: fit_prior(X, U, rng, strength=0.0), "strength"),
        (lambda: fit_prior(X[:, :, :5], U, rng, init=prior), "init"),
        (lambda: initial_state(bad[:, 3]), "X0"),
        (lambda: initial_state(X[:, 0, :5], prior), "X0"),
        (lambda: DynamicsPrior(prior.gmm, DX + 1, DU, prior.x0_mean, prior.x0_cov), "gmm"),
        (lambda: DynamicsPrior(prior.gmm, DX, DU, prior.x0_mean, -prior.x0_cov), "x0_cov"),
    ]:
        with pytest.raises(ValueError, match=name):
            call()
    with pytest.raises(TypeError, match="prior"):
        fit_dynamics(X, U, prior.gmm)
    with pytest.raises(TypeError, match="rng"):
        fit_prior(X, U, 0)
