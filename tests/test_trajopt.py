"""The learning loop on a linear point mass whose true model gives the LQR oracle."""
import numpy as np
import pytest

from minigps import cost as costs
from minigps.linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from minigps.lqr import backward
from minigps.marginals import expected_cost, forward
from minigps.trajopt import Settings, initial_controller, pd_controller, sample, train


class PointMass:
    """x = [position (2), velocity (2)], u = force (2); x' = A x + B u + small noise.

    Conditions are start positions; the target is the origin, so point_err = position.
    """

    dX, dU, T, dt = 4, 2, 40, 0.1
    index = {"q": slice(0, 2), "qdot": slice(2, 4), "point_err": slice(0, 2)}
    starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8])]
    noise = 1e-3

    def __init__(self):
        self.A = np.eye(4)
        self.A[0, 2] = self.A[1, 3] = self.dt
        self.B = np.zeros((4, 2))
        self.B[2, 0] = self.B[3, 1] = self.dt
        self.x, self.rng = None, None

    def reset(self, condition, rng):
        self.rng = rng
        self.x = np.concatenate([self.starts[condition], np.zeros(2)])
        return self.x.copy()

    def step(self, u):
        self.x = self.A @ self.x + self.B @ u + self.noise * self.rng.standard_normal(4)
        return self.x.copy()

    def true_dynamics(self, condition):
        return LinearGaussianDynamics.time_invariant(
            self.T, self.A, self.B, noise=self.noise ** 2 * np.eye(4),
            mu0=np.concatenate([self.starts[condition], np.zeros(2)]), Sigma0=np.zeros((4, 4)))


def quadratic_cost(env):
    return costs.Cost([costs.QuadraticPenalty(env.index["q"], 1.0), costs.QuadraticPenalty(env.index["qdot"], 0.1),
                       costs.QuadraticPenalty(slice(None), 0.01, on="u")], env.T, env.dX, env.dU)


def lqr_oracle_cost(env, cost, condition):
    """Expected cost of the true-model LQR controller (its mean, with negligible action noise)."""
    dyn = env.true_dynamics(condition)
    z = np.zeros((1, env.T, env.dX)), np.zeros((1, env.T, env.dU))
    q = costs.expand(cost, *z)  # exact: the cost is quadratic
    lqr, _ = backward(dyn, q)
    lqr = LinearGaussianController(lqr.K, lqr.k, np.broadcast_to(1e-10 * np.eye(env.dU), lqr.C.shape))
    return expected_cost(*forward(lqr, dyn), q).sum(), q


@pytest.fixture(scope="module")
def trained():
    env = PointMass()
    cost = quadratic_cost(env)
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    result = train(env, cost, init, Settings(iterations=12), np.random.default_rng(0))
    return env, cost, result.controllers, result.history


def test_loop_reaches_the_cost_of_lqr_with_the_true_model(trained):
    env, cost, controllers, history = trained
    for cond, controller in enumerate(controllers):
        oracle, q = lqr_oracle_cost(env, cost, cond)
        learned = expected_cost(*forward(controller, env.true_dynamics(cond)), q).sum()
        X, U = sample(env, controller, cond, 200, np.random.default_rng(1))
        mc = cost(X, U).sum(1).mean()
        print(f"condition {cond}: LQR oracle {oracle:.4f}, learned {learned:.4f} (Monte Carlo {mc:.4f}), "
              f"ratio {learned / oracle:.4f}, samples used {history.samples_used()[-1]}")
        assert learned < 1.05 * oracle
        assert mc < 1.05 * oracle


def test_history_records_every_iteration_and_condition(trained):
    env, cost, controllers, history = trained
    assert len(history.rows) == 12 * 2
    assert [(r.iteration, r.condition) for r in history.rows[:3]] == [(0, 0), (0, 1), (1, 0)]
    mc = history.column("mc_cost", condition=0)
    assert mc[-1] < 0.2 * mc[0]
    for name in ("samples", "mc_cost", "analytic_cost", "kl", "epsilon", "eta", "eta_passes", "final_distance"):
        assert np.all(np.isfinite(history.column(name)))
    assert np.all(np.diff(history.samples_used()) > 0)
    kl, eps = history.column("kl"), history.column("epsilon")
    assert np.all(kl <= 1.1 * eps)
    print("epsilon per iteration (condition 0):", np.round(history.column("epsilon", 0), 3))
    print("samples per iteration (condition 0):", history.column("samples", 0))
    print("median eta passes:", np.median(history.column("eta_passes")))


def test_pd_controller_holds_a_reference():
    env = PointMass()
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], q_ref=[0.2, 0.3], kp=4.0, kd=3.0, variance=1e-8)
    X, _ = sample(env, pd, 0, 1, np.random.default_rng(0))
    assert np.allclose(X[0, -1, :2], [0.2, 0.3], atol=0.05)


def test_a_callback_returning_true_stops_the_run():
    env = PointMass()
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0)]
    seen = []
    result = train(env, quadratic_cost(env), init, Settings(iterations=10), np.random.default_rng(0),
                   callback=lambda it, result: seen.append((it, len(result.history.rows))) or it == 2)
    assert seen == [(0, 1), (1, 2), (2, 3)] and len(result.history.rows) == 3
