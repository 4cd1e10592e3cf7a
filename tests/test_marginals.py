"""Marginals, expected cost and KL against Monte Carlo estimates from 2*10^4 rollouts."""
import numpy as np
import pytest

from minigps.linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from minigps.marginals import expected_cost, forward, kl_divergence, state_factors
from problems import random_controller, random_cost, random_dynamics, rollouts

N = 20000


@pytest.fixture(scope="module")
def problem():
    rng = np.random.default_rng(3)
    dyn = random_dynamics(rng, T=15)
    controller = random_controller(rng, T=15)
    X, U = rollouts(controller, dyn, N, np.random.default_rng(4))
    return dyn, controller, np.concatenate([X, U], axis=2)


def test_marginal_means_and_covariances_match_monte_carlo(problem):
    dyn, controller, Z = problem
    mu, Sigma = forward(controller, dyn)
    sd = np.sqrt(np.diagonal(Sigma, axis1=1, axis2=2))
    z_mean = Z.mean(0)
    # each mean within 4.5 standard errors
    assert np.all(np.abs(z_mean - mu) < 4.5 * sd / np.sqrt(N))
    # covariances: the standard error of a covariance entry is about sqrt((s_ii s_jj + s_ij^2) / N)
    emp = np.einsum("nti,ntj->tij", Z - z_mean, Z - z_mean) / (N - 1)
    se = np.sqrt((np.einsum("ti,tj->tij", sd ** 2, sd ** 2) + Sigma ** 2) / N)
    assert np.all(np.abs(emp - Sigma) < 5 * se)


def test_expected_cost_matches_monte_carlo(problem):
    dyn, controller, Z = problem
    cost = random_cost(np.random.default_rng(5), T=15)
    analytic = expected_cost(*forward(controller, dyn), cost)
    per_rollout = cost(Z)  # (N, T)
    mc, se = per_rollout.mean(0), per_rollout.std(0) / np.sqrt(N)
    assert np.all(np.abs(analytic - mc) < 4.5 * se)
    total = per_rollout.sum(1)
    assert abs(analytic.sum() - total.mean()) < 4.5 * total.std() / np.sqrt(N)


def log_prob(controller, X, U):
    """log p(u_t | x_t) for samples: (N, T)."""
    d = U - (np.einsum("tux,ntx->ntu", controller.K, X) + controller.k)
    y = np.linalg.solve(controller.chol_C[None], d[..., None])[..., 0]
    return -0.5 * (y ** 2).sum(-1) - 0.5 * controller.logdet_C - 0.5 * controller.dU * np.log(2 * np.pi)


def test_kl_matches_monte_carlo(problem):
    dyn, new, Z = problem
    old = random_controller(np.random.default_rng(6), T=15, scale=0.2, var=0.8)
    X, U = Z[..., :4], Z[..., 4:]
    ratio = log_prob(new, X, U) - log_prob(old, X, U)  # log p(tau)/p_old(tau), shared dynamics cancel
    analytic = kl_divergence(new, old, dyn)
    assert np.all(np.abs(analytic - ratio.mean(0)) < 4.5 * ratio.std(0) / np.sqrt(N))
    total = ratio.sum(1)
    assert abs(analytic.sum() - total.mean()) < 4.5 * total.std() / np.sqrt(N)


def test_kl_of_a_controller_with_itself_is_zero(problem):
    dyn, controller, _ = problem
    assert np.allclose(kl_divergence(controller, controller, dyn), 0.0, atol=1e-10)


def test_state_factors_from_given_marginals_are_those_it_computes(problem):
    """Passing forward's marginals (as the learning loop does, to run the forward pass once) gives
    the same factors bit for bit; marginals of another shape are refused by name."""
    dyn, controller, _ = problem
    own = state_factors(controller, dyn)
    given = state_factors(controller, dyn, forward(controller, dyn))
    for a, b in zip(own[:2], given[:2]):
        np.testing.assert_array_equal(a, b)
    assert own[2:] == given[2:] == (controller.T, "")
    L = own[1]  # and they are the covariance's factors
    np.testing.assert_allclose(L @ np.swapaxes(L, 1, 2), forward(controller, dyn)[1][:, :controller.dX, :controller.dX],
                               rtol=1e-9, atol=1e-9)
    mu, Sigma = forward(controller, dyn)
    with pytest.raises(ValueError, match="marginals must be"):
        state_factors(controller, dyn, (mu[:-1], Sigma[:-1]))


def test_mismatched_controller_and_dynamics_are_rejected(problem):
    dyn, controller, _ = problem
    short = LinearGaussianController(controller.K[:5], controller.k[:5], controller.C[:5])
    with pytest.raises(ValueError, match="does not match dynamics"):
        forward(short, dyn)


def test_controller_validation_names_the_argument():
    K, k, C = np.zeros((3, 2, 4)), np.zeros((3, 2)), np.repeat(np.eye(2)[None], 3, 0)
    with pytest.raises(ValueError, match="k must have shape"):
        LinearGaussianController(K, np.zeros((3, 3)), C)
    with pytest.raises(ValueError, match="K contains NaN"):
        LinearGaussianController(np.full_like(K, np.nan), k, C)
    bad = C.copy()
    bad[1] = np.diag([1.0, -1.0])
    with pytest.raises(ValueError, match=r"C must be positive definite at index \(1,\)"):
        LinearGaussianController(K, k, bad)
    with pytest.raises(TypeError, match="rng must be a numpy.random.Generator"):
        LinearGaussianController(K, k, C).act(0, np.zeros(4), rng=0)


def test_dynamics_validation_names_the_argument():
    F, f = np.zeros((3, 4, 6)), np.zeros((3, 4))
    noise, mu0, S0 = np.repeat(np.eye(4)[None], 3, 0), np.zeros(4), np.eye(4)
    LinearGaussianDynamics(F, f, noise, mu0, S0)  # valid
    with pytest.raises(ValueError, match="F must have shape"):
        LinearGaussianDynamics(np.zeros((3, 4, 4)), f, noise, mu0, S0)
    bad = noise.copy()
    bad[2] = -np.eye(4)
    with pytest.raises(ValueError, match="noise must be positive semi-definite"):
        LinearGaussianDynamics(F, f, bad, mu0, S0)
    with pytest.raises(ValueError, match="Sigma0 must be positive semi-definite"):
        LinearGaussianDynamics(F, f, noise, mu0, -S0)
    with pytest.raises(ValueError, match="mu0 contains NaN"):
        LinearGaussianDynamics(F, f, noise, np.full(4, np.inf), S0)
