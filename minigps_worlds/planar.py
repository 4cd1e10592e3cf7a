"""Planar insertion worlds simulated with pymunk (Chipmunk 2): a torque-controlled arm holding an
object rigidly at its end effector, and a fixture (slot or post) to insert it into.

Units are SI: metres, kilograms, seconds, radians, newtons, newton metres. The paper's
perturbations are given in centimetres; here a "cm" is a real centimetre, ``env.cm = 0.01`` m,
and the held objects are 2 cm wide (the peg, the post), so a 2 cm perturbation is one object
width, as in the paper's ring task ("the peg would be placed about one ring-width away").

Physics choices (measured numbers in ``minigps_worlds/README.md``):

- Gravity is zero in the plane: the plane is a horizontal table top seen from above (gravity along
  the normal is carried by the table), or, equivalently, a vertical plane with perfect gravity
  compensation like the PR2's counterbalance (the reference GPS code also sets gravity to 0).
  Drawings show the insertion direction as "down" (-y).
- Control at 20 Hz (dt = 0.05 s) like the paper; the torque is held for the whole step and the
  physics takes ``substeps`` Chipmunk steps inside it (default 20, h = 2.5 ms).
- Only the held object collides (with the fixture); the links pass over the fixture, like an arm
  reaching over a table-top jig. Joint limits are hard (Chipmunk rotary limits); joint damping is
  viscous and applied implicitly by the solver; torques are clipped to ``arm.torque_limit``.

State (the paper's Section VII): x = [q, qdot, point velocities, p - p*, previous torque], with
p* the points' positions when the object is fully inserted in the *nominal* fixture. The fixture
itself may be displaced at ``reset`` (the target perturbation); the state never shows the
displacement ("the controller was unaware of the noise"), while ``success`` and
``actual_point_error`` use the real fixture.
"""
from dataclasses import dataclass

import numpy as np
import pymunk

from minigps import validate

from .arm import PlanarArm, rot

CM = 0.01  # metres per "cm": the unit of the paper's perturbations


# --------------------------------------------------------------------------------------------
# Geometry descriptions (shared by the simulator and the drawings)

@dataclass(frozen=True)
class Poly:
    """A convex polygon: vertices (k, 2), counter-clockwise, in its owner's local frame (m)."""
    vertices: np.ndarray


@dataclass(frozen=True)
class Circle:
    """A disc: centre (2,), radius (m), in its owner's local frame."""
    centre: np.ndarray
    radius: float


def box(x0, x1, y0, y1):
    """Axis-aligned rectangle [x0, x1] x [y0, y1] as a ``Poly``."""
    return Poly(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float))


def _poly_mass(shapes, density):
    """Mass (kg), centre of mass (2,) and moment about it (kg m^2) of polygons with a density (kg/m^2)."""
    m_tot, mc, parts = 0.0, np.zeros(2), []
    for s in shapes:
        v = [tuple(p) for p in s.vertices]
        area = pymunk.area_for_poly(v)
        m = density * area
        c = np.array(pymunk.Poly(None, v).center_of_gravity)
        I = pymunk.moment_for_poly(m, [tuple(p - c) for p in s.vertices])  # about its own centroid
        parts.append((m, c, I))
        m_tot += m
        mc += m * c
    com = mc / m_tot
    I_tot = sum(I + m * np.sum((c - com) ** 2) for m, c, I in parts)
    return m_tot, com, I_tot


@dataclass(frozen=True)
class Scene:
    """What a drawing needs besides the poses: the arm, the object and fixture shapes, the points.

    object_shapes are in the last link's frame; fixture_shapes in the fixture frame (origin = the
    target position of the object's tip, y = insertion direction reversed); points_local: (P, 2)
    in the last link's frame; tip_local: (2,) the object's reference point (goes to the target).
    """
    name: str
    arm: PlanarArm
    object_shapes: tuple
    fixture_shapes: tuple
    points_local: np.ndarray
    tip_local: np.ndarray


@dataclass(frozen=True)
class Frame:
    """A snapshot of a world, enough to draw it after the fact.

    t: step index; origins: (n+1, 2) joint positions and the flange, from the simulated bodies;
    theta: (n,) absolute link angles; fixture_origin: (2,) where the fixture actually is;
    nominal_origin: (2,) where the controller thinks it is; points: (P, 2) object points;
    targets_nominal, targets_actual: (P, 2); contacts: (k, 2) contact points on the object.
    """
    scene: Scene
    t: int
    origins: np.ndarray
    theta: np.ndarray
    fixture_origin: np.ndarray
    nominal_origin: np.ndarray
    points: np.ndarray
    targets_nominal: np.ndarray
    targets_actual: np.ndarray
    contacts: np.ndarray


# --------------------------------------------------------------------------------------------
# The arm

def default_arm(object_mass, object_com, object_moment, wrist=0.05, armature=(0.05, 0.03, 0.04),
                damping=(2.0, 1.0, 0.5), torque_limit=(6.0, 3.0, 1.0)):
    """The 3-link arm all tasks use, with the held object's mass folded into the last link.

    Links 0.30, 0.25 and ``wrist`` m long (the object is welded at the end of the wrist link);
    link masses 1.5, 1.0, 0.4 kg as uniform rods, plus rotor (armature) inertia ``armature``
    (0.05, 0.03, 0.04 kg m^2); joint damping ``damping`` (2.0, 1.0, 0.5 N m s/rad); torque limits
    ``torque_limit`` (6, 3, 1 N m); joint limits q1 in [-1.5, 2.0], q2 in [-2.8, -0.05]
    (one-sided, elbow up, like the PR2's elbow), q3 in [-2.8, 1.5] rad. object_com: (2,) in the
    wrist link's frame; object_moment (kg m^2) about it.

    The wrist's armature and damping keep it from being the cheapest joint to move: with a bare
    0.4 kg wrist (0.01 kg m^2) the learner's torque noise spun the object and it wedged in the slot.
    Time constants M_ii / c_i are 0.1-0.16 s, so the arm is well damped at the 20 Hz control rate.
    """
    L = (0.30, 0.25, wrist)
    m = (1.5, 1.0, 0.4)
    coms = [np.array([l / 2, 0.0]) for l in L]
    moments = [mi * li**2 / 12 + a for mi, li, a in zip(m, L, armature)]
    # fold the object into link 3
    m3 = m[2] + object_mass
    c3 = (m[2] * coms[2] + object_mass * np.asarray(object_com)) / m3
    I3 = (moments[2] + m[2] * np.sum((coms[2] - c3) ** 2)
          + object_moment + object_mass * np.sum((np.asarray(object_com) - c3) ** 2))
    return PlanarArm(lengths=L, masses=(m[0], m[1], m3), coms=(tuple(coms[0]), tuple(coms[1]), tuple(c3)),
                     moments=(moments[0], moments[1], I3), damping=tuple(damping),
                     torque_limit=tuple(torque_limit), q_min=(-1.5, -2.8, -2.8), q_max=(2.0, -0.05, 1.5))


# --------------------------------------------------------------------------------------------
# The environment

class InsertionEnv:
    """Base class of the insertion tasks: the pymunk world, the state, the Environment protocol.

    Subclasses set ``self.scene`` (object and fixture geometry, points) before calling
    ``_setup``. See ``PegInSlot`` and ``RingOnPost`` for the parameters.

    Attributes: dX, dU, T, dt (s), substeps, h (= dt / substeps, s), cm (= 0.01 m), index (dict of
    slices into x), n_points, tolerance (m), conditions ((C, 2) nominal target positions), arm,
    scene; after ``reset``: condition, offset (2,) m, target_nominal, target_actual (2,) m, t.
    """

    INDEX_KEYS = ("q", "qdot", "point_vel", "point_err", "prev_u")

    def _setup(self, *, targets, default_target, perturbation, perturbation_mode, perturbation_axes,
               start_offset, start_position, T, dt, substeps, tolerance, friction, iterations):
        if targets is None:
            targets = [default_target]
        targets = np.asarray(targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != 2 or len(targets) == 0 or not np.all(np.isfinite(targets)):
            raise ValueError(f"targets must be a non-empty list of (x, y) positions in metres, got {targets!r}")
        self.conditions = targets
        self.perturbation = validate.positive("perturbation", perturbation, allow_zero=True)
        if perturbation_mode not in ("gaussian", "radius"):
            raise ValueError(f"perturbation_mode must be 'gaussian' or 'radius', got {perturbation_mode!r}")
        if perturbation_axes not in ("lateral", "planar"):
            raise ValueError(f"perturbation_axes must be 'lateral' or 'planar', got {perturbation_axes!r}")
        self.perturbation_mode, self.perturbation_axes = perturbation_mode, perturbation_axes
        self.T = validate.count("T", T, 2)
        self.dt = validate.positive("dt", dt)
        self.substeps = validate.count("substeps", substeps, 1)
        self.h = self.dt / self.substeps
        self.tolerance = validate.positive("tolerance", tolerance)
        self.friction = validate.positive("friction", friction, allow_zero=True)
        self.iterations = validate.count("iterations", iterations, 1)  # Chipmunk aborts the process at 0
        self.cm = CM
        self.arm = self.scene.arm
        n, P = self.arm.n, len(self.scene.points_local)
        self.n_points = P
        self.dU = n
        sizes = dict(q=n, qdot=n, point_vel=2 * P, point_err=2 * P, prev_u=n)
        self.index, k = {}, 0
        for key in self.INDEX_KEYS:
            self.index[key] = slice(k, k + sizes[key])
            k += sizes[key]
        self.dX = k
        self.target_angle = -np.pi / 2  # the object points down (-y) when inserted
        if start_position is not None:
            start_position = validate.array("start_position", start_position, (2,))
        self.start_offset = validate.array("start_offset", start_offset, (2,))
        self._start_position = start_position
        # start and target configurations must be reachable and inside the joint limits
        for c in range(len(targets)):
            for what, p in (("start", self.start_tip(c)), ("target", targets[c])):
                try:
                    q = self.arm.ik(p, self.target_angle, self.scene.tip_local, elbow=-1)
                except ValueError:
                    raise ValueError(f"the {what} of condition {c} ({p}) is out of the arm's reach") from None
                if not self.arm.within_limits(q, margin=0.05):
                    raise ValueError(f"the {what} of condition {c} ({p}) needs joint angles {q} outside the limits")
        self._space = self._bodies = None
        self.t = None

    # ---- conditions and targets ----------------------------------------------------------

    def check_condition(self, condition):
        """``condition`` as an int index into ``conditions``; ValueError naming it otherwise."""
        return validate.index("condition", condition, len(self.conditions))

    def start_tip(self, condition):
        """Where the object's tip starts in ``condition``: (2,) m (the object points down)."""
        c = self.check_condition(condition)
        if self._start_position is not None:
            return self._start_position.copy()
        return self.conditions[c] + self.start_offset

    def start_q(self, condition):
        """The start joint angles of ``condition``: (n,) rad."""
        return self.arm.ik(self.start_tip(condition), self.target_angle, self.scene.tip_local, elbow=-1)

    def target_points(self, condition, offset=(0.0, 0.0)):
        """p*: (P, 2), the object points when fully inserted into the fixture at target + offset."""
        c = self.check_condition(condition)
        R = rot(self.target_angle)
        return (self.conditions[c] + validate.array("offset", offset, (2,))
                + (np.asarray(self.scene.points_local) - self.scene.tip_local) @ R.T)

    def sample_offset(self, rng):
        """Draw a fixture displacement (2,) m from ``rng`` per the perturbation settings."""
        validate.rng("rng", rng)
        if self.perturbation == 0.0:
            return np.zeros(2)
        s = self.perturbation
        if self.perturbation_axes == "lateral":
            if self.perturbation_mode == "gaussian":
                return np.array([s * rng.standard_normal(), 0.0])
            return np.array([s * (2.0 * rng.integers(2) - 1.0), 0.0])
        if self.perturbation_mode == "gaussian":
            return s * rng.standard_normal(2)
        a = rng.uniform(0.0, 2.0 * np.pi)
        return s * np.array([np.cos(a), np.sin(a)])

    # ---- the protocol --------------------------------------------------------------------

    def reset(self, condition, rng, offset=None):
        """Start a rollout: x_0 (dX,).

        condition: int, index into ``conditions``; rng: np.random.Generator, drives the fixture
        perturbation; offset: optional (2,) m, a given fixture displacement instead of a sampled
        one (for tests and tables). The arm starts at rest above the target, the object clear of
        the fixture.
        """
        c = self.check_condition(condition)
        validate.rng("rng", rng)
        offset = self.sample_offset(rng) if offset is None else validate.array("offset", offset, (2,))
        self.condition, self.offset = c, offset
        self.target_nominal = self.conditions[c].copy()
        self.target_actual = self.target_nominal + offset
        self._p_star = self.target_points(c)
        self._p_star_actual = self._p_star + offset
        self._build(self.start_q(c))
        self.t = 0
        self.prev_u = np.zeros(self.dU)
        self._contacts = np.zeros((0, 2))
        return self.state()

    def step(self, u):
        """Apply torque u: (dU,) N m (clipped to +-arm.torque_limit) for dt seconds; returns x (dX,)."""
        bodies = self._sim()
        u = validate.array("u", u, (self.dU,))
        u = np.clip(u, -self._tau_max, self._tau_max)
        # joint i applies +u_i to link i and -u_i to link i-1
        body_torque = u.copy()
        body_torque[:-1] -= u[1:]
        bt = [float(b) for b in body_torque]
        space, h = self._space, self.h
        for _ in range(self.substeps):
            for b, tq in zip(bodies, bt):
                b.torque = tq
            space.step(h)
        self.prev_u = u
        self.t += 1
        self._contacts = None
        x = self.state()
        if not np.all(np.isfinite(x)):
            raise FloatingPointError(f"the simulation diverged at step {self.t} (the state is not finite) "
                                     f"under u = {u}: check dt, substeps and the masses")
        return x

    def set_joint_state(self, q, qdot, prev_u=None):
        """Put the arm at joint angles q: (n,) rad and velocities qdot: (n,) rad/s; returns x (dX,).

        For linearising ``step`` by finite differences from a chosen state (chapter 02). Each
        link's pose comes from the forward kinematics and its velocity from qdot; prev_u: (n,)
        optional. The episode (condition, fixture) is kept; call ``reset`` first.
        """
        bodies = self._sim()
        q, qdot = validate.array("q", q, (self.arm.n,)), validate.array("qdot", qdot, (self.arm.n,))
        origins, theta = self.arm.frames(q)
        omega = np.cumsum(qdot)  # absolute angular velocities
        for i, body in enumerate(bodies):
            body.angle = float(theta[i])  # before the position: Chipmunk turns a body about its centre of mass
            body.position = tuple(origins[i])
            body.angular_velocity = float(omega[i])
            r = origins[i] - origins[:i]  # link i's origin moves at sum_j<i qdot_j z x (o_i - o_j)
            v_origin = (qdot[:i, None] * np.stack([-r[:, 1], r[:, 0]], -1)).sum(0)
            body.velocity = (0.0, 0.0)  # pymunk's velocity is the centre of mass's: shift from the origin's
            body.velocity = tuple(v_origin - np.array(body.velocity_at_local_point((0.0, 0.0))))
        if prev_u is not None:
            self.prev_u = validate.array("prev_u", prev_u, (self.dU,))
        self._contacts = None
        return self.state()

    # ---- state ---------------------------------------------------------------------------

    def _sim(self):
        """The simulated bodies, or RuntimeError before the first ``reset``."""
        if self._bodies is None:
            raise RuntimeError("call reset(condition, rng) first: there is no episode yet")
        return self._bodies

    @property
    def p_star(self):
        """p*: (P, 2) m, the points' targets in the nominal fixture (the state's reference)."""
        self._sim()
        return self._p_star.copy()

    @property
    def p_star_actual(self):
        """(P, 2) m, the points' targets in the real, displaced fixture of this episode."""
        self._sim()
        return self._p_star_actual.copy()

    def joint_state(self):
        """(q (n,), qdot (n,)) of the simulated arm, relative joint angles in rad and rad/s."""
        th = np.array([b.angle for b in self._sim()])
        w = np.array([b.angular_velocity for b in self._bodies])
        return np.diff(th, prepend=0.0), np.diff(w, prepend=0.0)

    def points(self):
        """Current world positions of the object points: (P, 2) m."""
        b = self._sim()[-1]
        return np.array([tuple(b.local_to_world(tuple(p))) for p in self.scene.points_local])

    def point_velocities(self):
        """Current velocities of the object points: (P, 2) m/s."""
        b = self._sim()[-1]
        return np.array([tuple(b.velocity_at_local_point(tuple(p))) for p in self.scene.points_local])

    def state(self):
        """x: (dX,) = [q, qdot, point_vel, p - p*_nominal, prev_u] (see ``index``)."""
        q, qd = self.joint_state()
        return np.concatenate([q, qd, self.point_velocities().ravel(),
                               (self.points() - self._p_star).ravel(), self.prev_u])

    def actual_point_error(self, x=None):
        """p - p*_actual: (P, 2) m, the points' error from the *real* (perturbed) targets.

        x: optional state (dX,) of the current rollout (e.g. a recorded X[t]); default: now.
        """
        self._sim()
        if x is None:
            err = self.points() - self._p_star
        else:
            x = validate.array("x", x, (self.dX,))
            err = x[self.index["point_err"]].reshape(-1, 2)
        return err - self.offset

    def success(self, x=None):
        """True if every object point is within ``tolerance`` of its real target.

        x: optional state (dX,) of the current rollout (default: the current state); the test
        uses the actual, perturbed fixture, which the state does not show.
        """
        return bool(np.all(np.linalg.norm(self.actual_point_error(x), axis=1) < self.tolerance))

    def inserted(self):
        """``success()`` at the current state."""
        return self.success()

    def contacts(self):
        """Contact points (k, 2) m between the object and the fixture after the last substep."""
        if self._contacts is None:
            pts = []
            self._sim()[-1].each_arbiter(
                lambda arb: pts.extend(tuple(p.point_a) for p in arb.contact_point_set.points))
            self._contacts = np.array(pts, dtype=float).reshape(-1, 2)
        return self._contacts

    def contact_force(self):
        """Net contact force (2,) N on the object from the fixture during the last substep."""
        f = np.zeros(2)
        obj = self._sim()[-1]

        def add(arb):
            imp = np.array(tuple(arb.total_impulse))
            # total_impulse acts on the first body of the arbiter's shape pair
            f[:] += imp if arb.shapes[0].body is obj else -imp
        obj.each_arbiter(add)
        return f / self.h

    def frame(self):
        """A ``Frame`` (drawable snapshot) of the current state."""
        origins = np.array([tuple(b.position) for b in self._sim()]
                           + [tuple(self._bodies[-1].local_to_world((self.arm.lengths[-1], 0.0)))])
        return Frame(scene=self.scene, t=self.t, origins=origins,
                     theta=np.array([b.angle for b in self._bodies]),
                     fixture_origin=self.target_actual.copy(), nominal_origin=self.target_nominal.copy(),
                     points=self.points(), targets_nominal=self._p_star.copy(),
                     targets_actual=self._p_star_actual.copy(), contacts=self.contacts().copy())

    # ---- building the pymunk world -------------------------------------------------------

    def _build(self, q0):
        arm = self.arm
        space = pymunk.Space()
        space.iterations = self.iterations
        space.gravity = (0.0, 0.0)
        space.collision_slop = 2e-5  # 0.02 mm of allowed overlap (clearances are ~0.4 mm)
        origins, theta = arm.frames(q0)
        bodies, prev = [], space.static_body
        for i in range(arm.n):
            b = pymunk.Body(arm.masses[i], arm.moments[i])
            b.center_of_gravity = tuple(arm.coms[i])
            b.angle = float(theta[i])  # before the position: Chipmunk turns a body about its centre of mass
            b.position = tuple(origins[i])
            space.add(b)
            anchor = tuple(arm.base) if i == 0 else (arm.lengths[i - 1], 0.0)
            pivot = pymunk.PivotJoint(prev, b, anchor, (0.0, 0.0))
            pivot.collide_bodies = False
            limit = pymunk.RotaryLimitJoint(prev, b, arm.q_min[i], arm.q_max[i])
            damper = pymunk.DampedRotarySpring(prev, b, 0.0, 0.0, arm.damping[i])
            space.add(pivot, limit, damper)
            bodies.append(b)
            prev = b
        for s in self.scene.object_shapes:
            shape = _pm_shape(bodies[-1], s)
            shape.friction = self.friction
            shape.elasticity = 0.0
            space.add(shape)
        for s in self.scene.fixture_shapes:
            shape = _pm_shape(space.static_body, s, offset=self.target_actual)
            shape.friction = 1.0  # Chipmunk multiplies the two frictions: object's value rules
            shape.elasticity = 0.0
            space.add(shape)
        self._space, self._bodies = space, bodies
        self._tau_max = np.asarray(arm.torque_limit, dtype=float)


def _length(name, value):
    """A geometric length in metres, between 0.1 mm and 1 m (the arm reaches 0.6 m)."""
    v = validate.positive(name, value)
    if not 1e-4 <= v <= 1.0:
        raise ValueError(f"{name} must be a length in metres between 1e-4 and 1, got {value!r}")
    return v


def _pm_shape(body, s, offset=(0.0, 0.0)):
    off = np.asarray(offset, dtype=float)
    if isinstance(s, Poly):
        return pymunk.Poly(body, [tuple(v + off) for v in s.vertices])
    return pymunk.Circle(body, float(s.radius), tuple(np.asarray(s.centre) + off))


# --------------------------------------------------------------------------------------------
# Tasks

class PegInSlot(InsertionEnv):
    """A square-ended peg into a tight slot with chamfered (lead-in) edges.

    Geometry (m): peg ``peg_width`` x ``peg_length`` (2 x 6 cm), welded at the end of the wrist
    link and pointing along it; slot ``slot_depth`` deep (4 cm, chamfer included) and
    peg_width * (1 + clearance) wide (clearance 0.04: 0.4 mm per side); chamfers ``chamfer`` wide
    (1.5 cm per side) at ``chamfer_angle`` rad from the horizontal (45 deg). The fixture frame's
    origin (the condition's target position) is the centre of the slot floor, where the peg's
    tip goes. Points (3, like the paper's non-symmetric objects): the two tip corners and the centre
    of the peg's top. Peg friction 0.5; mass 0.15 kg.

    Parameters shared by the tasks: targets: list of (x, y) target positions (default one,
    (0.40, -0.20)); perturbation: std ("gaussian") or radius ("radius") of the fixture
    displacement in m (e.g. ``2 * CM``); perturbation_axes: "lateral" (along x only, the
    2D analogue of moving the fixture on the table) or "planar"; start_offset: tip start relative
    to the nominal target (default (-2, 7) cm) or start_position (absolute, shared by all
    conditions); T (60 steps = 3 s), dt (0.05 s), substeps (20); tolerance: success radius per point
    (0.5 cm); iterations: Chipmunk solver iterations (20); arm_options: dict of overrides for
    ``default_arm`` (armature, damping, torque_limit).
    """

    def __init__(self, targets=None, perturbation=0.0, perturbation_mode="gaussian",
                 perturbation_axes="lateral", start_offset=(-2 * CM, 7 * CM), start_position=None,
                 T=60, dt=0.05, substeps=20, tolerance=0.5 * CM, friction=0.5, iterations=20,
                 peg_width=2 * CM, peg_length=6 * CM, peg_mass=0.15, clearance=0.04,
                 slot_depth=4 * CM, chamfer=1.5 * CM, chamfer_angle=np.pi / 4, wall_width=5 * CM,
                 arm_options=None):
        w, lp = _length("peg_width", peg_width), _length("peg_length", peg_length)
        clearance = validate.positive("clearance", clearance, allow_zero=True)
        chamfer = 0.0 if chamfer == 0 else _length("chamfer", chamfer)
        depth, wall_width = _length("slot_depth", slot_depth), _length("wall_width", wall_width)
        if not 0 < validate.positive("chamfer_angle", chamfer_angle) < np.pi / 2:
            raise ValueError(f"chamfer_angle must be in (0, pi/2) rad, got {chamfer_angle!r}")
        if chamfer * np.tan(chamfer_angle) >= depth:
            raise ValueError("the chamfer must be shallower than slot_depth")
        self.peg_width, self.peg_length, self.clearance = w, lp, clearance
        self.slot_width = w * (1 + clearance)
        self.chamfer, self.chamfer_angle, self.slot_depth = chamfer, chamfer_angle, depth
        wrist = 0.05
        peg = box(wrist, wrist + lp, -w / 2, w / 2)
        m, com, I = _poly_mass([peg], validate.positive("peg_mass", peg_mass) / (w * lp))
        arm = default_arm(m, com, I, wrist=wrist, **(arm_options or {}))
        g, ww, ch = self.slot_width / 2, wall_width, chamfer * np.tan(chamfer_angle)
        right = Poly(np.array([[g, 0], [g + ww, 0], [g + ww, depth], [g + chamfer, depth], [g, depth - ch]]))
        left = Poly(right.vertices[::-1] * [-1, 1])
        floor = box(-g - ww, g + ww, -1 * CM, 0.0)
        tip = np.array([wrist + lp, 0.0])
        pts = np.array([[wrist + lp, w / 2], [wrist + lp, -w / 2], [wrist, 0.0]])
        self.scene = Scene("peg in slot", arm, (peg,), (floor, left, right), pts, tip)
        self._setup(targets=targets, default_target=(0.40, -0.20), perturbation=perturbation,
                    perturbation_mode=perturbation_mode, perturbation_axes=perturbation_axes,
                    start_offset=start_offset, start_position=start_position, T=T, dt=dt,
                    substeps=substeps, tolerance=tolerance, friction=friction, iterations=iterations)


class RingOnPost(InsertionEnv):
    """A U-shaped block (the 2D ring) slid down over a post with a rounded top.

    Geometry (m): post ``post_width`` wide (2 cm) and ``post_height`` tall (3.5 cm, the top
    rounded with radius post_width / 2); the U's opening is post_width * (1 + clearance)
    (clearance 0.04: 0.4 mm per side), legs ``leg_thickness`` (6 mm) thick and ``leg_length``
    (4 cm) long, joined by a bar ``bar_thickness`` (8 mm) thick welded at the end of the wrist.
    Fully inserted = the legs' tips on the floor around the post; the fixture frame's origin (the
    target position) is the foot of the post, where the midpoint of the legs' tips goes. Points (2,
    like the paper's radially symmetric ring; in 2D two points already fix the pose): the middle of
    the bar's inner face and the midpoint of the legs' tips, both on the U's axis. Friction 0.8
    ("friction between the wooden ring and the peg is very high"); mass 0.15 kg.
    Other parameters as for ``PegInSlot``.
    """

    def __init__(self, targets=None, perturbation=0.0, perturbation_mode="gaussian",
                 perturbation_axes="lateral", start_offset=(-2 * CM, 7 * CM), start_position=None,
                 T=60, dt=0.05, substeps=20, tolerance=0.5 * CM, friction=0.8, iterations=20,
                 post_width=2 * CM, post_height=3.5 * CM, clearance=0.04, leg_thickness=0.6 * CM,
                 leg_length=4 * CM, bar_thickness=0.8 * CM, ring_mass=0.15, arm_options=None):
        pw, ph = _length("post_width", post_width), _length("post_height", post_height)
        clearance = validate.positive("clearance", clearance, allow_zero=True)
        tl, ll = _length("leg_thickness", leg_thickness), _length("leg_length", leg_length)
        tb = _length("bar_thickness", bar_thickness)
        if ph <= pw / 2:
            raise ValueError("post_height must exceed post_width / 2 (the rounded top)")
        if ll <= ph:
            raise ValueError("leg_length must exceed post_height, or the legs cannot reach the floor")
        self.post_width, self.post_height, self.clearance = pw, ph, clearance
        self.gap = pw * (1 + clearance)
        g, wrist = self.gap / 2, 0.05
        bar = box(wrist, wrist + tb, -g - tl, g + tl)
        leg_l = box(wrist + tb, wrist + tb + ll, g, g + tl)
        leg_r = box(wrist + tb, wrist + tb + ll, -g - tl, -g)
        parts = [bar, leg_l, leg_r]
        area = (2 * g + 2 * tl) * tb + 2 * tl * ll
        m, com, I = _poly_mass(parts, validate.positive("ring_mass", ring_mass) / area)
        arm = default_arm(m, com, I, wrist=wrist, **(arm_options or {}))
        floor = box(-6 * CM, 6 * CM, -1 * CM, 0.0)
        post = box(-pw / 2, pw / 2, 0.0, ph - pw / 2)
        cap = Circle(np.array([0.0, ph - pw / 2]), pw / 2)
        tip = np.array([wrist + tb + ll, 0.0])
        pts = np.array([[wrist + tb, 0.0], [wrist + tb + ll, 0.0]])
        self.scene = Scene("ring on post", arm, tuple(parts), (floor, post, cap), pts, tip)
        self._setup(targets=targets, default_target=(0.40, -0.20), perturbation=perturbation,
                    perturbation_mode=perturbation_mode, perturbation_axes=perturbation_axes,
                    start_offset=start_offset, start_position=start_position, T=T, dt=dt,
                    substeps=substeps, tolerance=tolerance, friction=friction, iterations=iterations)
