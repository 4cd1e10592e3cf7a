"""The paper's other five tasks on the arm (Section VII): lego onto a free-standing block, lego
with both blocks held (a spring-mounted holder), the toy airplane, the shoe tree and the bottle
cap (two bottles). Importing this module registers them in ``scenes.SCENES``.

Every scene keeps the state and start recipe of ``env`` (7 q, 7 qdot, point velocities, point
errors from the nominal targets, previous torque; start 9.1 cm from the target); what moves
beside the arm (a free block, a sprung holder, the cap's thread) is hidden from the state. Each
success test is fixed here for every later chapter: every object point within 5 mm of its real
target at the final step, the depth clause of ``Scene`` and the scene's ``check`` (read from the
simulation now: the free block's or the thread's state is not in x).

``ScriptedPath`` tracks a given tool path (and turn about the tool's axis) with the kinematic
baseline's joint PD: the scripted motions that show a success test accepting.
"""
import numpy as np

from . import _gl  # noqa: F401
import mujoco

from .baseline import KinematicBaseline, _smoothstep
from .scenes import CM, MM, SCENES, Scene, _box, _finger_pair, lego

DUPLO = dict(pitch=16 * MM, stud_radius=4.7 * MM, stud_height=4.5 * MM, cap=1.5 * MM, block_height=19.2 * MM)


def _id(model, kind, name):
    return mujoco.mj_name2id(model, kind, name)


def _block_geoms(z0, friction, cls="fixture", extra="", pitch=16 * MM, stud_radius=4.7 * MM,
                 stud_height=4.5 * MM, cap=1.5 * MM, block_height=19.2 * MM):
    """A Duplo 2 x 2 lower block (as in ``scenes.lego``) standing on z = z0 of its body."""
    w, H, rgba = pitch, block_height, 'rgba="0.15 0.4 0.8 1"'
    f = f'friction="{friction:g} 0.005 0.0001" {extra}'
    xml = _box("lower_block", (w, w, H / 2), (0, 0, z0 + H / 2), cls, f"{rgba} {f}")
    straight, top = stud_height - cap, z0 + H
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        x, y = sx * pitch / 2, sy * pitch / 2
        xml += (f'<geom name="stud{i}" class="{cls}" type="cylinder" size="{stud_radius:g} {straight / 2:g}" '
                f'pos="{x:g} {y:g} {top + straight / 2:g}" {rgba} {f}/>\n'
                f'<geom name="cap{i}" class="{cls}" type="ellipsoid" size="{stud_radius:g} {stud_radius:g} {cap:g}" '
                f'pos="{x:g} {y:g} {top + straight:g}" {rgba} {f}/>\n')
    return xml


class SeatedOn:
    """Success clause for a lower block that moves: the held block's bottom centre (point 0) in the
    frame of body ``body`` as it is now is within ``lateral`` m of its axis and at most 1 mm above
    its top ``top`` (m, in that body's frame): seated on the block wherever it went."""

    def __init__(self, body, top, lateral=2 * MM):
        self.body, self.top, self.lateral = body, top, lateral

    def __call__(self, env, x=None):
        b = _id(env.model, mujoco.mjtObj.mjOBJ_BODY, self.body)
        R = env.data.xmat[b].reshape(3, 3)
        p = R.T @ (env.points()[0] - env.data.xpos[b])
        return bool(np.hypot(p[0], p[1]) < self.lateral and p[2] <= self.top + 1 * MM)


def lego_free(friction=0.3, table_friction=0.4, mass=0.03):
    """Lego onto a free-standing lower block: the block rests on the table by friction and weight.

    The lower block is ``scenes.lego``'s Duplo 2 x 2 (studs, caps, 3 points, corner-push
    perturbation) as a free body of ``mass`` kg (the held block's 0.03 kg; a real 2 x 2 Duplo is
    lighter and hollow) on the table with friction ``table_friction`` (ABS on a wooden table,
    ~0.4); pressing it off-centre pushes or tips it. Success: every point within 5 mm of where
    the block was put (its real target) and the held block seated on the lower block as it now
    stands (``SeatedOn``: bottom centre within 2 mm of its axis, at most 1 mm above its top).
    """
    base = lego(friction=friction)
    H = DUPLO["block_height"]
    geoms = _block_geoms(0.0, friction, extra='contype="3" conaffinity="3"')
    # the block's own friction on the table (priority: MuJoCo would otherwise take the larger one)
    geoms = geoms.replace(f'friction="{friction:g} 0.005 0.0001"', f'friction="{table_friction:g} 0.005 0.0001" '
                          'priority="1"', 1)
    bodies = (f'<body name="lower" pos="0 0 0"><freejoint name="lower_free"/>\n'
              f'<inertial pos="0 0 {H / 2:g}" mass="{mass:g}" diaginertia="{mass * 2.3e-4:g} {mass * 2.3e-4:g} '
              f'{mass * 3.4e-4:g}"/>\n{geoms}</body>\n')
    fixture = '<geom name="mark" type="cylinder" size="0.03 0.0002" contype="0" conaffinity="0" rgba="0.8 0.8 0.75 1"/>\n'
    return Scene("lego_free", base.held, fixture, base.points, tool_target=np.array([0.0, 0.0, 2 * H]),
                 depth_point=0, depth_goal=H + 1 * MM, corners=base.corners, bodies=bodies,
                 check=SeatedOn("lower", H), description="a Duplo block onto another standing free on the table")


def lego_held(friction=0.3, stiffness=300.0, damping=6.0, yaw_stiffness=0.3, holder_mass=0.2, post=6 * CM):
    """Lego with both blocks held: the lower block in a spring-mounted holder that gives way.

    The lower block (as in ``scenes.lego``) is clamped by two jaws of a holder on a post
    ``post`` tall; the holder slides in x and y on springs of ``stiffness`` N/m (300: 1 cm under
    3 N) with ``damping`` N s/m and turns about the vertical on a spring of ``yaw_stiffness``
    N m/rad: a compliant second gripper (the paper's second arm stands in as a sprung mount).
    Perturbations move and turn the mount (corner push, as ``lego``). Success: points within
    5 mm of their real targets and seated on the lower block where the springs put it
    (``SeatedOn``).
    """
    base = lego(friction=friction)
    H, w = DUPLO["block_height"], DUPLO["pitch"]
    fixture = _box("post", (1.2 * CM, 1.2 * CM, post / 2), (0, 0, post / 2), "fixture", 'rgba="0.35 0.35 0.38 1"')
    inertia = holder_mass * (2 * (2.5 * CM) ** 2) / 3
    holder = (f'<body name="lower" pos="0 0 {post:g}">\n'
              f'<joint name="holder_x" type="slide" axis="1 0 0" stiffness="{stiffness:g}" damping="{damping:g}" armature="0"/>\n'
              f'<joint name="holder_y" type="slide" axis="0 1 0" stiffness="{stiffness:g}" damping="{damping:g}" armature="0"/>\n'
              f'<joint name="holder_yaw" type="hinge" axis="0 0 1" stiffness="{yaw_stiffness:g}" '
              f'damping="{0.01 * yaw_stiffness:g}" armature="1e-4"/>\n'
              f'<inertial pos="0 0 0.005" mass="{holder_mass:g}" diaginertia="{inertia:g} {inertia:g} {inertia:g}"/>\n')
    holder += _box("holder_plate", (2.6 * CM, 2.2 * CM, 2.5 * MM), (0, 0, 2.5 * MM), "link", 'rgba="0.3 0.3 0.35 1"')
    for i, s in enumerate((1, -1)):  # the jaws (visual: the block is part of the holder's body)
        holder += _box(f"jaw{i}", (4 * MM, 1.2 * CM, 0.6 * H), (s * (w + 4 * MM), 0, 5 * MM + 0.6 * H), "link",
                       'rgba="0.3 0.3 0.35 1"')
    holder += _block_geoms(5 * MM, friction) + "</body>\n"
    top = 5 * MM + H
    return Scene("lego_held", base.held, fixture + holder, base.points, tool_target=np.array([0.0, 0.0, post + top + H]),
                 depth_point=0, depth_goal=post + top + 1 * MM, corners=base.corners,
                 check=SeatedOn("lower", top), description="a Duplo block onto another held in a spring-mounted holder")


class BothIn:
    """Success clause: point ``point`` (the peg's tip) at most ``goal`` m above the fixture frame."""

    def __init__(self, point, goal):
        self.point, self.goal = point, goal

    def __call__(self, env, x=None):
        pos, yaw = env.fixture_origin(env.condition, env.offset)
        d = env.points()[self.point] - pos
        return bool(d[2] <= self.goal)  # the fixture turns only about the vertical


def airplane(friction=0.5, peg_radius=4 * MM, peg_length=2 * CM, peg_x=1.0 * CM, hole_clearance=0.3 * MM,
             base_size=(1.6 * CM, 1.0 * CM, 0.75 * CM), slot_clearance=0.5 * MM, slot_depth=1 * CM, mass=0.05):
    """The toy airplane: a gear base with the wheels' round axle peg into the plane's slot and hole.

    Held: a box ``base_size`` (half sizes: 32 x 20 x 15 mm) with a capsule peg of ``peg_radius``
    (4 mm) reaching ``peg_length`` (2 cm) below its bottom at x = ``peg_x``. Fixture (the plane's
    body, 8 x 6 x 4 cm): a rectangular slot ``slot_depth`` (1 cm) deep with ``slot_clearance``
    (0.5 mm) per side, and in its floor a round hole (8 boxes, ``hole_clearance`` 0.3 mm) 2.5 cm
    deep. The peg's rounded tip meets the hole first and its contact with the hole aligns the base
    over the slot. Points: the peg's tip, the base's bottom centre, a top corner. Success: points
    within 5 mm of their real targets, the base's bottom at most 1 mm above the slot's floor (in
    the slot) and the peg's tip at least 1.5 cm down the hole (``BothIn``).
    """
    bx, by, bz = base_size
    f = f'friction="{friction:g} 0.005 0.0001"'
    held = _box("gear_base", (bx, by, bz), (0, 0, -bz), "held", f'mass="{0.8 * mass:g}" {f}')
    tip = -2 * bz - peg_length
    held += (f'<geom name="axle" class="held" type="capsule" size="{peg_radius:g}" fromto="{peg_x:g} 0 {-bz:g} '
             f'{peg_x:g} 0 {tip + peg_radius:g}" mass="{0.2 * mass:g}" rgba="0.2 0.2 0.2 1" {f}/>\n')
    held += _finger_pair(by, -1.5 * bz, 3 * CM)
    Lx, Ly, Hf = 4 * CM, 3 * CM, 4 * CM
    floor = Hf - slot_depth
    sx, sy = bx + slot_clearance, by + slot_clearance
    a = 9 * MM  # the hole's column half width
    rgba = 'rgba="0.85 0.85 0.9 1"'
    fix = ""
    for name, (x0, x1, y0, y1, z0, z1) in dict(
            low_l=(-Lx, peg_x - a, -Ly, Ly, 0, floor), low_r=(peg_x + a, Lx, -Ly, Ly, 0, floor),
            low_f=(peg_x - a, peg_x + a, a, Ly, 0, floor), low_b=(peg_x - a, peg_x + a, -Ly, -a, 0, floor),
            wall_l=(-Lx, -sx, -Ly, Ly, floor, Hf), wall_r=(sx, Lx, -Ly, Ly, floor, Hf),
            wall_f=(-sx, sx, sy, Ly, floor, Hf), wall_b=(-sx, sx, -Ly, -sy, floor, Hf)).items():
        fix += _box(name, ((x1 - x0) / 2, (y1 - y0) / 2, (z1 - z0) / 2), ((x0 + x1) / 2, (y0 + y1) / 2, (z0 + z1) / 2),
                    "fixture", f"{rgba} {f}")
    r_in, sides, depth = peg_radius + hole_clearance, 8, 2.5 * CM
    r_out = a * np.sqrt(2) + 1 * MM
    half_t = r_out * np.tan(np.pi / sides)
    for k in range(sides):
        ang = 2 * np.pi * k / sides
        rc = (r_in + r_out) / 2
        fix += (f'<geom name="hole{k}" class="fixture" type="box" size="{(r_out - r_in) / 2:.6g} {half_t:.6g} {depth / 2:g}" '
                f'pos="{peg_x + rc * np.cos(ang):.6g} {rc * np.sin(ang):.6g} {floor - depth / 2:g}" euler="0 0 {ang:.6g}" '
                f'{rgba} {f}/>\n')
    points = np.array([[peg_x, 0.0, tip], [0.0, 0.0, -2 * bz], [bx, by, 0.0]])
    return Scene("airplane", held, fix, points, tool_target=np.array([0.0, 0.0, floor + 2 * bz]), depth_point=1,
                 depth_goal=floor + 1 * MM, corners=np.zeros((0, 2)), check=BothIn(0, floor - 1.5 * CM),
                 description="a toy airplane's gear: the wheels' axle peg, then the base into the slot")


# the shoe tree's waypoints: tool offsets (m) from its inserted pose at given times (s): above the
# heel opening, then down in the heel; from there it slides forward under the toe box
SHOE_WAYPOINTS = ((2.0, (-6 * CM, 0.0, 5 * CM)), (3.0, (-6 * CM, 0.0, 0.3 * CM)))


def shoe(friction=0.3, mass=0.15):
    """A shoe tree into a shoe-like cavity whose toe box is an obstacle on the direct path.

    Held (by its heel knob at the tool frame): a foot-shaped block (box 6 x 3 x 1.8 cm and a
    capsule toe), 7.2 cm long, reaching forward (+x). Fixture: a shoe 15.4 x 4 cm inside, 2.7 cm
    high inside, on a sole plate, with a roof over the front 5.4 cm (the toe box) and an opening
    over the rear 10 cm. The tree must go down through the opening into the heel and slide
    forward under the roof; a straight path from the start (9.1 cm away, above the toe box) hits
    the roof. ``SHOE_WAYPOINTS`` give the user's waypoints (``minigps.cost.waypoint``). Points:
    the toe's tip, the heel's bottom, a top edge point. Success: points within 5 mm of their real
    targets and the heel's bottom at most 3 mm above the sole.
    """
    f = f'friction="{friction:g} 0.005 0.0001"'
    rgba = 'rgba="0.85 0.75 0.55 1"'
    held = _box("tree", (3.0 * CM, 1.5 * CM, 0.9 * CM), (2.2 * CM, 0, -2.9 * CM), "held", f'mass="{0.8 * mass:g}" {rgba} {f}')
    held += (f'<geom name="toe" class="held" type="capsule" size="0.008" fromto="0.046 0 -0.029 0.056 0 -0.029" '
             f'mass="{0.1 * mass:g}" {rgba} {f}/>\n')
    held += (f'<geom name="knob" class="held" type="capsule" size="0.006" fromto="0 0 -0.02 0 0 -0.002" '
             f'mass="{0.1 * mass:g}" {rgba} {f}/>\n')
    held += _finger_pair(0.006, -1.5 * CM, 3 * CM)
    sole, x0, x1, yw, h, roof_x = 0.5 * CM, -8.5 * CM, 6.9 * CM, 2.0 * CM, 3.2 * CM, 1.5 * CM
    t, shoe_rgba = 0.5 * CM, 'rgba="0.45 0.25 0.15 1"'
    fix = ""
    for name, (a0, a1, b0, b1, c0, c1) in dict(
            sole=(x0 - t, x1 + t, -yw - t, yw + t, 0, sole), heel=(x0 - t, x0, -yw, yw, sole, h),
            toe_wall=(x1, x1 + t, -yw, yw, sole, h), side_l=(x0 - t, x1 + t, yw, yw + t, sole, h + t),
            side_r=(x0 - t, x1 + t, -yw - t, -yw, sole, h + t), roof=(roof_x, x1 + t, -yw, yw, h, h + t)).items():
        fix += _box(name, ((a1 - a0) / 2, (b1 - b0) / 2, (c1 - c0) / 2), ((a0 + a1) / 2, (b0 + b1) / 2, (c0 + c1) / 2),
                    "fixture", f"{shoe_rgba} {f}")
    points = np.array([[6.4 * CM, 0.0, -2.9 * CM], [-0.8 * CM, 0.0, -3.8 * CM], [2.2 * CM, 1.5 * CM, -2.0 * CM]])
    return Scene("shoe", held, fix, points, tool_target=np.array([0.0, 0.0, sole + 3.8 * CM]), depth_point=1,
                 depth_goal=sole + 3 * MM, corners=np.zeros((0, 2)),
                 description="a shoe tree into a shoe: down through the opening, then forward under the toe box")


class Thread:
    """The bottle's thread, engaged at run time (``bottle``).

    Before engagement the cap is part of the tool and rests on the thread's start (the collar)
    like on any surface. After a control step that ends with the cap on the collar (its frame
    within ``lateral`` of the bottle's axis, at most ``height`` above the engaging height (and
    1.5 mm below), tilted less than ``tilt`` rad), the thread engages: the body ``thread`` (a slide and a hinge along the
    axis, coupled by the joint equality slide = a0 + pitch / (2 pi) angle, a0 set now so that
    the current angle and height match) takes the cap's height and turn, a weld ties the tool to
    it, and the collar stops colliding. From then the cap advances only while it turns (turning
    clockwise seen from above screws it down), until the slide's lower limit (seated).
    ``env.engaged``: whether engaged (False after ``reset``).
    """

    def __init__(self, pitch, engage_z, length, lateral=1.5 * MM, height=0.3 * MM, tilt=0.06):
        self.pitch, self.z, self.length = pitch, engage_z, length
        self.lateral, self.height, self.tilt = lateral, height, tilt

    def _ids(self, env):
        m = env.model
        E = mujoco.mjtObj
        return (_id(m, E.mjOBJ_EQUALITY, "thread"), _id(m, E.mjOBJ_EQUALITY, "grip"), _id(m, E.mjOBJ_GEOM, "collar"),
                m.jnt_qposadr[_id(m, E.mjOBJ_JOINT, "thread_slide")], m.jnt_qposadr[_id(m, E.mjOBJ_JOINT, "thread_turn")])

    def reset(self, env):
        eq_t, eq_w, collar, _, _ = self._ids(env)
        env.data.eq_active[eq_t] = env.data.eq_active[eq_w] = 0
        env.model.geom_contype[collar], env.model.geom_conaffinity[collar] = 1, 2
        env.engaged = False

    def local_pose(self, env):
        """(position (3,), rotation (3, 3)) of the tool frame in the real bottle frame now."""
        pos, yaw = env.fixture_origin(env.condition, env.offset)
        c, s = np.cos(yaw), np.sin(yaw)
        Rf = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        p, R = env.tool_pose()
        return Rf.T @ (p - pos), Rf.T @ R

    def step(self, env):
        if env.engaged:
            return
        p, R = self.local_pose(env)
        if np.hypot(p[0], p[1]) > self.lateral or not -1.5 * MM <= p[2] - self.z <= self.height or R[2, 2] < np.cos(self.tilt):
            return
        eq_t, eq_w, collar, a_s, a_t = self._ids(env)
        angle, s = np.arctan2(R[1, 0], R[0, 0]), p[2] - self.z
        env.data.qpos[a_s], env.data.qpos[a_t] = s, angle
        env.data.qvel[env.model.jnt_dofadr[[_id(env.model, mujoco.mjtObj.mjOBJ_JOINT, n)
                                            for n in ("thread_slide", "thread_turn")]]] = 0.0
        c = self.pitch / (2 * np.pi)
        env.model.eq_data[eq_t, :2] = s - c * angle, c
        env.data.eq_active[eq_t] = env.data.eq_active[eq_w] = 1
        env.model.geom_contype[collar] = env.model.geom_conaffinity[collar] = 0
        mujoco.mj_forward(env.model, env.data)
        env.engaged = True

    def advance(self, env):
        """How far (m) the cap has screwed down since it engaged (0 before)."""
        return -float(env.data.qpos[self._ids(env)[3]]) if env.engaged else 0.0

    def __call__(self, env, x=None):
        """The success clause: engaged and advanced at least ``length`` - 1 mm."""
        return bool(env.engaged and self.advance(env) >= self.length - 1 * MM)


def bottle(pitch=3 * MM, cap_height=12 * MM, turns=1.5, neck_radius=1.3 * CM, clearance=0.5 * MM, wall=2.5 * MM,
           friction=0.5, mass=0.02, name="bottle", lip=3 * MM,
           collar=4 * MM):
    """A cap screwed onto a bottle: a threaded coupling engaged only once the arm brings the cap there.

    Bottle: a body 8 cm tall (r 3 cm), a neck of ``neck_radius`` (1.3 cm) to 10 cm. Cap (held, by
    its sides): ``cap_height`` (12 mm) tall, an 8-box wall with ``clearance`` (0.5 mm) around the
    neck and a top. The neck ends in a rounded lip (an ellipsoid ``lip`` = 3 mm tall, the neck's
    radius): a real bottle's rounded rim, without which a cap more than the 0.5 mm clearance off
    the axis stops on the flat rim (measured: 3 of 5 test rollouts of a learned controller, 1.2-2.2 mm
    off). The thread is not geometry: a collar (its start, 1.5 mm proud of the neck, ``collar`` =
    4 mm thick: a 1 mm one let a fast cap's wall pass through it, below the engaging height) on
    which the cap's wall rests, then ``Thread`` (the run-time coupling: ``pitch`` 3 mm per turn,
    ``turns`` 1.5 turns to seated: at the wrist roll's safety limit of 3.6 rad/s two turns
    would not fit a 5 s rollout after the approach). Points: the cap's bottom centre and a point 5 cm above it on the
    axis (2 points: the cap is radially symmetric). Success: points within 5 mm of their real
    targets (the seated cap), its bottom at most 1 mm above its seated height, and the thread
    engaged and advanced at least ``turns`` x pitch - 1 mm.
    """
    L = turns * pitch
    z_top, body_h = 10 * CM, 8 * CM
    z_collar = z_top + 2.3 * MM + L - cap_height  # the collar's top: where the engaging cap's rim rests
    z_engage = z_collar + cap_height  # the tool frame's height (the cap's top) when it rests there
    f = f'friction="{friction:g} 0.005 0.0001"'
    r_b = neck_radius + clearance
    held, sides = "", 8
    half_t = (r_b + wall) * np.tan(np.pi / sides) + 0.2 * MM
    for k in range(sides):
        a = 2 * np.pi * k / sides
        rc = r_b + wall / 2
        held += (f'<geom name="cap_wall{k}" class="held" type="box" size="{wall / 2:g} {half_t:.6g} {(cap_height - 2 * MM) / 2:g}" '
                 f'pos="{rc * np.cos(a):.6g} {rc * np.sin(a):.6g} {-(cap_height + 2 * MM) / 2:g}" euler="0 0 {a:.6g}" '
                 f'mass="{mass / 12:.6g}" rgba="0.85 0.2 0.2 1" {f}/>\n')
    held += _box("cap_top", ((r_b + wall) * 0.93, (r_b + wall) * 0.93, 1 * MM), (0, 0, -1 * MM), "held",
                 f'mass="{mass / 3:.6g}" rgba="0.85 0.2 0.2 1" {f}')
    held += _finger_pair(r_b + wall, -cap_height, 2 * CM)
    glass = 'rgba="0.3 0.6 0.4 1"'
    fix = (f'<geom name="bottle" class="fixture" type="cylinder" size="0.03 {body_h / 2:g}" pos="0 0 {body_h / 2:g}" {glass} {f}/>\n'
           f'<geom name="neck" class="fixture" type="cylinder" size="{neck_radius:g} {(z_top - lip - body_h) / 2:g}" '
           f'pos="0 0 {(z_top - lip + body_h) / 2:g}" {glass} {f}/>\n'
           f'<geom name="lip" class="fixture" type="ellipsoid" size="{neck_radius:g} {neck_radius:g} {lip:g}" '
           f'pos="0 0 {z_top - lip:g}" {glass} {f}/>\n'
           f'<geom name="collar" class="fixture" type="cylinder" size="{neck_radius + 1.5 * MM:g} {collar / 2:g}" '
           f'pos="0 0 {z_collar - collar / 2:g}" {glass} {f}/>\n'
           f'<body name="thread" pos="0 0 {z_engage:g}" gravcomp="1">\n'
           f'<joint name="thread_slide" type="slide" axis="0 0 1" range="{-L:g} {z_top - z_engage + cap_height:g}" '
           f'armature="0.01" damping="0"/>\n'
           f'<joint name="thread_turn" type="hinge" axis="0 0 1" armature="0.001" damping="0"/>\n'
           f'<geom type="sphere" size="0.001" mass="0.001" contype="0" conaffinity="0" rgba="0 0 0 0"/>\n</body>\n')
    extra = (f'<equality><joint name="thread" joint1="thread_slide" joint2="thread_turn" polycoef="0 {pitch / (2 * np.pi):.8g} 0 0 0" '
             f'active="false" solref="0.004 1" solimp="0.99 0.999 0.001"/>\n'
             f'<weld name="grip" body1="thread" body2="tool" relpose="0 0 0 1 0 0 0" active="false" solref="0.004 1" '
             f'solimp="0.99 0.999 0.001"/></equality>\n')
    points = np.array([[0.0, 0.0, -cap_height], [0.0, 0.0, -cap_height + 5 * CM]])
    seated, thread = z_engage - L, Thread(pitch, z_engage, L)
    return Scene(name, held, fix, points, tool_target=np.array([0.0, 0.0, seated]), depth_point=0,
                 depth_goal=seated - cap_height + 1 * MM, corners=np.zeros((0, 2)), extra=extra,
                 hooks=thread, check=thread,
                 description=f"a cap ({cap_height * 1e3:.0f} mm) screwed onto a bottle ({pitch * 1e3:.1f} mm pitch)")


def bottle2(**kwargs):
    """The second bottle (trained on one, tested on the other): pitch 4 mm, cap 16 mm tall."""
    return bottle(**{**dict(pitch=4 * MM, cap_height=16 * MM, name="bottle2"), **kwargs})


TASKS = {"lego_free": lego_free, "lego_held": lego_held, "airplane": airplane, "shoe": shoe, "bottle": bottle,
         "bottle2": bottle2}
SCENES.update(TASKS)


class ScriptedPath(KinematicBaseline):
    """The kinematic baseline's joint PD tracking a given tool path instead of the straight descent.

    env, condition; knots: list of (time s, tool offset (3,) m from the nominal inserted pose,
    turn rad about the tool's vertical axis, counter-clockwise seen from above); between knots the motion follows a smoothstep, after
    the last it holds. ``act(t, x)`` as ``KinematicBaseline``.
    """

    def __init__(self, env, condition, knots, omega=8.0, zeta=1.0):
        self.env = env
        c = env.check_condition(condition)
        goal = env.tool_target(c)
        times = np.array([k[0] for k in knots], float)
        offs = np.array([k[1] for k in knots], float)
        turns = np.array([k[2] if len(k) > 2 else 0.0 for k in knots], float)
        linear = np.array([len(k) > 3 and k[3] == "linear" for k in knots])
        time = np.arange(env.T) * env.dt
        seg = np.clip(np.searchsorted(times, time, side="right") - 1, 0, len(times) - 2)
        frac = np.clip((time - times[seg]) / (times[seg + 1] - times[seg]), 0.0, 1.0)
        s = np.where(linear[seg + 1], frac, _smoothstep(frac))[:, None]
        path = offs[seg] + s * (offs[seg + 1] - offs[seg])
        turn = turns[seg] + s[:, 0] * (turns[seg + 1] - turns[seg])
        # the tool's z axis is the wrist roll's axis (pointing the other way): a turn a about it
        # is the wrist roll moved by -a, the rest of the arm unchanged
        self.turn = turn
        self._track(c, goal + path, omega, zeta, roll=-turn)


def start_knot(env):
    """The first knot of every scripted path: the start pose (the shared start recipe) at t = 0."""
    return (0.0, tuple(env.start_offset), 0.0)


def scripted(env, condition=0):
    """A motion that succeeds on ``env``'s scene unperturbed: the kinematic baseline where a straight
    descent does (lego, ring, lego_free, lego_held, airplane), else a ``ScriptedPath``: the shoe
    tree through ``SHOE_WAYPOINTS`` then forward under the toe box; the cap down onto the thread,
    then its turns clockwise (seen from above) along the helix at a constant rate."""
    name = env.scene.name
    if name == "shoe":
        knots = [start_knot(env), *SHOE_WAYPOINTS, (4.2, (0.0, 0.0, 0.3 * CM)), (4.6, (0.0, 0.0, 0.0))]
        return ScriptedPath(env, condition, knots)
    if isinstance(env.scene.hooks, Thread):  # the wrist roll's safety limit is 3.6 rad/s: turn at ~3.1
        L = env.scene.hooks.length
        turns = L / env.scene.hooks.pitch
        knots = [start_knot(env), (1.0, (0.0, 0.0, L + 5 * CM)), (1.7, (0.0, 0.0, L - 0.5 * MM)),
                 (1.8, (0.0, 0.0, L - 0.5 * MM)), (4.8, (0.0, 0.0, 0.0), -2 * np.pi * turns, "linear")]
        return ScriptedPath(env, condition, knots)
    return KinematicBaseline(env, condition)
