"""The MuJoCo 7-DoF arm (minigps_worlds.arm7): model, state, determinism, contact, the kinematic
baseline, success tests, the start controller, and one learning iteration on it."""
import numpy as np
import pytest

from minigps_worlds.arm7 import (CM, SCENES, ArmEnv, KinematicBaseline, kinematic_baseline, limit_scaled_controller,
                                 rollout, start_controller)
from minigps_worlds.arm7 import render

NAMES = ["lego", "ring"]  # the Table I scenes (tests/test_arm7_tasks.py: the others)


def rng(seed=0):
    return np.random.default_rng(seed)


@pytest.fixture(scope="module", params=NAMES)
def env(request):
    return ArmEnv(request.param)


# ---- model and state ------------------------------------------------------------------------

def test_every_scene_loads_with_the_papers_state(env):
    P = 3 if env.scene.name == "lego" else 2
    assert env.n_points == P and env.dU == 7 and env.dX == 21 + 6 * P  # 39 and 33
    covered = np.zeros(env.dX, int)
    for s in env.index.values():
        covered[s] += 1
    assert np.all(covered == 1) and list(env.index) == ["q", "qdot", "point_vel", "point_err", "prev_u"]
    x0 = env.reset(0, rng())
    ix = env.index
    np.testing.assert_allclose(x0[ix["q"]], env.start_q(0), atol=1e-12)
    assert np.all(x0[ix["qdot"]] == 0) and np.all(x0[ix["prev_u"]] == 0) and np.all(x0[ix["point_vel"]] == 0)
    dist = np.linalg.norm(x0[ix["point_err"]].reshape(P, 3), axis=1)
    assert np.all(dist >= 8 * CM)  # the start recipe: at least 8 cm from the target
    np.testing.assert_allclose(dist, np.linalg.norm(env.start_offset), atol=1e-5)  # same for every scene
    assert env.data.ncon == 0 and not env.success()


def test_inserted_pose_puts_every_point_on_its_target(env):
    env.reset(0, rng())
    x = env.set_joint_state(env.target_q(0))
    assert np.abs(env.actual_point_error()).max() < 1e-5
    assert env.success(x)


def test_point_velocities_match_finite_differences(env):
    r = rng(1)
    env.reset(0, r)
    q = env.start_q(0)
    qd = r.standard_normal(7)
    env.set_joint_state(q, qd)
    v = env.point_velocities()
    h = 1e-6
    p1 = env.kin.points(q + h * qd, env.scene.points)
    p0 = env.kin.points(q - h * qd, env.scene.points)
    np.testing.assert_allclose(v, (p1 - p0) / (2 * h), atol=1e-6)
    q_back, qd_back = env.joint_state()
    np.testing.assert_array_equal(q_back, q)
    np.testing.assert_array_equal(qd_back, qd)


def test_ik_reaches_poses_and_jacobian_matches_finite_differences(env):
    kin, r = env.kin, rng(2)
    q0 = env.target_q(0)
    for _ in range(5):
        p_goal = kin.tool_pose(q0)[0] + r.uniform(-0.05, 0.05, 3)
        q = kin.ik(p_goal, seed=q0)
        p, R = kin.tool_pose(q)
        assert np.linalg.norm(p - p_goal) < 1e-5 and np.abs(R - np.eye(3)).max() < 1e-4
        assert np.all(q >= kin.q_min) and np.all(q <= kin.q_max)
    Jp, _ = kin.jacobian(q0)
    h = 1e-6
    fd = np.stack([(kin.tool_pose(q0 + h * e)[0] - kin.tool_pose(q0 - h * e)[0]) / (2 * h) for e in np.eye(7)], 1)
    np.testing.assert_allclose(Jp, fd, atol=1e-6)
    with pytest.raises(ValueError, match="IK"):
        kin.ik(kin.tool_pose(q0)[0] + [2.0, 0, 0], seed=q0)  # 2 m further: out of reach


def test_mass_matrix_gives_the_simulated_acceleration(env):
    """M from the composite-rigid-body algorithm vs the accelerations MuJoCo's forward dynamics
    produce for unit torques at rest (gravity is compensated, so qacc = M^-1 u)."""
    import mujoco
    env.reset(0, rng())  # at the start pose: nothing touches
    M = env.mass_matrix()
    m, d = env.model, env.data
    cols = []
    for e in np.eye(7):
        d.qfrc_applied[env.kin.dadr] = e
        mujoco.mj_forward(m, d)
        cols.append(d.qacc[env.kin.dadr].copy())
    d.qfrc_applied[:] = 0
    np.testing.assert_allclose(np.array(cols).T @ M, np.eye(7), atol=1e-8)
    # the wrist is light: its joint-space inertia is the rotor's ~0.04 kg m^2 (armature) plus little
    assert 0.04 < M[6, 6] < 0.05 and 2 < M[0, 0] < 4


def test_zero_torque_holds_still(env):
    """gravcomp on every arm body and on the held object: zero torque keeps the pose for 5 s."""
    x0 = env.reset(0, rng())
    for _ in range(env.T - 1):
        x = env.step(np.zeros(7))
    assert np.abs(x - x0).max() < 1e-6


def test_torques_are_clipped_and_reported_as_prev_u(env):
    env.reset(0, rng())
    u = np.array([100, -100, 5, -5, 50, 20, -20], float)
    x = env.step(u)
    np.testing.assert_array_equal(x[env.index["prev_u"]], np.clip(u, -env.torque_limit, env.torque_limit))
    with pytest.raises(ValueError, match="u"):
        env.step(np.zeros(6))
    with pytest.raises(ValueError, match="condition"):
        env.reset(1, rng())
    with pytest.raises(ValueError, match="perturbation"):
        ArmEnv("ring", perturbation=-1.0)
    with pytest.raises(ValueError, match="scene"):
        ArmEnv("sofa")


# ---- determinism and perturbations ----------------------------------------------------------

def test_rollouts_are_bit_identical_given_the_seed():
    env = ArmEnv("lego", perturbation=1 * CM)
    pol = start_controller(env, beta=0.05)
    a, b, c = (rollout(env, pol, 0, rng(s)) for s in (5, 5, 6))
    np.testing.assert_array_equal(a["X"], b["X"])
    np.testing.assert_array_equal(a["U"], b["U"])
    assert np.array_equal(a["offset"], b["offset"]) and not np.array_equal(a["X"], c["X"])


def test_perturbation_is_hidden_from_the_state_and_follows_its_definition():
    for name in NAMES:
        env = ArmEnv(name)
        x_nom = env.reset(0, rng(), offset=(0.0, 0.0, 0.0))
        x_off = env.reset(0, rng(), offset=(0.01, -0.005))
        np.testing.assert_array_equal(x_nom, x_off)  # the controller cannot see the fixture move
        dx, dy, yaw = env.offset
        assert (dx, dy) == (0.01, -0.005)
        if name == "ring":
            assert yaw == 0.0
        else:  # pushed at one of its corners a: yaw = (a x d)_z / (2 |a|^2)
            a = [c for c in env.scene.corners if np.isclose((c[0] * dy - c[1] * dx) / (2 * c @ c), yaw)]
            assert len(a) >= 1 and yaw != 0.0
        err = env.actual_point_error()
        nominal_err = x_off[env.index["point_err"]].reshape(-1, 3)
        assert np.abs(err - nominal_err).max() > 4 * 1e-3
    # training draw: each horizontal component N(0, sigma^2); test draw: |d| = r
    env = ArmEnv("ring", perturbation=2 * CM, perturbation_mode="gaussian")
    d = np.array([env.sample_offset(rng(s))[:2] for s in range(2000)])
    assert abs(d.std() - 2 * CM) < 0.1 * CM and np.abs(d.mean(0)).max() < 0.15 * CM
    env = ArmEnv("ring", perturbation=1 * CM, perturbation_mode="radius")
    d = np.array([env.sample_offset(rng(s))[:2] for s in range(50)])
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1 * CM)


# ---- contact ------------------------------------------------------------------------------

def test_safety_controller_band_is_the_pr2_rule():
    """The motors apply the PR2 safety controller's torque: u clipped into
    [k_v (-v_max - qdot), k_v (v_max - qdot)] (model.safety_actuators), checked at random states."""
    import mujoco
    from minigps_worlds.arm7.model import K_VELOCITY, VELOCITY_LIMIT
    env, r = ArmEnv("ring"), rng(4)
    env.reset(0, r)
    for _ in range(20):
        qd = r.uniform(-1.5, 1.5) * VELOCITY_LIMIT
        u = r.uniform(-1, 1, 7) * env.torque_limit
        env.set_joint_state(env.start_q(0), qd)
        env.data.ctrl[:7] = u
        mujoco.mj_forward(env.model, env.data)
        band = np.clip(u, K_VELOCITY * (-VELOCITY_LIMIT - qd), K_VELOCITY * (VELOCITY_LIMIT - qd))
        np.testing.assert_allclose(env.data.qfrc_actuator[env.kin.dadr], band, atol=1e-9)
    # at rest the forearm roll gets at most k_v v_max = 3.6 N m of its 30 N m
    env.set_joint_state(env.start_q(0))
    env.data.ctrl[:7] = env.torque_limit
    mujoco.mj_forward(env.model, env.data)
    assert abs(env.data.qfrc_actuator[env.kin.dadr[4]] - 3.6) < 1e-9


def random_full_torques(env, seeds=range(3)):
    """Every joint at +-its torque limit, signs redrawn each step, a whole rollout, from the start
    pose and from the inserted pose: (deepest penetration m, fastest |qdot| per joint (7,))."""
    env.track_penetration = True
    worst, fastest = 0.0, np.zeros(7)
    for start in ("start", "inserted"):
        for seed in seeds:
            r = rng(seed)
            x = env.reset(0, r)
            if start == "inserted":
                env.set_joint_state(env.target_q(0))
            for _ in range(env.T - 1):
                x = env.step(env.torque_limit * r.choice([-1.0, 1.0], 7))
                assert np.all(np.isfinite(x))
                fastest = np.maximum(fastest, np.abs(x[env.index["qdot"]]))
            worst = max(worst, env.penetration)
    return worst, fastest


def test_random_full_torques_stay_finite_within_the_velocity_limits_and_sink_under_4mm():
    """Every joint at +-its torque limit, signs redrawn each step, a whole rollout, from the start
    pose and from the inserted pose, 3 seeds each. The safety controller keeps every joint within
    ~15 % of its velocity limit (measured <= 1.15 x), so the object moves at <= 2 m/s (was 28 m/s
    without it); soft contact at 2 ms steps (solref 4 ms) still sinks about 0.3 x speed x 4 ms at
    such an impact: measured worst 2.7 mm over 20 rollouts per scene (was 13-18 mm). Asserted: < 4 mm."""
    from minigps_worlds.arm7.model import VELOCITY_LIMIT
    for name in NAMES:
        worst, fastest = random_full_torques(ArmEnv(name))
        assert np.all(fastest < 1.25 * VELOCITY_LIMIT), f"{name}: speeds {fastest / VELOCITY_LIMIT}"
        assert np.all(fastest[2:] > 0.5 * VELOCITY_LIMIT[2:])  # the light joints do reach their limits
        assert worst < 4e-3, f"{name}: penetration {worst * 1e3:.2f} mm"


@pytest.mark.parametrize("name", NAMES)
def test_baseline_seats_unperturbed_within_1mm_penetration_and_fails_lego_at_1cm(name):
    """The kinematic baseline (Table I) seats both scenes unperturbed. Insertion contact (sliding
    over the lead-in, seating, resting on the studs or the rim with the PD pressing) stays under
    1 mm of penetration (measured <= 0.14 mm). The lego block fails at a 1 cm offset in every
    direction tried."""
    env = ArmEnv(name)
    env.track_penetration = True
    base = KinematicBaseline(env, 0)
    r = rollout(env, base, 0, rng())
    assert r["success"] and np.abs(r["error"]).max() < 1e-3
    worst = r["penetration"]
    for d in ((1 * CM, 0), (0, 1 * CM), (-1 * CM, 0), (0, -1 * CM)):
        f = rollout(env, base, 0, rng(), offset=np.array(d, float))
        worst = max(worst, f["penetration"])
        if name == "lego":
            assert not f["success"]
    assert worst < 1e-3, f"{name}: penetration {worst * 1e3:.2f} mm"


def test_success_tests_reject_failed_rollouts_and_accept_the_baselines():
    for name in NAMES:
        env = ArmEnv(name)
        held = rollout(env, start_controller(env, beta=1e-6), 0, rng())  # holds the start: 9 cm away
        assert not held["success"]
        ok = kinematic_baseline(env, 0, rng())
        assert ok["success"] and env.success(ok["X"][-1]) and not env.success(ok["X"][0])
        # the depth clause on its own: points within 5 mm but not deep enough
        env.reset(0, rng())
        q_up = env.kin.ik(env.tool_target(0) + [0, 0, 3e-3], seed=env.target_q(0))
        x_up = env.set_joint_state(q_up)
        assert np.linalg.norm(env.actual_point_error(), axis=1).max() < env.tolerance
        if name == "lego":
            assert not env.success(x_up)  # 3 mm above: resting on the studs' caps, not seated
            q_half = env.kin.ik(env.tool_target(0) + [0, 0, 0.5e-3], seed=env.target_q(0))
            assert env.success(env.set_joint_state(q_half))
        else:
            assert env.success(x_up)  # 3 mm up is still 4 cm down the peg
    # the ring's depth clause: with a loose tolerance, 3 cm above the base is less than 2 cm down
    env = ArmEnv("ring", scene_options=None)
    env.reset(0, rng())
    object.__setattr__(env, "tolerance", 10 * CM)
    q_high = env.kin.ik(env.tool_target(0) + [0, 0, 3.5 * CM], seed=env.target_q(0))
    env.set_joint_state(q_high)
    assert not env.success()


# ---- the start controller ------------------------------------------------------------------

def test_inertia_scaled_start_controller_holds_and_explores_where_the_2d_gains_blow_up():
    env = ArmEnv("ring")

    def excursion(pol, seeds):
        out = []
        for s in seeds:
            X = rollout(env, pol, 0, rng(s))["X"]
            p = X[:, env.index["point_err"]].reshape(env.T, -1, 3)[:, 0]
            out.append(np.linalg.norm(p - p[0], axis=1).max())
        return np.array(out)

    assert excursion(start_controller(env, beta=1e-6), [0]).max() < 1e-4  # holds still
    e = excursion(start_controller(env, beta=0.02), [0, 1])
    assert np.all((e > 3e-3) & (e < 2 * CM))  # explores by ~1 cm
    # the 2D gains are unstable: without the safety controller they threw the object 32-39 cm; with
    # it the wrist oscillates at up to its velocity limit and the object shakes by centimetres
    from minigps_worlds.arm7.model import VELOCITY_LIMIT
    X = rollout(env, limit_scaled_controller(env, noise=0.0), 0, rng(0))["X"]
    assert excursion(limit_scaled_controller(env, noise=0.0), [0]).min() > 1 * CM
    wrist = X[env.T // 2:, env.index["qdot"]][:, 5]
    assert np.abs(wrist).max() > 0.5 * VELOCITY_LIMIT[5] and np.sum(np.diff(np.sign(wrist)) != 0) > 10


def test_start_controller_with_a_spin_turns_the_wrist_roll_at_the_rate_and_leaves_the_rest():
    """The caps' start controller (spin): the roll's PD tracks a reference turning at ``rate``
    from ``start``; before then and on every other joint it is the plain PD."""
    env = ArmEnv("bottle")
    rate, start = 3.1, 1.5
    plain = start_controller(env, beta=1e-6)
    spun = start_controller(env, beta=1e-6, spin={"rate": rate, "start": start})
    assert np.array_equal(spun.K, plain.K) and np.array_equal(spun.C, plain.C)
    on = np.arange(env.T) * env.dt >= start
    assert np.array_equal(spun.k[~on], plain.k[~on]) and np.array_equal(spun.k[:, :6], plain.k[:, :6])
    X = rollout(env, spun, 0, rng())["X"]  # the cap is 8 cm above the bottle: the roll turns freely
    roll = X[:, env.index["qdot"]][:, 6]
    late = np.arange(env.T) * env.dt >= start + 1.0  # a second to settle (bandwidth 6 rad/s)
    assert np.all(np.abs(roll[late] - rate) < 0.1 * rate)
    assert np.all(np.abs(roll[np.arange(env.T) * env.dt < start]) < 0.05)  # still before it
    q = X[:, env.index["q"]]
    assert np.abs(q[-1, :6] - q[0, :6]).max() < 0.01  # the other joints hold the start pose
    with pytest.raises(ValueError, match="spin joint"):
        start_controller(env, spin={"rate": rate, "start": start, "joint": 7})
    with pytest.raises(ValueError, match="spin rate"):
        start_controller(env, spin={"rate": np.nan, "start": start})


# ---- learning --------------------------------------------------------------------------------

def one_training_iteration(env, rng):
    """One iteration of minigps.trajopt.train on the arm: the one place this test calls it."""
    from minigps import cost as costs
    from minigps.trajopt import Settings, train

    weights = np.ones(env.T)
    weights[-1] = 10.0
    cost = costs.manipulation_cost(env, weights=weights, velocity_weight=1e-3,
                                   torque_weight=1e-2 / env.torque_limit**2)
    result = train(env, cost, [start_controller(env, 0, beta=0.05)], Settings(iterations=1, epsilon=10.0, n_samples=5), rng)
    return result.controllers, result.history


def test_one_trajopt_iteration_runs_on_the_arm():
    env = ArmEnv("lego", perturbation=0.5 * CM)
    (ctl,), history = one_training_iteration(env, rng(0))
    assert ctl.K.shape == (env.T, 7, env.dX) and np.all(np.isfinite(ctl.K)) and np.all(np.isfinite(ctl.k))
    row = history.rows[0]
    assert row.samples == 5 and np.isfinite(row.predicted_cost) and row.kl > 0
    # final_distance is |p - p*| over all points stacked: each of the 3 points stays ~9 cm away
    assert 8 * CM < row.final_distance / np.sqrt(env.n_points) < 12 * CM


# ---- pictures -------------------------------------------------------------------------------

def test_rendering_works_offscreen_and_prints_nothing(capfd):
    env = ArmEnv("lego")
    x = env.reset(0, rng())
    img = render.frame(env, x, width=64, height=48)
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8 and img.std() > 5
    imgs = render.images(env, np.stack([x, x]), view="scene", width=32, height=24)
    assert imgs.shape == (2, 24, 32, 3)
    out, err = capfd.readouterr()
    assert out == "" and err == ""


def test_decoupled_joint_model_against_integration_and_monte_carlo():
    from minigps_worlds.arm7 import recipe
    m, c, dt, kp, kd = 0.046, 0.1, 0.05, 0.046 * 36, 2 * 6 * 0.046
    Phi, G = recipe.held_torque_step(m, c, dt)
    s, u, h = np.array([0.02, -0.3]), 0.4, 1e-5  # fine explicit integration of m qdd = u - c qd
    x = s.copy()
    for _ in range(int(round(dt / h))):
        x = x + h * np.array([x[1], (u - c * x[1]) / m])
    np.testing.assert_allclose(Phi @ s + G * u, x, rtol=1e-3)
    std = recipe.stationary_std(m, c, dt, kp, kd)
    r, A = rng(3), Phi - np.outer(G, [kp, kd])
    S = np.zeros((4000, 2))
    for _ in range(200):  # 200 steps x 4000 chains, far past the ~0.2 s settling time
        S = S @ A.T + np.outer(r.standard_normal(4000), G)
    assert abs(S[:, 0].std() / std - 1) < 0.05
    with pytest.raises(ValueError, match="unstable"):
        recipe.stationary_std(m, c, dt, 2 * 10.0, 0.5 * 10.0)  # the 2D recipe's wrist gains


def test_a_scene_can_add_world_bodies_and_a_success_condition():
    """What later scenes build on: extra world-level bodies and a further success condition."""
    import dataclasses
    base = SCENES["ring"]()
    extra = '<body name="loose" pos="0.3 -0.4 -0.38"><freejoint/><geom class="fixture" type="box" size="0.01 0.01 0.01"/></body>'
    env = ArmEnv(dataclasses.replace(base, world=extra, check=lambda env, x: env.t is not None and env.t >= 3))
    assert env.model.nbody == ArmEnv("ring").model.nbody + 1
    env.reset(0, rng())
    x = env.set_joint_state(env.target_q(0))
    assert not env.success(x)  # points on target, but the extra condition (t >= 3) fails
    for _ in range(3):
        x = env.step(np.zeros(7))
    assert env.success(x)


@pytest.mark.parametrize("name", NAMES)
def test_a_finer_step_holds_random_full_torques_under_1mm(name):
    """The contact model is sound: with 100 substeps (0.5 ms steps; every solref time constant
    shrinks with the step, to 1 ms) random full torques for whole rollouts sink under 1 mm
    (measured worst 0.34 mm lego, 0.40 mm ring over 3 seeds x 2 start poses), and the baseline
    still seats. The default 2 ms step trades that for ~3x speed (worst 1.8-2.7 mm there, above)."""
    env = ArmEnv(name, substeps=100)
    worst, _ = random_full_torques(env)
    assert worst < 0.8e-3, f"{name}: penetration {worst * 1e3:.2f} mm at 0.5 ms steps"
    assert rollout(env, KinematicBaseline(env, 0), 0, rng())["success"]
