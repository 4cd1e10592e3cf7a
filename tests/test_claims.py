"""Chapter 14's variants (minigps_book.ch14) against independent oracles: the library's own loop,
least squares, closed forms and Monte Carlo."""
from dataclasses import replace

import numpy as np
import pytest

from minigps import cost as costs
from minigps import trajopt
from minigps.linear_gaussian import LinearGaussianController
from minigps_book import ch14


class LinearSystem:
    """x' = A x + B u + noise, a known linear-Gaussian system (the environment protocol)."""

    def __init__(self, T=6, dt=0.1):
        self.dX, self.dU, self.T, self.dt = 2, 1, T, dt
        self.A = np.array([[1.0, dt], [-0.3 * dt, 0.95]])
        self.B = np.array([[0.0], [dt]])

    def reset(self, condition, rng):
        self.rng = rng
        self.x = np.array([1.0, 0.0]) + 0.1 * rng.standard_normal(2)
        return self.x.copy()

    def step(self, u):
        self.x = self.A @ self.x + self.B @ u + 0.01 * self.rng.standard_normal(2)
        return self.x.copy()


def quadratic_cost(env):
    return costs.Cost([costs.QuadraticPenalty(slice(None), 1.0), costs.QuadraticPenalty(slice(None), 0.1, on="u")],
                      env.T, env.dX, env.dU)


def noisy_controller(env, std=0.5):
    return trajopt.initial_controller(env.T, env.dX, env.dU, std**2, K=np.array([[-0.5, -0.2]]))


def test_train_with_the_prior_is_the_library_loop_bit_for_bit():
    from minigps_worlds import PegInSlot, start_controller, task_cost
    from minigps_worlds.learning import RECIPE
    env = PegInSlot()
    settings = replace(RECIPE, iterations=2)
    a = trajopt.train(env, task_cost(env), [start_controller(env)], settings, np.random.default_rng(5))
    b = ch14.train(env, task_cost(env), [start_controller(env)], settings, np.random.default_rng(5))
    for name in ("K", "k", "C"):
        assert np.array_equal(getattr(a.controllers[0], name), getattr(b.controllers[0], name))
    assert a.history.rows == b.history.rows


def test_regression_fit_is_per_step_least_squares():
    env = LinearSystem()
    s = trajopt.ConditionState(noisy_controller(env), 1.0, 30)
    s = ch14.fit_condition(env, quadratic_cost(env), 0, s, np.random.default_rng(0), trajopt.Settings(),
                           dynamics="regression")
    assert s.prior is None
    X, U = s.fit.X, s.fit.U
    for t in range(env.T - 1):
        Z = np.column_stack([X[:, t], U[:, t], np.ones(len(X))])
        coef = np.linalg.lstsq(Z, X[:, t + 1], rcond=None)[0]          # (dX + dU + 1, dX)
        np.testing.assert_allclose(s.fit.dynamics.F[t], coef[:-1].T, rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(s.fit.dynamics.f[t], coef[-1], rtol=1e-4, atol=1e-6)
    with pytest.raises(ValueError, match="dynamics"):
        ch14.fit_condition(env, quadratic_cost(env), 0, s, np.random.default_rng(0), trajopt.Settings(),
                           dynamics="gmm")


def test_regression_loop_draws_no_random_numbers_for_a_prior():
    env = LinearSystem()
    settings = trajopt.Settings(iterations=1, n_samples=4, adaptive_samples=False)
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    ch14.train(env, quadratic_cost(env), [noisy_controller(env)], settings, rng_a, dynamics="regression")
    trajopt.sample(env, noisy_controller(env), 0, 4, rng_b)           # only the samples
    assert rng_a.random() == rng_b.random()


def test_model_error_closed_forms():
    env = LinearSystem()
    X, U = trajopt.sample(env, noisy_controller(env), 0, 200, np.random.default_rng(1))
    from minigps.linear_gaussian import LinearGaussianDynamics
    T, dX = env.T, env.dX
    noise = np.broadcast_to(1e-4 * np.eye(dX), (T - 1, dX, dX))
    mean_only = LinearGaussianDynamics(np.zeros((T - 1, dX, dX + 1)), X[:, 1:].mean(axis=0), noise,
                                       np.zeros(dX), np.eye(dX))
    assert ch14.model_error(mean_only, X, U) == pytest.approx(1.0, rel=1e-12)   # each step's mean: 1
    F = np.broadcast_to(np.hstack([env.A, env.B]), (T - 1, dX, dX + 1))
    true = LinearGaussianDynamics(F, np.zeros((T - 1, dX)), noise, np.zeros(dX), np.eye(dX))
    # the true model leaves only the process noise: its variance over the step's spread, per dimension
    spread = ((X[:, 1:] - X[:, 1:].mean(axis=0)) ** 2).sum(axis=(0, 1)) / (X.shape[0] * (T - 1))
    expected = np.mean(1e-4 / spread)
    assert ch14.model_error(true, X, U) == pytest.approx(expected, rel=0.15)


def test_quadratic_weight_matches_the_drop_of_r():
    for d0, w, v, alpha in [(0.12, 5.0, 0.05, 1e-5), (0.15, 1.0, 1.0, 1e-5), (0.02, 0.0, 0.3, 1e-3)]:
        wq = ch14.quadratic_weight(d0, w, v, alpha)
        r0, r1 = costs.penalty(np.array([0.0, d0**2]), w, v, alpha)[0]
        assert wq * d0**2 == pytest.approx(r1 - r0, rel=1e-12)
    with pytest.raises(ValueError, match="d0"):
        ch14.quadratic_weight(0.0, 1.0, 1.0, 1e-5)


def test_irrelevant_dims_leave_the_arm_alone_and_follow_their_ar1():
    from minigps_worlds.learning import arm_env, arm_start_controller
    env = arm_env("ring")
    m, rho, std = 20, 0.9, 0.05
    wide = ch14.IrrelevantDims(env, m, rho, std)
    controller = arm_start_controller(env)
    X0, U0 = trajopt.sample(env, controller, 0, 4, np.random.default_rng(7))
    X1, U1 = trajopt.sample(wide, ch14.pad_controller(controller, m), 0, 4, np.random.default_rng(7))
    assert wide.dX == env.dX + m and X1.shape == (4, env.T, env.dX + m)
    np.testing.assert_array_equal(X1[:, :, :env.dX], X0)         # the arm's part bit for bit
    np.testing.assert_array_equal(U1, U0)
    assert wide.success(X1[0, -1]) == env.success(X0[0, -1])
    # the appended dims: stationary std and lag-1 correlation rho (Monte Carlo over steps and dims)
    Z = X1[:, :, env.dX:]
    assert Z.std() == pytest.approx(std, rel=0.15)
    lag = np.mean(Z[:, 1:] * Z[:, :-1]) / np.mean(Z**2)
    assert lag == pytest.approx(rho, abs=0.06)
    with pytest.raises(ValueError, match="rho"):
        ch14.IrrelevantDims(env, 2, rho=1.0)


def test_pad_controller_ignores_the_new_dims():
    c = LinearGaussianController.constant(3, np.ones((1, 2)), np.zeros(1), np.eye(1))
    p = ch14.pad_controller(c, 3)
    assert p.K.shape == (3, 1, 5) and np.all(p.K[:, :, 2:] == 0) and np.array_equal(p.K[:, :, :2], c.K)


def test_policy_kl_on_samples_is_zero_for_the_controller_itself_and_grows_with_an_offset():
    from minigps.gps import GaussianPolicy, LinearPolicy
    env = LinearSystem()
    K, k, C = np.array([[-0.5, -0.2]]), np.array([0.3]), np.array([[0.25]])
    controller = LinearGaussianController.constant(env.T, K, k, C)
    same = GaussianPolicy(LinearPolicy(K, k), C, None)
    assert ch14.policy_kl_on_samples(env, same, [controller], [0], np.random.default_rng(0)) == pytest.approx(0, abs=1e-12)
    # a constant offset delta of the mean: KL = 1/2 delta^2 / C per step, T steps (closed form)
    off = GaussianPolicy(LinearPolicy(K, k + 0.1), C, None)
    kl = ch14.policy_kl_on_samples(env, off, [controller], [0], np.random.default_rng(0))
    assert kl == pytest.approx(env.T * 0.5 * 0.1**2 / 0.25, rel=1e-9)
