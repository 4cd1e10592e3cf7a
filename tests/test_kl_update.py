import numpy as np
import pytest

from minigps.kl_update import kl_update, neg_log_prob
from minigps.linear_gaussian import LinearGaussianController
from minigps.lqr import backward
from minigps.marginals import expected_cost, forward, kl_divergence
from minigps.quadratic import QuadraticCost
from problems import point_mass, random_controller, random_cost, random_dynamics


def problems(n=6):
    for seed in range(n):
        rng = np.random.default_rng(100 + seed)
        yield random_dynamics(rng), random_cost(rng), random_controller(rng, var=1.0)


def test_neg_log_prob_is_the_gaussian_log_density():
    rng = np.random.default_rng(0)
    c = random_controller(rng, T=3)
    q = neg_log_prob(c)
    z = rng.standard_normal((3, 6))
    x, u = z[:, :4], z[:, 4:]
    for t in range(3):
        d = u[t] - c.K[t] @ x[t] - c.k[t]
        want = 0.5 * d @ np.linalg.solve(c.C[t], d) + 0.5 * np.log(np.linalg.det(2 * np.pi * c.C[t]))
        assert np.isclose(q(z)[t], want)


@pytest.mark.parametrize("epsilon", [0.1, 1.0, 5.0, 20.0])
def test_achieved_kl_is_within_ten_percent_of_epsilon(epsilon):
    passes = []
    for dyn, cost, prev in problems():
        new, info = kl_update(prev, dyn, cost, epsilon)
        kl = kl_divergence(new, prev, dyn).sum()
        assert info.converged and info.constraint_active
        assert abs(kl - epsilon) < 0.1 * epsilon
        assert np.isclose(kl, info.kl)
        passes.append(info.passes)
    print(f"epsilon={epsilon}: backward passes per update (cold start, eta=1) {passes}, median {np.median(passes)}")
    assert np.median(passes) <= 6


def test_warm_started_updates_need_few_passes():
    passes = []
    for dyn, cost, prev in problems():
        eta = 1.0
        for _ in range(6):
            prev, info = kl_update(prev, dyn, cost, 2.0, eta=eta)
            eta = info.eta
            passes.append(info.passes)
    print(f"warm-started passes {passes}, median {np.median(passes)}")
    assert np.median(passes) <= 5


def test_cost_decreases_as_epsilon_grows():
    dyn, cost, prev = next(problems())
    costs = [expected_cost(*forward(kl_update(prev, dyn, cost, eps)[0], dyn), cost).sum() for eps in (0.5, 2, 8, 32)]
    assert all(a > b for a, b in zip(costs, costs[1:]))
    assert costs[0] < expected_cost(*forward(prev, dyn), cost).sum()


def test_huge_epsilon_gives_the_unconstrained_max_entropy_controller():
    for dyn, cost, prev in problems(3):
        lqr, _ = backward(dyn, cost)
        # nu = 1: the maximum-entropy objective; its unconstrained optimum is N(K, k, Q_uu^-1)
        new, info = kl_update(prev, dyn, cost, 1e6, nu=1.0)
        assert info.eta == 0.0 and not info.constraint_active
        for a, b in ((new.K, lqr.K), (new.k, lqr.k), (new.C, lqr.C)):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
        # nu = 0 (the paper's problem): the mean controller becomes LQR's as eta -> 0
        new, info = kl_update(prev, dyn, cost, 1e6)
        assert not info.constraint_active
        np.testing.assert_allclose(new.K, lqr.K, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(new.k, lqr.k, rtol=1e-5, atol=1e-6)


def test_tiny_epsilon_barely_moves_the_controller():
    for dyn, cost, prev in problems(3):
        new, info = kl_update(prev, dyn, cost, 1e-6)
        assert abs(info.kl - 1e-6) < 1e-7
        assert np.abs(new.k - prev.k).max() < 1e-2 * (1 + np.abs(prev.k).max())
        assert np.abs(new.K - prev.K).max() < 1e-2 * (1 + np.abs(prev.K).max())
        assert np.abs(new.C - prev.C).max() < 1e-2 * np.abs(prev.C).max()


def test_non_convex_cost_recovers_by_raising_eta():
    """Q_uu is indefinite for small eta (concave in u); the update must find a PD eta, not NaN."""
    dyn = point_mass(T=20)
    C = np.zeros((20, 6, 6))
    C[:, :2, :2] = np.eye(2)
    C[:, 4:, 4:] = -0.5 * np.eye(2)
    cost = QuadraticCost(C, np.zeros((20, 6)), np.zeros(20))
    prev = LinearGaussianController.constant(20, np.zeros((2, 4)), np.zeros(2), np.eye(2))
    new, info = kl_update(prev, dyn, cost, 1.0, eta=1e-3)
    assert any(np.isinf(kl) for _, kl in info.trace)  # it did meet a non-PD Q_uu on the way
    assert info.converged and abs(info.kl - 1.0) < 0.1
    assert np.all(np.isfinite(new.K)) and np.all(np.isfinite(new.C))


@pytest.mark.parametrize("epsilon", [0.0, -1.0, np.nan, np.inf])
def test_impossible_epsilon_is_rejected(epsilon):
    dyn, cost, prev = next(problems())
    with pytest.raises(ValueError, match="epsilon must be a finite number > 0"):
        kl_update(prev, dyn, cost, epsilon)


def test_bad_arguments_name_themselves():
    dyn, cost, prev = next(problems())
    with pytest.raises(TypeError, match="prev must be"):
        kl_update("controller", dyn, cost, 1.0)
    with pytest.raises(ValueError, match="nu must be"):
        kl_update(prev, dyn, cost, 1.0, nu=-1)
    with pytest.raises(ValueError, match="eta must be"):
        kl_update(prev, dyn, cost, 1.0, eta=np.nan)
