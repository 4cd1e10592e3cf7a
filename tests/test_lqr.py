import numpy as np
import pytest
import scipy.linalg

from minigps.linear_gaussian import LinearGaussianDynamics
from minigps.lqr import NotPositiveDefiniteError, backward
from minigps.marginals import expected_cost, forward
from minigps.quadratic import QuadraticCost
from problems import point_mass, random_cost, random_dynamics


def test_long_horizon_gain_matches_discrete_riccati():
    rng = np.random.default_rng(0)
    dX, dU, T = 4, 2, 400
    A = np.eye(dX) + 0.05 * rng.standard_normal((dX, dX))
    B = rng.standard_normal((dX, dU))
    Qx, R = np.diag([1.0, 2.0, 0.5, 1.0]), np.diag([0.3, 0.1])
    dyn = LinearGaussianDynamics.time_invariant(T, A, B)
    C = np.zeros((dX + dU, dX + dU))
    C[:dX, :dX], C[dX:, dX:] = Qx, R
    controller, V = backward(dyn, QuadraticCost(np.repeat(C[None], T, 0), np.zeros((T, dX + dU)), np.zeros(T)))
    P = scipy.linalg.solve_discrete_are(A, B, Qx, R)
    K_are = -np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    np.testing.assert_allclose(controller.K[0], K_are, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(V.Vxx[0], Qx + A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A), rtol=1e-8)
    # maximum entropy: the covariance is the inverse of Q_uu = R + B^T P B
    np.testing.assert_allclose(controller.C[0], np.linalg.inv(R + B.T @ P @ B), rtol=1e-8)


def test_mean_trajectory_is_the_optimal_open_loop_plan():
    """Oracle: the deterministic problem written as one big least-squares problem in u_0..u_{T-1}."""
    rng = np.random.default_rng(1)
    T, dX, dU = 12, 3, 2
    dyn = random_dynamics(rng, T, dX, dU, noise=0.0)
    dyn = LinearGaussianDynamics(dyn.F, dyn.f, np.zeros_like(dyn.noise), dyn.mu0, np.zeros((dX, dX)))
    cost = random_cost(rng, T, dX, dU)
    controller, _ = backward(dyn, cost)
    mu, _ = forward(controller, dyn)
    # x_t = a_t + B_t u (affine in the stacked actions); minimise the stacked quadratic exactly.
    n = T * dU
    a, Bs = [dyn.mu0], [np.zeros((dX, n))]
    for t in range(T - 1):
        A_t, B_t = dyn.F[t][:, :dX], dyn.F[t][:, dX:]
        Bn = A_t @ Bs[-1]
        Bn[:, t * dU:(t + 1) * dU] += B_t
        a.append(A_t @ a[-1] + dyn.f[t])
        Bs.append(Bn)
    H, g = np.zeros((n, n)), np.zeros(n)
    for t in range(T):
        Sel = np.zeros((dU, n))
        Sel[:, t * dU:(t + 1) * dU] = np.eye(dU)
        M = np.vstack([Bs[t], Sel])  # z_t = M u + m
        m = np.concatenate([a[t], np.zeros(dU)])
        H += M.T @ cost.C[t] @ M
        g += M.T @ (cost.C[t] @ m + cost.c[t])
    u_opt = np.linalg.solve(H, -g).reshape(T, dU)
    np.testing.assert_allclose(mu[:, dX:], u_opt, rtol=1e-7, atol=1e-9)


def test_perturbing_the_controller_mean_raises_expected_cost():
    rng = np.random.default_rng(2)
    dyn, cost = random_dynamics(rng), random_cost(rng)
    controller, _ = backward(dyn, cost)
    best = expected_cost(*forward(controller, dyn), cost).sum()
    for _ in range(10):
        k = controller.k + 0.01 * rng.standard_normal(controller.k.shape)
        K = controller.K + 0.01 * rng.standard_normal(controller.K.shape)
        other = type(controller)(K, k, controller.C)
        assert expected_cost(*forward(other, dyn), cost).sum() > best


def test_non_convex_action_cost_raises_a_clear_error():
    dyn = point_mass(T=10)
    C = np.zeros((10, 6, 6))
    C[:, 4:, 4:] = -np.eye(2)
    with pytest.raises(NotPositiveDefiniteError, match=r"Q_uu is not positive definite at t=9"):
        backward(dyn, QuadraticCost(C, np.zeros((10, 6)), np.zeros(10)))


def test_bad_input_names_the_argument():
    dyn = point_mass(T=10)
    with pytest.raises(ValueError, match="cost must have C of shape"):
        backward(dyn, QuadraticCost(np.zeros((9, 6, 6)), np.zeros((9, 6)), np.zeros(9)))
    with pytest.raises(TypeError, match="dynamics must be"):
        backward("not dynamics", QuadraticCost(np.zeros((10, 6, 6)), np.zeros((10, 6)), np.zeros(10)))
    with pytest.raises(ValueError, match="c0 contains NaN"):
        QuadraticCost(np.zeros((10, 6, 6)), np.zeros((10, 6)), np.full(10, np.nan))


def test_temperature_scales_the_covariance_only():
    """min sum_t E[l_t] - tau_t H: same K, k and value function, covariance tau_t Q_uu^-1."""
    rng = np.random.default_rng(7)
    dyn, cost = random_dynamics(rng), random_cost(rng)
    base, V = backward(dyn, cost)
    tau = rng.uniform(0.1, 3.0, size=dyn.T)
    hot, V_hot = backward(dyn, cost, temperature=tau)
    np.testing.assert_allclose(hot.K, base.K)
    np.testing.assert_allclose(hot.k, base.k)
    np.testing.assert_allclose(V_hot.Vxx, V.Vxx)
    np.testing.assert_allclose(hot.C, tau[:, None, None] * base.C)
    # the soft objective sum_t E[l_t] - tau_t H(u_t|x_t) is minimal there: perturbing C raises it
    def soft(c):
        mu, S = forward(c, dyn)
        return expected_cost(mu, S, cost).sum() - (0.5 * tau * c.logdet_C).sum()
    for s in (0.8, 1.25):
        assert soft(type(hot)(hot.K, hot.k, s * hot.C)) > soft(hot)
    with pytest.raises(ValueError, match="temperature must be"):
        backward(dyn, cost, temperature=-1.0)
