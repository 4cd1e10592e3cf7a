"""The learning loop on a linear point mass whose true model gives the LQR oracle."""
from dataclasses import replace

import numpy as np
import pytest

from minigps import cost as costs
from minigps.linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from minigps.lqr import backward
from minigps.marginals import expected_cost, forward
from minigps.trajopt import (ConditionState, History, Settings, TrainingError, finish_condition, initial_controller,
                             iteration, pd_controller, sample, train)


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


def test_settings_print_and_defaults():
    s = Settings(iterations=3, epsilon=5.0)
    assert repr(s).startswith("Settings(iterations=3, epsilon=5.0, n_samples=5,")
    assert s.epsilon_bounds() == (0.05, 500.0)
    assert replace(s, epsilon=10.0).epsilon_bounds() == (0.1, 1000.0)  # the default bounds follow epsilon


class NaNWorld(PointMass):
    """A point mass whose state turns NaN at step ``bad_step`` of the ``bad_reset``-th rollout (counted from 0)."""

    def __init__(self, bad_reset, bad_step):
        super().__init__()
        self.resets, self.t, self.bad = -1, 0, (bad_reset, bad_step)

    def reset(self, condition, rng):
        self.resets, self.t = self.resets + 1, 0
        return super().reset(condition, rng)

    def step(self, u):
        self.t += 1
        x = super().step(u)
        return np.full(4, np.nan) if (self.resets, self.t) == self.bad else x


def _train_trajopt(env, settings, rng):
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    return train(env, quadratic_cost(env), init, settings, rng)


def _train_gps(env, settings, rng):
    from minigps import gps
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    return gps.train(env, quadratic_cost(env), init, gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), settings, rng)


@pytest.mark.parametrize("run", [_train_trajopt, _train_gps], ids=["trajopt", "gps"])
def test_a_nan_from_the_world_names_where_and_keeps_what_was_learned(run):
    settings = Settings(iterations=4, n_samples=5, adaptive_samples=False)
    # iteration 2, condition 1, its rollout 2: 2 iterations x 2 conditions x 5 + 5 + 2 = 27 resets before
    with pytest.raises(TrainingError) as caught:
        run(NaNWorld(bad_reset=27, bad_step=17), settings, np.random.default_rng(0))
    message = str(caught.value)
    for part in ("iteration 2", "env.step", "step 17", "rollout 2", "condition 1", "NaN"):
        assert part in message, (part, message)
    kept = caught.value.result
    clean = run(PointMass(), replace(settings, iterations=2), np.random.default_rng(0))
    assert len(kept.history.rows) == 4 and kept.history.rows == clean.history.rows
    for a, b in zip(kept.controllers, clean.controllers):
        np.testing.assert_array_equal(a.K, b.K)
    assert isinstance(caught.value, ValueError)


def _env():
    return PointMass()


def _init(T=40, dX=4, dU=2):
    return initial_controller(T, dX, dU, variance=1.0)


def _train(**kw):
    env = kw.pop("env", PointMass())
    args = dict(env=env, cost=quadratic_cost(PointMass()), controllers=[_init()], settings=Settings(iterations=1),
                rng=np.random.default_rng(0))
    args.update(kw)
    return train(**args)


class WrongShapeWorld(PointMass):
    def reset(self, condition, rng):
        return super().reset(condition, rng)[:3]


BAD_INPUTS = [  # (what a careless user calls, the error type, a pattern the message must contain)
    (lambda: Settings(iterations=-1), ValueError, "iterations"),
    (lambda: Settings(iterations=2.5), ValueError, "iterations"),
    (lambda: Settings(iterations=True), ValueError, "iterations"),
    (lambda: Settings(epsilon=0), ValueError, "epsilon"),
    (lambda: Settings(epsilon=float("nan")), ValueError, "epsilon"),
    (lambda: Settings(epsilon="big"), ValueError, "epsilon"),
    (lambda: Settings(n_samples=0), ValueError, "n_samples"),
    (lambda: Settings(eps_min=-1.0), ValueError, "eps_min"),
    (lambda: Settings(eps_min=10.0, eps_max=1.0), ValueError, "eps_min"),
    (lambda: Settings(n_min=0), ValueError, "n_min"),
    (lambda: Settings(n_min=5, n_max=3), ValueError, "n_min"),
    (lambda: Settings(prior_trajectories=0), ValueError, "prior_trajectories"),
    (lambda: Settings(prior_options=[("max_clusters", 4)]), TypeError, "prior_options"),
    (lambda: Settings(adaptive_epsilon="no"), TypeError, "adaptive_epsilon"),
    (lambda: Settings(adaptive_samples=None), TypeError, "adaptive_samples"),
    (lambda: Settings(inner=0), ValueError, "inner"),
    (lambda: Settings(alpha=-1.0), ValueError, "alpha"),
    (lambda: Settings(lam0=0.0), ValueError, "lam0"),
    (lambda: Settings(n_synthetic=-1), ValueError, "n_synthetic"),
    (lambda: _train(controllers=[]), ValueError, "controllers"),
    (lambda: _train(controllers=_init()), TypeError, "controllers"),
    (lambda: _train(controllers=[np.zeros((40, 2, 4))]), TypeError, r"controllers\[0\]"),
    (lambda: _train(controllers=[_init(T=50)]), ValueError, r"controllers\[0\] has T = 50"),
    (lambda: _train(controllers=[_init(), _init(T=30)]), ValueError, r"controllers\[1\] has T = 30"),
    (lambda: _train(controllers=[_init(dX=5)]), ValueError, r"controllers\[0\] has dX"),
    (lambda: _train(controllers=[_init(dU=1)]), ValueError, r"controllers\[0\] has dU"),
    (lambda: _train(settings=12), TypeError, "settings"),
    (lambda: _train(settings=dict(iterations=1)), TypeError, "settings"),
    (lambda: _train(rng=3), TypeError, "rng"),
    (lambda: _train(env=object()), TypeError, "env"),
    (lambda: _train(cost=lambda X, U: 0.0), TypeError, "cost"),
    (lambda: _train(callback="print"), TypeError, "callback"),
    (lambda: _train(conditions=[0, 1]), ValueError, "conditions"),
    (lambda: _train(conditions=[-1]), ValueError, r"conditions\[0\]"),
    (lambda: _train(conditions=[0.5]), ValueError, r"conditions\[0\]"),
    (lambda: _train(env=WrongShapeWorld()), ValueError, r"env\.reset returned shape \(3,\)"),
    (lambda: _train(env=NaNWorld(0, 5)), ValueError, r"env\.step returned NaN"),
    (lambda: sample(_env(), _init(), 0, 0, np.random.default_rng(0)), ValueError, r"\bn must"),
    (lambda: sample(_env(), _init(T=41), 0, 1, np.random.default_rng(0)), ValueError, "controller has T = 41"),
    (lambda: sample(_env(), np.zeros(2), 0, 1, np.random.default_rng(0)), TypeError, "controller"),
    (lambda: sample(_env(), _init(), 0, 1, 0), TypeError, "rng"),
    (lambda: initial_controller(0, 4, 2, variance=1.0), ValueError, r"\bT must"),
    (lambda: initial_controller(40, 4, 0, variance=1.0), ValueError, r"\bdU must"),
    (lambda: initial_controller(40, 4, 2, variance=0.0), ValueError, "variance"),
    (lambda: initial_controller(40, 4, 2, variance=1.0, K=np.zeros((4, 2))), ValueError, r"\bK must"),
    (lambda: initial_controller(40, 4, 2, variance=1.0, k=np.zeros(3)), ValueError, r"\bk must"),
    (lambda: pd_controller(40, 4, slice(0, 2), slice(2, 3), [0, 0], 1.0, 1.0, 1.0), ValueError, "q_index"),
    (lambda: pd_controller(40, 4, slice(0, 2), slice(2, 4), [0, 0, 0], 1.0, 1.0, 1.0), ValueError, "q_ref"),
    (lambda: ConditionState(np.zeros((40, 2, 4)), 1.0, 3), TypeError, "controller"),
    (lambda: ConditionState(_init(), -1.0, 3), ValueError, "epsilon"),
    (lambda: ConditionState(_init(), 1.0, 0), ValueError, "n_samples"),
    (lambda: iteration(_env(), quadratic_cost(_env()), [_init()], np.random.default_rng(0), Settings()),
     TypeError, r"states\[0\]"),
    (lambda: iteration(_env(), quadratic_cost(_env()), [ConditionState(_init(), 1.0, 2)], np.random.default_rng(0),
                       None), TypeError, "settings"),
    (lambda: finish_condition(_env(), 0, ConditionState(_init(), 1.0, 2), _init(), None, 0, Settings()),
     ValueError, "fit"),
    (lambda: History().column("lambda"), ValueError, "name"),
]


@pytest.mark.parametrize("call, error, names", BAD_INPUTS, ids=[f"case{i}" for i in range(len(BAD_INPUTS))])
def test_bad_input_raises_a_clear_error_naming_it(call, error, names):
    with pytest.raises(error, match=names):
        call()


@pytest.mark.parametrize("run", [_train_trajopt, _train_gps], ids=["trajopt", "gps"])
def test_a_fitted_model_whose_marginal_diverges_is_not_used_for_an_update(run, monkeypatch):
    """When the sampled controller's own p(x_t) diverges under the fitted dynamics (reported by
    marginals.state_factors with t0 < T), the condition keeps its controller that iteration (KL 0),
    its step size does not move on that iteration's costs nor the next one's, and the row says how
    many steps diverged. The detection itself is tested in test_gps; here it is forced at iteration 1
    of condition 0 (the 3rd fit: two conditions per iteration)."""
    import minigps.trajopt as trajopt
    original = trajopt.state_factors
    settings = Settings(iterations=3, n_samples=5, adaptive_samples=False)
    clean = run(PointMass(), settings, np.random.default_rng(0))
    calls = []

    def reported(controller, dynamics, *marginals):
        mu, L, t0, why = original(controller, dynamics, *marginals)
        calls.append(1)
        return (mu, L[:controller.T - 3], controller.T - 3, "forced") if len(calls) == 3 else (mu, L, t0, why)

    monkeypatch.setattr(trajopt, "state_factors", reported)
    forced = run(PointMass(), settings, np.random.default_rng(0))
    rows = {(r.iteration, r.condition): r for r in forced.history.rows}
    ref = {(r.iteration, r.condition): r for r in clean.history.rows}
    assert rows[1, 0].diverged_steps == 3 and rows[1, 0].kl == 0.0
    assert all(r.diverged_steps == 0 for k, r in rows.items() if k != (1, 0))
    assert rows[0, 0] == ref[0, 0]
    if run is _train_trajopt:  # in GPS the policy couples the conditions
        assert rows[1, 1] == ref[1, 1]
    # no step-size change at the diverged fit nor at the next one (its 'last' prediction was dropped)
    assert rows[1, 0].epsilon == rows[0, 0].epsilon == rows[2, 0].epsilon
    assert ref[1, 0].epsilon != ref[0, 0].epsilon or ref[2, 0].epsilon != ref[1, 0].epsilon
    # the controller after iteration 1 is the one after iteration 0: compare with a 1-iteration run
    monkeypatch.setattr(trajopt, "state_factors", original)
    one = run(PointMass(), replace(settings, iterations=1), np.random.default_rng(0))
    two = run(PointMass(), replace(settings, iterations=2), np.random.default_rng(0))
    assert not np.array_equal(one.controllers[0].K, two.controllers[0].K)  # normally it moves
    calls.clear()
    monkeypatch.setattr(trajopt, "state_factors", reported)
    forced_two = run(PointMass(), replace(settings, iterations=2), np.random.default_rng(0))
    np.testing.assert_array_equal(forced_two.controllers[0].K, one.controllers[0].K)
    np.testing.assert_array_equal(forced_two.controllers[0].k, one.controllers[0].k)
