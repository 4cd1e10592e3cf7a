"""The arm environment: the environment protocol of DESIGN.md on a MuJoCo scene (Section VII).

State x = [q (7), qdot (7), point velocities (3P), p - p* (3P), previous torque (7)], dX = 39 for
three object points, 33 for two. p* are the object points when fully inserted into the *nominal*
fixture; a perturbation moves the real fixture (a mocap body) at ``reset`` and never shows in x.
Torques (N m, clipped to the PR2's limits) are held for dt = 0.05 s (20 Hz) and pass the PR2's
safety controller at every physics step (the joint torque is clipped into a band around the
velocity limits, model.safety_actuators: the arm moves no faster than the real one; the state
holds the commanded u), simulated in 25 MuJoCo steps of 2 ms (implicitfast, elliptic cones, impratio 10, contact margin 0, solref 0.004 s:
the contact model is fixed here, before any controller is tuned, because a controller learned at
one contact stiffness fails at another).
"""
import numpy as np

from minigps import validate

from . import _gl  # noqa: F401
import mujoco

from .model import TABLE_Z, TIMESTEP, TORQUE_LIMIT, Kinematics, compose
from .scenes import SCENES, Scene

CM = 0.01
START_OFFSET = np.array([-0.03, 0.03, 0.08])  # m: start tool position minus the target's (9.1 cm)
DEFAULT_TARGET = (0.60, -0.20)  # m: the fixture's position on the table


def _yaw_quat(yaw):
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def _yaw_rot(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ArmEnv:
    """The 7-DoF arm holding a scene's object over its fixture.

    scene: a ``Scene`` or a name in ``SCENES`` ("lego", "ring"); targets: list of (x, y) fixture
    positions on the table, one per condition (default one, (0.60, -0.20) m); perturbation: m,
    the std of each horizontal component of the fixture displacement d (``"gaussian"``, training)
    or its length in a uniformly random direction (``"radius"``, testing); T (100 steps = 5 s),
    dt (0.05 s), substeps (25, each ``TIMESTEP`` = 2 ms; more substeps give a finer step, and every
    contact's solref time constant shrinks with it, kept at 2 steps: 100 substeps = 0.5 ms steps
    hold even violent impacts under 1 mm, at ~3x the cost); start_offset: (3,) m, where the tool
    starts relative to its inserted position (same orientation, at rest): the one start recipe of
    every scene (default (-3, 3, 8) cm, 9.1 cm away); scene_options: keyword arguments for the
    scene's builder (``scenes.lego`` / ``scenes.ring``) when ``scene`` is a name; start_position:
    None (default: each condition starts ``start_offset`` from its own target) or (3,) m, one
    absolute tool position (same orientation, at rest) from which every condition starts, with the
    same joint angles (IK seeded at the mean of the conditions' inserted poses), as the robot of
    Section VII-B did (``start_offset`` is then unused; the kinematic baseline assumes it).

    Attributes: dX, dU (7), T, dt, index (slices q, qdot, point_vel, point_err, prev_u), scene,
    n_points, conditions ((C, 2) m), tolerance (m), torque_limit (7,), model, data (MuJoCo),
    kin (``Kinematics`` on a separate MjData); after reset: condition, offset (3,) the fixture's
    pose change (dx, dy, yaw), t, penetration (deepest contact since reset, m, when
    ``track_penetration`` is True: then every 2 ms step is checked).
    """

    INDEX_KEYS = ("q", "qdot", "point_vel", "point_err", "prev_u")

    def __init__(self, scene="lego", targets=None, perturbation=0.0, perturbation_mode="gaussian", T=100,
                 dt=0.05, substeps=25, start_offset=START_OFFSET, scene_options=None, start_position=None):
        if isinstance(scene, str):
            if scene not in SCENES:
                raise ValueError(f"scene must be a Scene or one of {sorted(SCENES)}, got {scene!r}")
            scene = SCENES[scene](**(scene_options or {}))
        elif not isinstance(scene, Scene):
            raise TypeError(f"scene must be a Scene or a name, got {type(scene).__name__}")
        self.scene = scene
        targets = np.asarray([DEFAULT_TARGET] if targets is None else targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 2 or len(targets) == 0 or not np.all(np.isfinite(targets)):
            raise ValueError(f"targets must be a non-empty list of (x, y) positions in metres, got {targets!r}")
        self.conditions = targets
        self.perturbation = validate.positive("perturbation", perturbation, allow_zero=True)
        if perturbation_mode not in ("gaussian", "radius"):
            raise ValueError(f"perturbation_mode must be 'gaussian' or 'radius', got {perturbation_mode!r}")
        self.perturbation_mode = perturbation_mode
        self.T = validate.count("T", T, minimum=2)
        self.dt = validate.positive("dt", dt)
        self.substeps = validate.count("substeps", substeps, minimum=1)
        self.start_offset = validate.array("start_offset", start_offset, (3,))
        fixture = (f'<body name="fixture" mocap="true" pos="{targets[0, 0]:g} {targets[0, 1]:g} {TABLE_Z:g}">\n'
                   f'{scene.fixture}</body>\n{scene.world}')
        if scene.bodies:
            fixture += f'<frame pos="{targets[0, 0]:g} {targets[0, 1]:g} {TABLE_Z:g}">\n{scene.bodies}</frame>'
        self.model = compose(scene.held, fixture, scene.extra)
        self.model.opt.timestep = self.dt / self.substeps
        if self.model.opt.timestep > TIMESTEP * (1 + 1e-9):
            raise ValueError(f"dt / substeps must be at most {TIMESTEP} s (contact needs it), got "
                             f"{self.model.opt.timestep:g}")
        refine = self.model.opt.timestep / TIMESTEP  # < 1: a finer step, with stiffer contacts to match
        self.model.geom_solref[:, 0] *= refine
        self.model.eq_solref[:, 0] *= refine
        self.data = mujoco.MjData(self.model)
        self.kin = Kinematics(self.model)
        self._qadr, self._dadr = self.kin.qadr, self.kin.dadr
        self._tool_body = self.model.site_bodyid[self.kin.site]
        self.torque_limit = TORQUE_LIMIT.copy()
        self.tolerance = scene.tolerance
        self.dU, P = 7, scene.n_points
        self.n_points = P
        sizes = dict(q=7, qdot=7, point_vel=3 * P, point_err=3 * P, prev_u=7)
        self.index, k = {}, 0
        for key in self.INDEX_KEYS:
            self.index[key] = slice(k, k + sizes[key])
            k += sizes[key]
        self.dX = k
        self._held_geoms = np.flatnonzero(self.model.geom_bodyid == self._tool_body)
        self._jac = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        self._q_target = [self.kin.ik(self.tool_target(c)) for c in range(len(targets))]
        self._q_start = []
        self.start_position = None if start_position is None else validate.array("start_position", start_position, (3,))
        if self.start_position is not None:
            seed = np.mean(self._q_target, axis=0)
            try:
                q = self.kin.ik(self.start_position, seed=self.kin.ik(np.mean([self.tool_target(c) for c in
                                                                                range(len(targets))], axis=0), seed=seed))
            except ValueError:
                raise ValueError(f"start_position {self.start_position} is out of the arm's reach") from None
            self._q_start = [q] * len(targets)
        for c in range(len(targets) if self.start_position is None else 0):
            try:
                self._q_start.append(self.kin.ik(self.tool_target(c) + self.start_offset, seed=self._q_target[c]))
            except ValueError:
                raise ValueError(f"the start of condition {c} is out of the arm's reach") from None
        self.track_penetration = False
        self.t = None

    # ---- conditions, targets, start poses -----------------------------------------------

    def check_condition(self, condition):
        """``condition`` as an int index into ``conditions``; ValueError naming it otherwise."""
        return validate.index("condition", condition, len(self.conditions))

    def fixture_origin(self, condition, offset=(0.0, 0.0, 0.0)):
        """(position (3,), yaw) of the fixture frame in ``condition`` with pose change ``offset``."""
        c = self.check_condition(condition)
        o = np.asarray(offset, dtype=float)
        return np.array([self.conditions[c, 0] + o[0], self.conditions[c, 1] + o[1], TABLE_Z]), float(o[2])

    def tool_target(self, condition, offset=(0.0, 0.0, 0.0)):
        """The tool frame's position (3,) m when the object is inserted into the fixture."""
        p, yaw = self.fixture_origin(condition, offset)
        return p + _yaw_rot(yaw) @ self.scene.tool_target

    def target_points(self, condition, offset=(0.0, 0.0, 0.0)):
        """p*: (P, 3) m, the object points when inserted into the fixture moved by ``offset``."""
        p, yaw = self.fixture_origin(condition, offset)
        R = _yaw_rot(yaw)
        return p + (self.scene.tool_target + self.scene.points) @ R.T

    def start_q(self, condition):
        """Start joint angles (7,) rad: the tool ``start_offset`` from its inserted position, by IK."""
        return self._q_start[self.check_condition(condition)].copy()

    def target_q(self, condition):
        """Joint angles (7,) rad with the object inserted into the nominal fixture (IK)."""
        return self._q_target[self.check_condition(condition)].copy()

    def sample_offset(self, rng):
        """Draw the fixture's pose change (dx, dy, yaw) from ``rng`` (see the class and ``Scene.pose``)."""
        s = self.perturbation
        if s == 0.0:
            return np.zeros(3)
        if self.perturbation_mode == "gaussian":
            d = s * rng.standard_normal(2)
        else:
            a = rng.uniform(0.0, 2.0 * np.pi)
            d = s * np.array([np.cos(a), np.sin(a)])
        return self.scene.pose(d, rng)

    # ---- the protocol ------------------------------------------------------------------

    def reset(self, condition, rng, offset=None):
        """Start a rollout at rest in the start pose; returns x_0 (dX,).

        condition: int; rng: np.random.Generator (draws the perturbation); offset: optional given
        fixture displacement instead of a drawn one: (2,) m (turned into a pose by the scene's
        rule, with the corner drawn from rng) or (3,) (dx, dy, yaw).
        """
        c = self.check_condition(condition)
        validate.rng("rng", rng)
        if offset is None:
            offset = self.sample_offset(rng)
        else:
            offset = np.asarray(offset, dtype=float)
            if offset.shape == (2,):
                offset = self.scene.pose(validate.array("offset", offset, (2,)), rng)
            offset = validate.array("offset", offset, (3,))
        self.condition, self.offset = c, offset
        self._p_star = self.target_points(c)
        self._p_star_actual = self.target_points(c, offset)
        mujoco.mj_resetData(self.model, self.data)
        pos, yaw = self.fixture_origin(c, offset)
        self.data.mocap_pos[0], self.data.mocap_quat[0] = pos, _yaw_quat(yaw)
        self.data.qpos[self._qadr] = self.start_q(c)
        R, o = _yaw_rot(yaw), self.fixture_origin(0)[0]  # free bodies move with the fixture
        for j in np.flatnonzero(self.model.jnt_type == mujoco.mjtJoint.mjJNT_FREE):
            a = self.model.jnt_qposadr[j]
            self.data.qpos[a:a + 3] = pos + R @ (self.model.qpos0[a:a + 3] - o)
            mujoco.mju_mulQuat(self.data.qpos[a + 3:a + 7], _yaw_quat(yaw), self.model.qpos0[a + 3:a + 7])
        self.t, self.prev_u, self.penetration = 0, np.zeros(7), 0.0
        if self.scene.hooks is not None:
            self.scene.hooks.reset(self)
        mujoco.mj_forward(self.model, self.data)
        return self.state()

    def step(self, u):
        """Apply torque u: (7,) N m (clipped to ``torque_limit``, then by the safety controller at every
        2 ms step to [k_v (-v_max - qdot), k_v (v_max - qdot)]) for dt; returns x (dX,)."""
        if self.t is None:
            raise RuntimeError("call reset(condition, rng) before step(u)")
        u = np.clip(validate.array("u", u, (7,)), -self.torque_limit, self.torque_limit)
        self.data.ctrl[:7] = u  # the motors in the joints' order; MuJoCo applies the safety band (model.py)
        if self.track_penetration:
            for _ in range(self.substeps):
                mujoco.mj_step(self.model, self.data)
                self.penetration = max(self.penetration, self.deepest_contact())
        else:
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        mujoco.mj_kinematics(self.model, self.data)  # positions and Jacobians at the new state
        mujoco.mj_comPos(self.model, self.data)
        self.prev_u, self.t = u, self.t + 1
        if self.scene.hooks is not None:
            self.scene.hooks.step(self)
        return self.state()

    # ---- state ---------------------------------------------------------------------------

    def joint_state(self):
        """(q (7,) rad, qdot (7,) rad/s) of the simulated arm."""
        return self.data.qpos[self._qadr].copy(), self.data.qvel[self._dadr].copy()

    def set_joint_state(self, q, qdot=None):
        """Put the arm at q (7,) rad with velocity qdot (7,) rad/s (default 0); returns x (dX,)."""
        if self.t is None:
            raise RuntimeError("call reset(condition, rng) before set_joint_state")
        self.data.qpos[self._qadr] = validate.array("q", q, (7,))
        self.data.qvel[self._dadr] = 0.0 if qdot is None else validate.array("qdot", qdot, (7,))
        mujoco.mj_forward(self.model, self.data)
        return self.state()

    def tool_pose(self):
        """(position (3,) m, rotation (3, 3)) of the tool frame now."""
        s = self.kin.site
        return self.data.site_xpos[s].copy(), self.data.site_xmat[s].reshape(3, 3).copy()

    def points(self):
        """World positions of the object points now: (P, 3) m."""
        p, R = self.tool_pose()
        return p + self.scene.points @ R.T

    def point_velocities(self):
        """Velocities of the object points now: (P, 3) m/s, v_o + w x (p - o) of the tool body."""
        jp, jr = self._jac
        o = self.data.site_xpos[self.kin.site]
        mujoco.mj_jac(self.model, self.data, jp, jr, o, self._tool_body)
        qd = self.data.qvel
        v, w = jp @ qd, jr @ qd
        W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])  # w x (np.cross is slow)
        return v + (self.points() - o) @ W.T

    def state(self):
        """x: (dX,) = [q, qdot, point_vel, p - p*_nominal, prev_u] (see ``index``)."""
        q, qd = self.joint_state()
        return np.concatenate([q, qd, self.point_velocities().ravel(), (self.points() - self._p_star).ravel(),
                               self.prev_u])

    def mass_matrix(self, q=None):
        """The joint-space inertia (7, 7) kg m^2 at q (default: now)."""
        return self.kin.mass_matrix(self.joint_state()[0] if q is None else q)

    # ---- verdicts ------------------------------------------------------------------------

    def _points_of(self, x):
        if x is None:
            return self.points()
        x = validate.array("x", x, (self.dX,))
        return x[self.index["point_err"]].reshape(-1, 3) + self._p_star

    def actual_point_error(self, x=None):
        """p - p*_actual: (P, 3) m, from the *real* (perturbed) targets, now or at state x (dX,)."""
        if self.t is None:
            raise RuntimeError("call reset(condition, rng) first")
        return self._points_of(x) - self._p_star_actual

    def depth(self, x=None):
        """Height (m) of the scene's depth point above the real fixture frame, now or at state x."""
        p = self._points_of(x)[self.scene.depth_point]
        pos, yaw = self.fixture_origin(self.condition, self.offset)
        return float((_yaw_rot(yaw).T @ (p - pos))[2])

    def success(self, x=None):
        """The scene's test at state x (default: now): every point within ``tolerance`` of its real
        target and the object deep enough (lego: seated, its bottom within 1 mm of the lower
        block's top; ring: at least 2 cm down the peg), and the scene's ``check`` if it has one."""
        close = np.all(np.linalg.norm(self.actual_point_error(x), axis=1) < self.tolerance)
        ok = close and self.depth(x) <= self.scene.depth_goal
        return bool(ok and (self.scene.check is None or self.scene.check(self, x)))

    # ---- contact ---------------------------------------------------------------------------

    def deepest_contact(self):
        """The deepest penetration (m, >= 0) among the current contacts."""
        n = self.data.ncon
        return float(max(0.0, -np.min(self.data.contact.dist[:n]))) if n else 0.0

    def contact_force(self):
        """Net contact force (3,) N on the held object from everything it touches, now."""
        f6, total = np.zeros(6), np.zeros(3)
        for i in range(self.data.ncon):
            con = self.data.contact[i]
            b1, b2 = self.model.geom_bodyid[con.geom1], self.model.geom_bodyid[con.geom2]
            if self._tool_body not in (b1, b2):
                continue
            mujoco.mj_contactForce(self.model, self.data, i, f6)
            f = con.frame.reshape(3, 3).T @ f6[:3]  # the force of geom1 on geom2, in the world
            total += f if b2 == self._tool_body else -f
        return total
