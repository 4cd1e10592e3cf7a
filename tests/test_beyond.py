"""Chapter 15's experimental code (minigps_book.ch15) against independent oracles: the paper's KL
direction (a numerical minimiser, the analytic objective under perturbations, Monte Carlo, the
library's step in the limit lambda -> 0), the GPS loop rebuilt from public pieces (the library's
loop bit for bit), the CEM baseline's parametrisation, and the blind observation."""
import numpy as np
import pytest
from scipy.optimize import minimize

from minigps import gps, lqr
from minigps.kl_update import neg_log_prob
from minigps.linear_gaussian import LinearGaussianController
from minigps.trajopt import ConditionState, Settings, fit_condition, initial_controller
from minigps_book import ch15
from problems import random_controller, random_cost, random_dynamics
from test_trajopt import PointMass, quadratic_cost


def spd(rng, n, scale=1.0):
    W = rng.standard_normal((n, n))
    return scale * (W @ W.T / n + 0.3 * np.eye(n))


@pytest.mark.parametrize("lam, eta", [(0.0, 2.0), (0.5, 2.0), (3.0, 0.5), (1.0, 1.0)])
def test_covariance_step_is_the_numerical_minimiser(lam, eta):
    rng = np.random.default_rng(int(10 * lam + eta))
    dU = 3
    A, S = spd(rng, dU, 2.0), spd(rng, dU, 0.5)

    def f(theta):
        L = np.zeros((dU, dU))
        L[np.tril_indices(dU)] = theta
        C = L @ L.T + 1e-12 * np.eye(dU)
        return 0.5 * np.trace(A @ C) + 0.5 * lam * np.trace(S @ np.linalg.inv(C)) \
            + 0.5 * (lam - eta) * np.linalg.slogdet(C)[1]

    C = ch15.covariance_step(A[None], S, np.array([lam]), eta)[0]
    best = min((minimize(f, np.linalg.cholesky(spd(rng, dU))[np.tril_indices(dU)], method="BFGS",
                         options=dict(gtol=1e-10)) for _ in range(4)), key=lambda r: r.fun)
    assert f(np.linalg.cholesky(C)[np.tril_indices(dU)]) <= best.fun + 1e-8 * max(1, abs(best.fun))
    L = np.zeros((dU, dU))
    L[np.tril_indices(dU)] = best.x
    np.testing.assert_allclose(C, L @ L.T, rtol=1e-4, atol=1e-6 * np.abs(C).max())
    if lam == 0:
        np.testing.assert_allclose(C, eta * np.linalg.inv(A), rtol=1e-10)


def test_covariance_step_rejects_a_matrix_that_is_not_positive_definite():
    with pytest.raises(ValueError, match="A must be positive definite"):
        ch15.covariance_step(-np.eye(2)[None], np.eye(2), np.array([1.0]), 1.0)


def _problem(rng, T=12, dX=4, dU=2):
    dyn = random_dynamics(rng, T, dX, dU)
    cost = random_cost(rng, T, dX, dU)
    prev = random_controller(rng, T, dX, dU)
    K_pi, k_pi = 0.1 * rng.standard_normal((T, dU, dX)), 0.1 * rng.standard_normal((T, dU))
    return dyn, cost, prev, K_pi, k_pi, spd(rng, dU, 0.3), 0.5 + rng.random(T)


def test_the_pass_for_a_given_eta_minimises_its_objective():
    """No perturbation of K, k or C lowers the analytic objective (E_p[l] + eta KL(p||p_hat) + the
    frozen policy KL) below the pass's controller: the pass is its exact minimiser."""
    rng = np.random.default_rng(1)
    dyn, cost, prev, K_pi, k_pi, S, lam = _problem(rng)
    eta = 2.0
    new, why = ch15.paper_step_at(prev, dyn, cost, eta, K_pi, k_pi, S, lam, prev.C)
    assert why is None
    J = ch15.frozen_objective(new, dyn, cost, prev, eta, K_pi, k_pi, S, lam, prev.C)
    for _ in range(30):
        h = 1e-3 * 10 ** rng.uniform(0, 2)
        W = rng.standard_normal(new.C.shape)
        C = new.C + h * (W @ np.swapaxes(W, 1, 2)) * rng.choice([-0.5, 1.0])
        if np.any(np.linalg.eigvalsh(C) <= 0):
            continue
        other = LinearGaussianController(new.K + h * rng.standard_normal(new.K.shape),
                                         new.k + h * rng.standard_normal(new.k.shape), C)
        assert ch15.frozen_objective(other, dyn, cost, prev, eta, K_pi, k_pi, S, lam, prev.C) > J
    # and at the fixed point C_bar = C the frozen KL is the paper's KL (gps.policy_kl, exact for a linear policy)


def test_lambda_zero_is_the_library_kl_update_pass():
    rng = np.random.default_rng(2)
    dyn, cost, prev, K_pi, k_pi, S, _ = _problem(rng)
    eta = 3.0
    new, _ = ch15.paper_step_at(prev, dyn, cost, eta, K_pi, k_pi, S, np.zeros(prev.T), prev.C)
    want, _ = lqr.backward(dyn, cost + eta * neg_log_prob(prev), temperature=eta)
    for a in ("K", "k", "C"):
        np.testing.assert_allclose(getattr(new, a), getattr(want, a), rtol=1e-9, atol=1e-12)


def test_policy_kl_is_the_monte_carlo_kl():
    """gps.policy_kl (what the paper's direction and the dual step measure) is E_p(x) KL(pi || p)."""
    rng = np.random.default_rng(3)
    T, dX, dU = 5, 3, 2
    c = random_controller(rng, T, dX, dU)
    pol = gps.LinearPolicy(0.2 * rng.standard_normal((dU, dX)), 0.1 * rng.standard_normal(dU))
    S, X = spd(rng, dU, 0.4), rng.standard_normal((T, 20, dX))
    mc = ch15.policy_kl_monte_carlo(pol, S, c, X, rng, n=4000)
    exact = gps.policy_kl(pol, S, c, X)
    np.testing.assert_allclose(mc, exact, rtol=0.05, atol=0.01)


@pytest.fixture(scope="module")
def fitted():
    env, settings = PointMass(), Settings(n_samples=3, inner=1, n_synthetic=5)
    cost = quadratic_cost(env)
    s = ConditionState(initial_controller(env.T, env.dX, env.dU, variance=1.0), 1.0, 3)
    s = fit_condition(env, cost, 0, s, np.random.default_rng(4), settings)
    X = gps.training_states(s.controller, s, 5, np.random.default_rng(5))
    mean, Sigma = gps.policy_step(gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)), [s.controller], [X],
                                  np.full((1, env.T), 0.01), np.random.default_rng(6))
    return s, X, gps.GaussianPolicy(mean, Sigma)


@pytest.mark.parametrize("lam", [0.01, 1.0, 30.0])
def test_paper_step_keeps_the_kl_bound_and_moves_towards_the_policy_as_lambda_grows(fitted, lam):
    s, X, pi = fitted
    new, info = ch15.paper_trajectory_step(pi, np.full(s.controller.T, lam), s, X)
    from minigps.marginals import kl_divergence
    kl = float(kl_divergence(new, s.controller, s.fit.dynamics).sum())
    assert kl <= s.epsilon * (1 + 1e-9) and abs(kl - info.kl) <= 1e-9 * max(kl, 1)
    assert info.converged
    # the policy KL it aims at is below that of the library's step's policy-free update (lam -> 0)
    base, _ = ch15.paper_trajectory_step(pi, np.full(s.controller.T, 1e-9), s, X)
    S = gps.synthetic_states(new, s.fit.dynamics, 50, np.random.default_rng(7))
    if lam >= 1:
        assert gps.policy_kl(pi, pi.Sigma_pi, new, S).sum() < gps.policy_kl(pi, pi.Sigma_pi, base, S).sum()


def test_the_rebuilt_loop_with_the_library_step_is_gps_train():
    env = PointMass()
    env.starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8])]
    cost, settings = quadratic_cost(env), Settings(iterations=3, n_samples=3, n_synthetic=5)
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    pol = gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2))
    want = gps.train(env, cost, init, pol, settings, np.random.default_rng(8))
    got = ch15.gps_train(env, cost, init, pol, settings, np.random.default_rng(8))
    for a, b in zip(got.controllers, want.controllers):
        np.testing.assert_array_equal(a.K, b.K), np.testing.assert_array_equal(a.C, b.C)
    np.testing.assert_array_equal(got.policy.mean.A, want.policy.mean.A)
    assert got.history.rows == want.history.rows


def test_gps_with_the_paper_direction_drives_the_policy_kl_to_zero():
    env = PointMass()
    env.starts = [np.array([1.0, -0.5]), np.array([-0.6, 0.8]), np.array([0.7, 0.9])]
    init = [initial_controller(env.T, env.dX, env.dU, variance=1.0) for _ in env.starts]
    r = ch15.gps_train(env, quadratic_cost(env), init, gps.LinearPolicy(np.zeros((2, 4)), np.zeros(2)),
                       Settings(iterations=12), np.random.default_rng(0), step="paper")
    kl = r.history.column("policy_kl").reshape(12, 3).sum(1)
    assert kl[-1] < 0.05 * kl.max() and np.all(np.diff(kl[-6:]) < 0)


def test_knot_torques_interpolate_between_the_knots():
    W = ch15.knot_matrix(10, 4)
    np.testing.assert_allclose(W.sum(1), 1.0)
    np.testing.assert_allclose(W[[0, 3, 6, 9]], np.eye(4), atol=1e-12)
    base = LinearGaussianController.constant(10, np.ones((2, 3)), np.zeros(2), np.eye(2))
    theta = np.array([[0.0, 1.0], [1.0, 0.0], [2.0, 2.0], [0.0, 0.0]])
    p = ch15.KnotTorques(base, theta, np.array([10.0, 5.0]))
    x = np.arange(3.0)
    np.testing.assert_allclose(p.act(3, x, None), base.K[3] @ x + [10.0, 0.0])
    np.testing.assert_allclose(p.act(1, x, None), base.K[1] @ x + np.array([10 / 3, 5 * 2 / 3]))


def test_cem_finds_the_minimum_of_a_quadratic_within_its_budget():
    target = np.array([0.5, -0.3, 0.2])
    out = ch15.cem(lambda th: float(np.sum((th - target) ** 2)),
                   lambda th: (int(np.max(np.abs(th - target)) < 0.05), 1), 3, np.random.default_rng(0),
                   budget=1000, population=30, elite=6, floor=1e-3)
    assert out["samples"] is not None and out["samples"] <= 1000
    assert np.max(np.abs(out["theta"] - target)) < 0.05
    assert [c["samples"] for c in out["curve"]] == list(range(30, out["samples"] + 1, 30))


def test_blind_removes_exactly_the_target_block():
    from minigps_worlds import PegInSlot
    env = PegInSlot()
    o = ch15.blind(env)
    assert ch15.sees_target(lambda X: X, env) and not ch15.sees_target(o, env)
    X = np.arange(2.0 * env.dX).reshape(2, env.dX)
    kept = o(X)
    assert kept.shape == (2, env.dX - len(range(env.dX)[env.index["point_err"]]))
    assert set(kept[0]) == set(X[0]) - set(X[0][env.index["point_err"]])


def _peg_task(**change):
    from minigps_worlds import PegInSlot, start_controller, task_cost
    env = PegInSlot()
    task = dict(env=env, cost=task_cost(env), success=lambda e, X: bool(e.success(X[-1])), start=start_controller(env, 0))
    task.update(change)
    return task


class WrongGradient:
    """A cost whose l_x is off by 10 %: the finite-difference check must catch it."""

    def __init__(self, cost):
        self.cost = cost

    def __call__(self, X, U):
        return self.cost(X, U)

    def derivatives(self, x, u):
        l, l_x, *rest = self.cost.derivatives(x, u)
        return (l, 1.1 * l_x, *rest)


def test_check_task_passes_a_sound_task_and_fails_broken_ones():
    lines = []
    assert ch15.check_task(_peg_task, out=lines.append)
    base = _peg_task()
    assert not ch15.check_task(lambda: _peg_task(cost=WrongGradient(base["cost"])), out=lines.append)
    assert "FAILED" in lines[-3] and "finite differences" in lines[-3]
    assert not ch15.check_task(lambda: _peg_task(success=lambda e, X: True), out=lines.append)
    assert lines[-1].startswith("  the start controller does not already succeed: FAILED")
    assert not ch15.check_task(lambda: _peg_task(success=lambda e, X: 1), out=lines.append)

    def unsolved():
        raise NotImplementedError()
    assert not ch15.check_task(unsolved, out=lines.append) and lines[-1] == "check_task: not implemented yet"


def test_check_observation_catches_an_input_that_mixes_rows():
    from minigps_worlds import PegInSlot
    env, lines = PegInSlot(), []
    assert ch15.check_observation(ch15.blind(env), env, out=lines.append)
    assert lines[-1] == "  the input does not carry the target"
    assert not ch15.check_observation(lambda X: X - X.mean(0), env, out=lines.append)


def test_shared_start_hides_the_target_until_contact():
    """Chapter 15's shared start (``beyond_blind``): every target starts from the same joint angles,
    so the blind input at t = 0 is the same everywhere (chapter 09's own start poses differ); a
    policy of the joint angles alone follows one path until the peg touches a fixture, and
    ``tip_paths`` finds the split no earlier than that contact; a policy aiming at each target
    splits at once."""
    from minigps_book.studies import beyond_blind
    from minigps_book.studies._beyond import environment
    env = beyond_blind.shared_environment(3.0)
    o = ch15.blind(env)
    X0 = np.array([env.reset(c, np.random.default_rng(0)) for c in range(len(env.conditions))])
    assert np.array_equal(o(X0), np.repeat(o(X0[:1]), len(X0), axis=0))
    assert not np.allclose(X0[0, env.index["point_err"]], X0[1, env.index["point_err"]])
    own = environment(half=np.array([3.0, 1.5]) * 0.01)
    Y0 = np.array([own.reset(c, np.random.default_rng(0)) for c in range(len(own.conditions))])
    assert not np.allclose(Y0[0, env.index["q"]], Y0[1, env.index["q"]])   # the start pose leaks the target

    q_idx, v_idx = env.index["q"], env.index["qdot"]

    def pd_to(points):   # torques that drive the tip towards points[c] (one per condition) or one point
        goals = [env.arm.ik(p, env.target_angle, env.scene.tip_local, elbow=-1) for p in points]

        def policy(X):
            g = goals[env.condition] if len(goals) > 1 else goals[0]
            return 8.0 * (g - X[:, q_idx]) - 1.0 * X[:, v_idx]
        return policy

    below = beyond_blind.START - np.array([0.0, 0.12])             # straight down, past every slot floor
    blind_paths = beyond_blind.tip_paths(env, pd_to([below]))
    assert None not in blind_paths["first_contact"]
    assert blind_paths["split"] is not None and blind_paths["split"] >= min(blind_paths["first_contact"])
    P = np.array(blind_paths["paths"])
    before = min(blind_paths["first_contact"])
    assert np.array_equal(P[:, :before], np.repeat(P[:1, :before], len(P), axis=0))
    aiming = beyond_blind.tip_paths(env, pd_to([env.conditions[c] + np.array([0, 0.03]) for c in range(len(env.conditions))]))
    assert aiming["split"] is not None and aiming["split"] < before
