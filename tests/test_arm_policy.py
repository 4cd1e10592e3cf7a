"""minigps_worlds.arm_policy (chapter 13's GPS set-up on the arm) and ArmEnv's shared start pose."""
from dataclasses import replace

import numpy as np
import pytest

from minigps import gps, mlp
from minigps_worlds import arm_policy as ap
from minigps_worlds import learning
from minigps_worlds.arm7 import ArmEnv, rollout


def test_default_start_is_unchanged_bit_for_bit():
    # without start_position every condition starts start_offset from its own target, by the same IK
    targets = ap.positions("lego")[:3]
    env = ArmEnv("lego", targets=targets, start_offset=learning.ARM_START)
    assert env.start_position is None
    for c in range(len(targets)):
        q = env.kin.ik(env.tool_target(c) + learning.ARM_START, seed=env.target_q(c))
        assert np.array_equal(env.start_q(c), q)
    same = ArmEnv("lego", targets=targets, start_offset=learning.ARM_START, start_position=None)
    x0 = [env.reset(c, np.random.default_rng(1)) for c in range(3)]
    assert all(np.array_equal(a, same.reset(c, np.random.default_rng(1))) for c, a in enumerate(x0))


def test_shared_start_is_one_pose_at_the_given_tool_position():
    env = ap.task_env("ring", shared_start=True)
    q0 = env.start_q(0)
    assert all(np.array_equal(env.start_q(c), q0) for c in range(9))
    p, R = env.kin.tool_pose(q0)
    np.testing.assert_allclose(p, env.start_position, atol=1e-4)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-3)  # tool pointing down, as at the targets
    centre = env.tool_target(ap.TEST[0])
    np.testing.assert_allclose(env.start_position - centre, ap.START_ABOVE, atol=1e-12)
    x = [env.reset(c, np.random.default_rng(0)) for c in (0, 3)]
    # same joint state; the point errors differ by the targets' displacement (the only target cue)
    assert np.array_equal(x[0][env.index["q"]], x[1][env.index["q"]])
    d = (x[0] - x[1])[env.index["point_err"]].reshape(-1, 3)
    np.testing.assert_allclose(d, env.target_points(3) - env.target_points(0), atol=1e-9)
    with pytest.raises(ValueError, match="start_position"):
        ArmEnv("lego", start_position=[2.0, 0.0, 0.5])


def test_positions_are_corners_and_inside():
    for task in ("lego", "ring"):
        P = ap.positions(task)
        lo, hi = P[list(ap.TRAIN)].min(axis=0), P[list(ap.TRAIN)].max(axis=0)
        assert len(P) == 9 and len({tuple(p) for p in P}) == 9
        inside = P[list(ap.TEST)]
        assert np.all(inside > lo) and np.all(inside < hi)  # strictly inside: never trained on
    size = np.ptp(ap.positions("lego")[list(ap.TRAIN)], axis=0)
    assert np.all(size >= 0.10)  # the issue: a base of at least 10 x 10 cm


def test_sensitivity_of_a_linear_network_is_its_scaled_weights():
    rng = np.random.default_rng(0)
    X = rng.standard_normal((200, 6)) * np.array([1.0, 2.0, 0.1, 3.0, 0.5, 1.0])
    net = mlp.init(6, 2, rng, hidden=(5,), activation="linear")
    A = net.params[0][0] @ net.params[1][0] / net.x_std[:, None]  # d mu / d x (6, 2), an oracle by hand
    policy = gps.GaussianPolicy(gps.NetworkPolicy(net), np.eye(2))
    blocks = {"a": slice(0, 2), "b": slice(2, 6)}
    s = ap.sensitivity(policy, X, blocks)
    sd = X.std(axis=0)
    for name, sl in blocks.items():
        assert s[name] == pytest.approx(np.linalg.norm(A[sl].T * sd[sl]), rel=1e-10)
    W0 = net.params[0][0].copy()
    W0[2:] = 0.0  # a network that ignores block b
    deaf = replace(net, params=((W0, net.params[0][1]),) + net.params[1:])
    assert ap.sensitivity(gps.GaussianPolicy(gps.NetworkPolicy(deaf), np.eye(2)), X, blocks)["b"] == 0.0


def test_trial_without_start_noise_is_arm7_rollout_and_seeded():
    env = ap.task_env("lego", shared_start=False)
    ctrl = learning.arm_start_controller(env, 5)
    a = ap.trial(env, ctrl, 5, seed=3, start_noise=0.0)
    r = rollout(env, ctrl, 5, np.random.default_rng(3))
    assert np.array_equal(a["X"], r["X"]) and a["success"] == r["success"]
    assert a["distance"] == pytest.approx(np.linalg.norm(r["error"], axis=1).max())
    b1, b2 = (ap.trial(env, ctrl, 5, seed=3) for _ in range(2))
    assert np.array_equal(b1["X"], b2["X"])
    dq = b1["X"][0, env.index["q"]] - env.start_q(5)
    assert 0 < np.abs(dq).max() < 6 * ap.START_NOISE  # the start perturbation, at rest
    assert np.all(b1["X"][0, env.index["qdot"]] == 0)


def test_training_resets_perturb_the_start_as_a_trial_does():
    env = ap.task_env("lego", shared_start=False)
    train = ap.training_env(env)  # both tasks train from the test's start distribution
    assert isinstance(train, ap.PerturbedStart) and train.start_noise == ap.START_NOISE
    ring = ap.training_env(ap.task_env("ring", shared_start=False))
    assert isinstance(ring, ap.PerturbedStart) and ring.start_noise == ap.START_NOISE
    assert ap.training_env(ap.task_env("ring", shared_start=False), 0.0).__class__ is ArmEnv  # 0: the env itself
    assert ap.training_env(env, 0.0) is env
    # the same draw as a test trial's start (the trial draws the policy's noise only after it)
    ctrl = learning.arm_start_controller(env, 6)
    first = ap.trial(env, ctrl, 6, seed=4)["X"][0]
    assert np.array_equal(train.reset(6, np.random.default_rng(4)), first)
    # Monte Carlo: the start angles' spread is START_NOISE per joint, the arm at rest
    rng = np.random.default_rng(0)
    dq = np.array([train.reset(6, rng)[env.index["q"]] - env.start_q(6) for _ in range(400)])
    assert np.allclose(dq.mean(axis=0), 0, atol=4 * ap.START_NOISE / 20)
    assert np.allclose(dq.std(axis=0), ap.START_NOISE, rtol=0.15)
    with pytest.raises(ValueError, match="own start perturbation"):
        ap.trial(train, ctrl, 6, seed=4)
    with pytest.raises(ValueError, match="already has a perturbed start"):
        ap.training_env(train)
    with pytest.raises(ValueError, match="start_noise"):
        ap.PerturbedStart(env, -1.0)


def test_settings_are_the_arm_recipe_with_gps_knobs():
    s = ap.settings()
    for field in ("epsilon", "n_samples", "adaptive_epsilon", "adaptive_samples", "n_min", "n_max"):
        assert getattr(s, field) == getattr(learning.ARM_RECIPE, field)
    assert (s.iterations, s.inner, s.alpha, s.lam0, s.n_synthetic) == (ap.ITERATIONS, *(ap.GPS[k] for k in (
        "inner", "alpha", "lam0", "n_synthetic")))
    assert ap.settings(iterations=3).iterations == 3


def test_the_policy_term_does_not_stall_the_trajectory_step():
    """With the arm's lambda_0 and alpha the second iteration's trajectory step uses its KL bound
    (epsilon 1000 nats by then); with chapter 09's 2D values (lambda_0 0.01, alpha 1) the policy
    term holds every controller within a tenth of it: the stall measured in arm_policy's comment."""
    env = ap.task_env("lego", shared_start=False)
    kl = {}
    for name, knobs in (("arm", {}), ("2D", dict(lam0=0.01, alpha=1.0))):
        small = ap.network(env, np.random.default_rng(0), iterations=300)
        result = ap.run_gps(env, 0, ap.settings(iterations=2, **knobs), policy=small)
        rows = [r for r in result.history.rows if r.iteration == 1]
        kl[name] = [r.kl / r.epsilon for r in rows]
    assert min(kl["arm"]) > 0.5 and max(kl["2D"]) < 0.1, kl


def test_run_gps_one_iteration_trains_the_paper_network():
    env = ap.task_env("ring", shared_start=False)
    small = ap.network(env, np.random.default_rng(0), iterations=20)
    result = ap.run_gps(env, 0, ap.settings(iterations=1, n_synthetic=5), policy=small)
    assert len(result.controllers) == 4 and len(result.history.rows) == 4
    net = result.policy.mean.net
    assert [W.shape for W, _ in net.params] == [(env.dX, 40), (40, 40), (40, 7)] and net.activation == "softplus"
    u = result.policy(np.zeros((3, env.dX)))
    assert u.shape == (3, 7) and np.all(np.isfinite(u))
    assert np.all(np.isfinite(result.history.column("policy_kl")))


def test_a_visible_peg_shows_the_displacement_in_the_point_errors():
    """VisiblePeg: the point errors in x are p - p* to the displaced peg (env.actual_point_error), the
    rest of x and the physics are the env's, the success test is the same; also under training_env's
    PerturbedStart; and with no perturbation it is the env exactly."""
    env = ap.task_env("ring", shared_start=False, perturbation=0.01)
    seen = ap.VisiblePeg(ap.task_env("ring", shared_start=False, perturbation=0.01))
    x, y = env.reset(5, np.random.default_rng(3)), seen.reset(5, np.random.default_rng(3))
    pe = env.index["point_err"]
    assert np.linalg.norm(seen.offset[:2]) > 1e-3  # a real displacement was drawn
    np.testing.assert_allclose(y[pe], env.actual_point_error().ravel(), atol=1e-12)
    assert np.abs(x[pe] - y[pe]).max() > 1e-3
    others = np.ones(env.dX, bool)
    others[pe] = False
    np.testing.assert_array_equal(x[others], y[others])
    x1, y1 = env.step(np.full(7, 0.5)), seen.step(np.full(7, 0.5))
    np.testing.assert_allclose(y1[pe], env.actual_point_error(x1).ravel(), atol=1e-12)
    np.testing.assert_allclose(seen.actual_point_error(y1), env.actual_point_error(x1), atol=1e-12)
    assert seen.success(y1) == env.success(x1) and seen.depth(y1) == pytest.approx(env.depth(x1))
    train = ap.training_env(seen)  # the perturbed start through the visible peg
    z = train.reset(5, np.random.default_rng(3))
    np.testing.assert_allclose(z[pe], seen.env.actual_point_error().ravel(), atol=1e-12)
    plain, vis = ap.task_env("ring", shared_start=False), ap.VisiblePeg(ap.task_env("ring", shared_start=False))
    np.testing.assert_array_equal(plain.reset(5, np.random.default_rng(1)), vis.reset(5, np.random.default_rng(1)))
