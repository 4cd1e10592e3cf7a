"""Guided policy search (Algorithm 1) and its pieces, on linear systems with known answers."""
import numpy as np
import pytest

from minigps import gps, mlp
from minigps.linear_gaussian import LinearGaussianController
from minigps.marginals import forward
from minigps.trajopt import Settings, initial_controller, sample
from problems import random_controller, random_dynamics
from test_trajopt import PointMass, quadratic_cost


def test_weighted_regression_recovers_a_known_linear_policy_exactly():
    rng = np.random.default_rng(0)
    A, b = rng.standard_normal((3, 5)), rng.standard_normal(3)
    X = rng.standard_normal((200, 5))
    G = rng.standard_normal((200, 3, 3))
    W = G @ np.swapaxes(G, 1, 2) + 0.1 * np.eye(3)
    fitted = gps.LinearPolicy(np.zeros((3, 5)), np.zeros(3)).fit(X, X @ A.T + b, W)
    np.testing.assert_allclose(fitted.A, A, atol=1e-6)
    np.testing.assert_allclose(fitted.b, b, atol=1e-6)
    # the weights matter: with noisy labels, a zero-weight sample does not move the fit
    U = X @ A.T + b
    U[0] += 100.0
    W[0] = 0.0
    refit = gps.LinearPolicy(np.zeros((3, 5)), np.zeros(3)).fit(X, U, W)
    np.testing.assert_allclose(refit.A, A, atol=1e-6)


def test_policy_step_matches_the_controllers_mean_and_precision_weighted_covariance():
    rng = np.random.default_rng(1)
    c = LinearGaussianController.constant(6, rng.standard_normal((2, 4)), rng.standard_normal(2), np.diag([0.5, 2.0]))
    states = rng.standard_normal((1, 6, 30, 4))
    lam = rng.uniform(0.5, 2.0, size=(1, 6))
    policy, Sigma = gps.policy_step(gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), [c], states, lam, rng)
    np.testing.assert_allclose(policy.A, c.K[0], atol=1e-6)
    np.testing.assert_allclose(Sigma, c.C[0])
    # the paper's KL is then zero
    kl = gps.policy_kl(policy, Sigma, c, states[0])
    np.testing.assert_allclose(kl, 0.0, atol=1e-9)


def test_policy_kl_matches_the_gaussian_formula():
    rng = np.random.default_rng(2)
    c = random_controller(rng, T=4)
    policy = gps.LinearPolicy(rng.standard_normal((2, 4)), rng.standard_normal(2))
    Sigma = np.array([[0.7, 0.1], [0.1, 0.4]])
    x = rng.standard_normal((4, 1, 4))
    kl = gps.policy_kl(policy, Sigma, c, x)
    for t in range(4):
        m1, m2, S1, S2 = policy(x[t])[0], c.K[t] @ x[t, 0] + c.k[t], Sigma, c.C[t]
        P2 = np.linalg.inv(S2)
        want = 0.5 * (np.trace(P2 @ S1) - 2 + np.log(np.linalg.det(S2) / np.linalg.det(S1)) + (m1 - m2) @ P2 @ (m1 - m2))
        assert np.isclose(kl[t], want)


def test_synthetic_samples_have_the_marginals_mean_and_covariance():
    rng = np.random.default_rng(3)
    dyn, c = random_dynamics(rng, T=8), random_controller(rng, T=8)
    n = 20000
    S = gps.synthetic_states(c, dyn, n, np.random.default_rng(4))
    mu, Sigma = forward(c, dyn)
    sd = np.sqrt(np.diagonal(Sigma[:, :4, :4], axis1=1, axis2=2))
    assert S.shape == (8, n, 4)
    assert np.all(np.abs(S.mean(1) - mu[:, :4]) < 4.5 * sd / np.sqrt(n))
    emp = np.einsum("tni,tnj->tij", S - S.mean(1, keepdims=True), S - S.mean(1, keepdims=True)) / (n - 1)
    se = np.sqrt((np.einsum("ti,tj->tij", sd**2, sd**2) + Sigma[:, :4, :4] ** 2) / n)
    assert np.all(np.abs(emp - Sigma[:, :4, :4]) < 5 * se)


def test_linearize_is_exact_for_a_linear_policy():
    rng = np.random.default_rng(5)
    policy = gps.LinearPolicy(rng.standard_normal((2, 3)), rng.standard_normal(2))
    K, k = gps.linearize(policy, rng.standard_normal((5, 40, 3)))
    np.testing.assert_allclose(K, np.broadcast_to(policy.A, K.shape), atol=1e-4)
    np.testing.assert_allclose(k, np.broadcast_to(policy.b, k.shape), atol=1e-4)


@pytest.fixture(scope="module")
def point_mass_gps():
    env = PointMass()
    env.starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8]), np.array([0.7, 0.9])]
    cost = quadratic_cost(env)
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    result = gps.train(env, cost, init, gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), Settings(iterations=15),
                       np.random.default_rng(0))
    return env, cost, result


def test_gps_drives_the_policy_kl_to_zero(point_mass_gps):
    env, cost, result = point_mass_gps
    kl = result.history.column("policy_kl").reshape(15, 3)
    print("policy KL per iteration (sum over conditions):", np.round(kl.sum(1), 3))
    assert kl[-1].sum() < 0.05 * kl.max(0).sum()
    assert np.all(kl[-1] < 0.05)
    assert np.all(np.diff(result.history.column("lam").reshape(15, 3), axis=0) >= 0)


def test_policy_cost_approaches_the_controllers(point_mass_gps):
    env, cost, result = point_mass_gps
    for cond, c in enumerate(result.controllers):
        X, U = sample(env, result.policy, cond, 200, np.random.default_rng(1))
        Xc, Uc = sample(env, c, cond, 200, np.random.default_rng(1))
        own, traj = cost(X, U).sum(1).mean(), cost(Xc, Uc).sum(1).mean()
        print(f"condition {cond}: policy {own:.3f}, controller {traj:.3f}")
        assert own < 1.02 * traj


def test_network_policy_fits_the_controllers():
    """One policy step with the MLP: the network reproduces a linear-Gaussian controller's mean."""
    rng = np.random.default_rng(6)
    c = LinearGaussianController.constant(10, 0.5 * rng.standard_normal((2, 4)), rng.standard_normal(2), 0.1 * np.eye(2))
    states = rng.standard_normal((1, 10, 50, 4))
    net = mlp.init(4, 2, rng, X=states.reshape(-1, 4))
    policy, _ = gps.policy_step(gps.NetworkPolicy(net, iterations=1500, lr=3e-3), [c], states, np.ones((1, 10)), rng)
    test = rng.standard_normal((200, 4))
    err = policy(test) - (test @ c.K[0].T + c.k[0])
    print("network policy RMS error", np.sqrt((err**2).mean()))
    assert np.sqrt((err**2).mean()) < 0.1
