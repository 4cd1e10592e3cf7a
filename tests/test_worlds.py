"""The 2D worlds (minigps_worlds): protocol, determinism, contact, the kinematic baseline, input checks."""
import itertools
import pathlib
import time

import numpy as np
import pytest

pymunk = pytest.importorskip("pymunk")

from minigps_worlds import (CM, KinematicBaseline, PegInSlot, RingOnPost, draw, filmstrip,  # noqa: E402
                            kinematic_baseline, rollout)

TASKS = [PegInSlot, RingOnPost]
ROOT = pathlib.Path(__file__).resolve().parents[1]


def rng(seed=0):
    return np.random.default_rng(seed)


@pytest.fixture(scope="module", params=TASKS, ids=lambda E: E.__name__)
def env(request):
    return request.param()


def noisy(env, scale=0.3):
    """The baseline plus rng-driven torque noise: a policy that uses the rollout's rng."""
    base = KinematicBaseline(env, 0)
    lim = np.asarray(env.arm.torque_limit)
    return lambda t, x, r: base.act(t, x) + scale * lim * r.standard_normal(env.dU)


# ---- protocol ---------------------------------------------------------------------------------

def test_attributes_and_index(env):
    assert env.dU == 3 and env.dt == 0.05 and env.T >= 50 and env.cm == CM == 0.01
    assert set(env.index) == {"q", "qdot", "point_vel", "point_err", "prev_u"}
    covered = np.zeros(env.dX, int)
    for s in env.index.values():
        covered[s] += 1
    assert np.all(covered == 1)  # the slices tile [0, dX) without overlap
    P = env.n_points
    assert P == (3 if isinstance(env, PegInSlot) else 2)
    sizes = {k: s.stop - s.start for k, s in env.index.items()}
    assert sizes == dict(q=3, qdot=3, point_vel=2 * P, point_err=2 * P, prev_u=3)
    assert env.dX == 9 + 4 * P


def test_state_blocks(env):
    x0 = env.reset(0, rng())
    assert x0.shape == (env.dX,)
    ix = env.index
    np.testing.assert_allclose(x0[ix["q"]], env.start_q(0), atol=1e-12)
    assert np.all(x0[ix["qdot"]] == 0) and np.all(x0[ix["point_vel"]] == 0) and np.all(x0[ix["prev_u"]] == 0)
    # the start is above the target, the object clear of the fixture
    np.testing.assert_allclose(x0[ix["point_err"]].reshape(-1, 2), np.tile(env.start_offset, (env.n_points, 1)),
                               atol=1e-12)
    assert len(env.contacts()) == 0
    base = KinematicBaseline(env, 0)
    X, P, V = [x0], [env.points()], [env.point_velocities()]
    for t in range(env.T - 1):
        u = base.act(t, X[-1])
        x = env.step(u)
        assert x.shape == (env.dX,)
        np.testing.assert_array_equal(x[ix["prev_u"]], np.clip(u, -np.array(env.arm.torque_limit),
                                                                 env.arm.torque_limit))
        np.testing.assert_allclose(x[ix["point_err"]], (env.points() - env.target_points(0)).ravel(), atol=1e-15)
        np.testing.assert_allclose(x[ix["point_vel"]], env.point_velocities().ravel(), atol=1e-15)
        X.append(x)
        P.append(env.points())
        V.append(env.point_velocities())
    X, P, V = np.array(X), np.array(P), np.array(V)
    # over a 20 Hz step, the points' displacement is roughly the trapezoid of their velocities
    fd = (P[1:] - P[:-1]) / env.dt
    mid = (V[1:] + V[:-1]) / 2
    assert np.abs(fd - mid).max() < 0.2 * np.abs(V).max()
    # joint angles: forward kinematics of q reproduces the simulated points to < 0.1 mm
    for x, p in zip(X, P):
        np.testing.assert_allclose(env.arm.points(x[ix["q"]], env.scene.points_local), p, atol=1e-4)


@pytest.mark.parametrize("E", TASKS, ids=lambda E: E.__name__)
def test_point_velocity_is_the_derivative_of_the_points(E):
    """With a fine control step, differences of the points match the reported velocities.

    Chipmunk's step first moves the bodies with their current velocities, then solves for the new
    ones (x_k+1 = x_k + h v_k), so the forward difference (p_k+1 - p_k) / h is the one to match v_k."""
    env = E(dt=0.0025, substeps=1)
    env.reset(0, rng())
    P, V = [], []
    for k in range(200):  # 0.5 s of smooth torques, in free space
        tau = 0.5 * np.array([np.sin(6 * k * env.dt), np.cos(5 * k * env.dt), np.sin(9 * k * env.dt)])
        env.step(tau * np.asarray(env.arm.torque_limit))
        P.append(env.points())
        V.append(env.point_velocities())
    P, V = np.array(P), np.array(V)
    assert len(env.contacts()) == 0 and np.abs(V).max() > 0.05
    fd = (P[1:] - P[:-1]) / env.dt
    assert np.abs(fd - V[:-1]).max() < 3e-3 * np.abs(V).max()


def test_point_err_uses_the_nominal_target_under_perturbation():
    env = PegInSlot(perturbation=2 * CM)
    x = env.reset(0, rng(3))
    assert np.abs(env.offset[0]) > 0
    np.testing.assert_allclose(x[env.index["point_err"]], (env.points() - env.target_points(0)).ravel())
    np.testing.assert_allclose(env.actual_point_error(), env.points() - env.target_points(0) - env.offset)
    np.testing.assert_allclose(env.actual_point_error(x), env.actual_point_error())


def test_perturbation_modes():
    r = rng(5)
    lat = PegInSlot(perturbation=2 * CM, perturbation_mode="radius")
    offs = np.array([lat.sample_offset(r) for _ in range(50)])
    np.testing.assert_allclose(np.abs(offs[:, 0]), 2 * CM)
    assert np.all(offs[:, 1] == 0) and len(np.unique(np.sign(offs[:, 0]))) == 2
    planar = PegInSlot(perturbation=2 * CM, perturbation_mode="radius", perturbation_axes="planar")
    offs = np.array([planar.sample_offset(r) for _ in range(50)])
    np.testing.assert_allclose(np.linalg.norm(offs, axis=1), 2 * CM)
    g = PegInSlot(perturbation=1 * CM)
    offs = np.array([g.sample_offset(r) for _ in range(2000)])
    assert abs(offs[:, 0].std() - CM) < 0.1 * CM and np.all(offs[:, 1] == 0)
    assert np.all(PegInSlot().sample_offset(r) == 0)


def test_conditions_and_start_position():
    targets = [(0.36, -0.20), (0.44, -0.18)]
    env = RingOnPost(targets=targets, start_position=(0.40, -0.10))
    for c in range(2):
        x = env.reset(c, rng())
        np.testing.assert_allclose(env.points()[1], (0.40, -0.10), atol=1e-12)  # the legs' tip midpoint
        np.testing.assert_allclose(env.target_nominal, targets[c])
        np.testing.assert_allclose(x[env.index["point_err"]].reshape(-1, 2)[1], np.subtract((0.40, -0.10), targets[c]),
                                   atol=1e-12)
    with pytest.raises(ValueError, match="reach|limits"):
        PegInSlot(targets=[(2.0, 0.0)])


# ---- determinism ------------------------------------------------------------------------------

@pytest.mark.parametrize("E", TASKS, ids=lambda E: E.__name__)
def test_deterministic_given_the_seed(E):
    env = E(perturbation=2 * CM)
    a = rollout(env, noisy(env), 0, rng(11), frames=False)
    b = rollout(env, noisy(env), 0, rng(11), frames=False)
    np.testing.assert_array_equal(a["X"], b["X"])
    np.testing.assert_array_equal(a["U"], b["U"])
    # a different seed: a different fixture displacement, and (same controls) different states
    env2 = E(perturbation=2 * CM)
    base = KinematicBaseline(env2, 0)
    c = rollout(env2, base, 0, rng(1), frames=False)
    d = rollout(env2, base, 0, rng(2), frames=False)
    assert c["offset"][0] != d["offset"][0]
    assert not np.array_equal(c["X"], d["X"])


# ---- contact ----------------------------------------------------------------------------------

def _penetration(env):
    """Deepest overlap (m) between the held object and the fixture right now."""
    deepest = 0.0
    for a in env._bodies[-1].shapes:
        for b in env._space.static_body.shapes:
            if not a.bb.intersects(b.bb):
                continue
            try:
                pts = a.shapes_collide(b).points
            except AssertionError:  # pymunk asserts on an empty contact set
                continue
            deepest = max([deepest] + [-p.distance for p in pts])
    return deepest


@pytest.mark.parametrize("E", TASKS, ids=lambda E: E.__name__)
def test_full_torque_never_passes_through_the_fixture(E):
    """Drive the object into the fixture with every corner of the torque box, from above the
    fixture and from halfway in; the overlap stays under 2 mm (clearances are 0.4 mm, walls 5 cm)."""
    env = E(T=40)
    lim = np.asarray(env.arm.torque_limit)
    worst = 0.0
    for signs, start in itertools.product(itertools.product([-1, 1], repeat=3), (0, 30)):
        base = KinematicBaseline(E(), 0)
        x = env.reset(0, rng())
        for t in range(env.T - 1 + start):
            x = env.step(base.act(t, x) if t < start else np.array(signs) * lim * 10)
            worst = max(worst, _penetration(env))
    assert worst < 2e-3, f"penetration {worst * 1e3:.2f} mm"


def test_aligned_peg_seats_and_misaligned_peg_jams():
    env = PegInSlot()
    assert rollout(env, KinematicBaseline(env, 0), 0, rng(), frames=False)["success"]
    for tilt in (-0.2, -0.1, 0.1, 0.2):  # about +-6 and +-11 degrees
        r = rollout(env, KinematicBaseline(env, 0, tilt=tilt), 0, rng(), frames=False)
        assert not r["success"]
        assert np.linalg.norm(r["error"], axis=1).max() > 1 * CM


# ---- the kinematic baseline (Table I) -----------------------------------------------------------

@pytest.mark.parametrize("E", TASKS, ids=lambda E: E.__name__)
def test_baseline_succeeds_unperturbed_and_fails_at_2cm(E):
    env = E()
    X, U, ok = kinematic_baseline(env, 0, rng())
    assert ok and X.shape == (env.T, env.dX) and U.shape == (env.T, env.dU)
    assert np.linalg.norm(env.actual_point_error(), axis=1).max() < 0.2 * CM
    for off in (-2 * CM, 2 * CM):
        _, _, ok = kinematic_baseline(env, 0, rng(), offset=(off, 0.0))
        assert not ok
    # sampled: 2 cm radius perturbations fail whatever the sign
    env = E(perturbation=2 * CM, perturbation_mode="radius")
    assert not any(kinematic_baseline(env, 0, rng(s), frames=False)[2] for s in range(3))


# ---- torques and bad input ----------------------------------------------------------------------

def test_torque_clipping(env):
    lim = np.asarray(env.arm.torque_limit)
    u = np.array([100.0, -100.0, 0.5 * lim[2]])
    env.reset(0, rng())
    x1 = env.step(u)
    np.testing.assert_array_equal(x1[env.index["prev_u"]], np.clip(u, -lim, lim))
    env.reset(0, rng())
    x2 = env.step(np.clip(u, -lim, lim))
    np.testing.assert_array_equal(x1, x2)


def test_bad_input(env):
    env.reset(0, rng())
    with pytest.raises(ValueError, match="u must have shape"):
        env.step(np.zeros(env.dU + 1))
    with pytest.raises(ValueError, match="u must have shape"):
        env.step(np.zeros((1, env.dU)))
    with pytest.raises(ValueError, match="u contains NaN"):
        env.step(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="u contains NaN"):
        env.step(np.array([0.0, np.inf, 0.0]))
    for bad in (1, -1, 1.0, "0", None, True):
        with pytest.raises(ValueError, match="condition"):
            env.reset(bad, rng())
    with pytest.raises(TypeError, match="rng"):
        env.reset(0, 0)
    with pytest.raises(ValueError, match="offset"):
        env.reset(0, rng(), offset=(np.nan, 0.0))
    with pytest.raises(ValueError, match="perturbation"):
        type(env)(perturbation=-1.0)
    with pytest.raises(ValueError, match="perturbation_mode"):
        type(env)(perturbation_mode="uniform")
    with pytest.raises(ValueError, match="targets"):
        type(env)(targets=[(0.4,)])
    with pytest.raises(RuntimeError, match="reset"):
        type(env)().step(np.zeros(3))


def test_set_joint_state_rebuilds_the_physical_state(env):
    """A state read from one world and written into a fresh one steps the same (up to the joint
    drift of Chipmunk's iterative solver, ~1e-5); the targets are public (p_star)."""
    u = np.array([0.8, -0.4, 0.2])
    env.reset(0, rng())
    for _ in range(5):
        env.step(u)
    q, qdot = env.joint_state()
    fresh = type(env)()
    fresh.reset(0, rng())
    x = fresh.set_joint_state(q, qdot, prev_u=env.prev_u)
    q2, qdot2 = fresh.joint_state()
    np.testing.assert_allclose(q2, q, atol=1e-12)
    np.testing.assert_allclose(qdot2, qdot, atol=1e-12)
    np.testing.assert_allclose(x, env.state(), atol=2e-4)  # point velocities: 1e-4 m/s of drift
    assert np.abs(env.step(u) - fresh.step(u)).max() < 1e-4
    np.testing.assert_allclose(env.p_star, env.target_points(0))
    np.testing.assert_allclose(env.p_star_actual, env.p_star + env.offset)
    np.testing.assert_allclose(env.state()[env.index["point_err"]], (env.points() - env.p_star).ravel())


# ---- kinematics ---------------------------------------------------------------------------------

def test_kinematics(env):
    arm, r = env.arm, rng(4)
    local = env.scene.points_local
    for _ in range(5):
        q = env.start_q(0) + 0.3 * r.standard_normal(3)
        J = arm.point_jacobian(q, local)
        eps = 1e-6
        fd = np.stack([(arm.points(q + eps * e, local) - arm.points(q - eps * e, local)) / (2 * eps)
                       for e in np.eye(3)], -1)
        np.testing.assert_allclose(J, fd, atol=1e-8)
        M = arm.mass_matrix(q)
        np.testing.assert_allclose(M, M.T)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        p = arm.points(q, env.scene.tip_local)[0]
        q2 = arm.ik(p, np.sum(q), env.scene.tip_local, elbow=int(np.sign(q[1])))
        np.testing.assert_allclose(arm.points(q2, env.scene.tip_local)[0], p, atol=1e-12)
        np.testing.assert_allclose(np.sum(q2), np.sum(q), atol=1e-12)


def test_mass_matrix_matches_the_simulator():
    """M(q) qddot = u for the simulated arm at rest with no contact (zero velocity, no damping effect)."""
    env = PegInSlot()
    u = np.array([0.3, -0.2, 0.05])
    x0 = env.reset(0, rng())
    env.substeps, env.h = 1, 1e-4  # one tiny step: qdot ~ h M^-1 u
    env.dt = 1e-4
    x1 = env.step(u)
    env.substeps, env.h, env.dt = 20, 0.05 / 20, 0.05
    qdd = (x1[env.index["qdot"]] - x0[env.index["qdot"]]) / 1e-4
    np.testing.assert_allclose(env.arm.mass_matrix(x0[env.index["q"]]) @ qdd, u, rtol=2e-2, atol=2e-3)


# ---- rollouts, drawing, speed, isolation ----------------------------------------------------------

def test_rollout_speed_and_frames():
    env = PegInSlot(T=100)
    base = KinematicBaseline(env, 0)
    rollout(env, base, 0, rng(), frames=False)
    t0 = time.perf_counter()
    r = rollout(env, base, 0, rng(), frames=False)
    elapsed = time.perf_counter() - t0
    assert elapsed < 0.2, f"T=100 rollout took {elapsed:.3f} s"
    r = rollout(env, base, 0, rng())
    assert len(r["frames"]) == env.T and r["frames"][-1].t == env.T - 1
    np.testing.assert_allclose(r["frames"][-1].points.ravel() - r["frames"][-1].targets_nominal.ravel(),
                               r["X"][-1][env.index["point_err"]])


def test_drawing():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    for E in TASKS:
        env = E(perturbation=1 * CM)
        r = rollout(env, KinematicBaseline(env, 0), 0, rng())
        fig = filmstrip(r["frames"], n=4)
        assert len(fig.axes) == 4
        plt.close(fig)
        ax = draw(env, view="scene", legend=True)
        draw(r["X"][10], env=env)
        plt.close("all")
        assert ax.get_xlim()[0] < env.target_nominal[0]


def test_algorithm_package_never_imports_the_worlds():
    for path in (ROOT / "minigps").glob("*.py"):
        assert "minigps_worlds" not in path.read_text(), path.name


def test_animation_smoke():
    import matplotlib
    matplotlib.use("Agg")
    from minigps_worlds import animate

    env = RingOnPost(T=3)
    r = rollout(env, lambda t, x: np.zeros(3), 0, rng())
    html = animate(r["frames"]).to_jshtml()
    assert "<img" in html or "img" in html


def test_works_with_the_learning_loop_sampler():
    """minigps.trajopt.sample (T states, T - 1 steps) runs on the worlds and is seed-deterministic."""
    from minigps import trajopt

    env = PegInSlot(T=20, perturbation=1 * CM)
    ctrl = trajopt.initial_controller(env.T, env.dX, env.dU, variance=0.01)
    X1, U1 = trajopt.sample(env, ctrl, 0, 2, rng(7))
    X2, U2 = trajopt.sample(env, ctrl, 0, 2, rng(7))
    assert X1.shape == (2, env.T, env.dX) and U1.shape == (2, env.T, env.dU)
    np.testing.assert_array_equal(X1, X2)
    np.testing.assert_array_equal(U1, U2)
