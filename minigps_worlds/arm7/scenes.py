"""The scenes of the paper's Table I on the arm: what is held, what it goes into, where the object
points sit, when it counts as done, and how the fixture is perturbed (Section VII).

A ``Scene`` holds two XML pieces for ``model.compose``: ``held`` (geoms in the tool frame: z up
when the gripper points down, origin between the fingertips) and ``fixture`` (geoms of the mocap
body ``fixture``, whose frame sits on the table top, z up). The object is inserted when the tool
frame sits at ``tool_target`` in the fixture frame with the same orientation.

Perturbations are the fixture's hidden pose change (dx, dy, yaw) on the table, made from a
horizontal displacement d (2,) m by ``Scene.pose``: the ring's peg moves by d; the lego base
block is pushed at one of its corners a (drawn at random): it moves by d and turns about the
vertical by yaw = (a x d)_z / (2 |a|^2) rad (at most |d| / (2 |a|), 12.7 degrees per cm).

Geometry departs from the real objects where a simulator needs it (see each builder).
"""
from dataclasses import dataclass

import numpy as np

CM, MM = 0.01, 0.001


@dataclass(frozen=True)
class Scene:
    """One insertion task on the arm.

    name; held, fixture: MJCF text (see module doc); points: (P, 3) m, the object points in the
    tool frame; tool_target: (3,) m, the tool frame's position in the fixture frame when the object
    is fully inserted; depth_point, depth_goal: success also needs point ``depth_point``'s height
    above the fixture frame (after undoing the perturbation) to be at most ``depth_goal`` m;
    corners: (k, 2) m, the fixture's corners that a perturbation may push (empty: pure
    translation); tolerance: m, every point within it of its real target at the final step;
    world: optional MJCF placed at the world level beside the fixture (e.g. a free body that
    rests on the table); check: optional ``check(env, x) -> bool``, a further condition of the
    success test (x: the state, or None for now).
    bodies: MJCF of bodies placed in the world at the fixture frame's nominal position (free
    bodies, which MuJoCo allows only at the top level: ``reset`` moves every free joint with the
    fixture's pose change); extra: top-level MJCF sections (``<equality>``...); hooks: None or an
    object with ``reset(env)`` and ``step(env)`` (after each control step), for scenes whose
    model changes at run time (the bottle cap's thread, see ``tasks``).
    """
    name: str
    held: str
    fixture: str
    points: np.ndarray
    tool_target: np.ndarray
    depth_point: int
    depth_goal: float
    corners: np.ndarray
    tolerance: float = 0.5 * CM
    description: str = ""
    world: str = ""
    check: object = None
    bodies: str = ""
    extra: str = ""
    hooks: object = None

    @property
    def n_points(self):
        return len(self.points)

    def pose(self, d, rng):
        """The fixture's pose change (dx, dy, yaw) for a horizontal displacement d (2,) m.

        rng: np.random.Generator, picks the pushed corner (unused when ``corners`` is empty).
        """
        d = np.asarray(d, dtype=float)
        if len(self.corners) == 0 or not np.any(d):
            return np.array([d[0], d[1], 0.0])
        a = self.corners[int(rng.integers(len(self.corners)))]
        return np.array([d[0], d[1], (a[0] * d[1] - a[1] * d[0]) / (2.0 * (a @ a))])


def _box(name, size, pos, cls, extra=""):
    s = " ".join(f"{v:.6g}" for v in size)
    p = " ".join(f"{v:.6g}" for v in pos)
    return f'<geom name="{name}" class="{cls}" type="box" size="{s}" pos="{p}" {extra}/>\n'


def _finger_pair(half_gap, z_lo, z_hi):
    """Two visual fingertips at y = +-half_gap (they do not collide: the object is part of the tool)."""
    h = (z_hi - z_lo) / 2
    return "".join(_box(f"finger{i}", (0.008, 0.004, h), (0, s * (half_gap + 0.004), z_lo + h), "link",
                        'contype="0" conaffinity="0" rgba="0.3 0.3 0.35 1"') for i, s in enumerate((1, -1)))


def lego(friction=0.3, pitch=16 * MM, stud_radius=4.7 * MM, stud_height=4.5 * MM, cap=1.5 * MM,
         block_height=19.2 * MM, skirt_depth=8 * MM, base_height=2 * CM, mass=0.03):
    """Duplo-sized 2 x 2 blocks: the upper one held, the lower one on a heavy base on the table.

    Pitch 16 mm (Duplo); blocks 2 pitches wide (32 mm) and ``block_height`` tall. The lower block's
    four studs are cylinders of ``stud_radius`` (4.7 mm: 0.1 mm under the 4.8 mm that touches the
    skirt, the simulator's stand-in for the real studs' elastic interference fit) topped by an
    ellipsoid cap ``cap`` tall (a lead-in; sharp-edged studs jam on the skirt's edge). The upper
    block's underside is a skirt of four walls (boxes) ``skirt_depth`` deep whose inner faces touch
    a 4.8 mm stud (each stud touches two walls, so the skirt alone locates the block; the real
    block's centre tube is left out). Seated: the skirt's bottom on the lower block's top.
    Points: the centre of the held block's bottom and two of its top corners (3 points, like the
    paper's non-symmetric objects). Friction ``friction`` (ABS on ABS, ~0.3).
    """
    w = pitch  # half width of a 2 x 2 block
    inner = pitch / 2 + 4.8 * MM  # the skirt's inner half width: touches a 4.8 mm-radius stud
    wall = (w - inner) / 2
    f = f'friction="{friction:g} 0.005 0.0001"'
    H = block_height
    held = _box("top_plate", (w, w, (H - skirt_depth) / 2), (0, 0, -(H - skirt_depth) / 2), "held",
                f'mass="{mass * 0.6:g}" {f}')
    for i, (sx, sy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        size = (wall, w, skirt_depth / 2) if sx else (inner, wall, skirt_depth / 2)
        pos = (sx * (inner + wall), sy * (inner + wall), -H + skirt_depth / 2)
        held += _box(f"skirt{i}", size, pos, "held", f'mass="{mass * 0.1:g}" {f}')
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):  # its own studs, for looks
        held += (f'<geom name="top_stud{i}" type="cylinder" size="{stud_radius:g} {stud_height / 2:g}" '
                 f'pos="{sx * pitch / 2:g} {sy * pitch / 2:g} {stud_height / 2:g}" contype="0" conaffinity="0" '
                 f'rgba="0.85 0.45 0.15 1" mass="0"/>\n')
    held += _finger_pair(w, -0.6 * H, 3 * CM)
    z_top = base_height + H  # the lower block's top in the fixture frame
    fix = _box("base", (3 * CM, 3 * CM, base_height / 2), (0, 0, base_height / 2), "fixture",
               'rgba="0.35 0.35 0.38 1"')
    fix += _box("lower_block", (w, w, H / 2), (0, 0, base_height + H / 2), "fixture",
                f'rgba="0.15 0.4 0.8 1" {f}')
    straight = stud_height - cap
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        x, y = sx * pitch / 2, sy * pitch / 2
        fix += (f'<geom name="stud{i}" class="fixture" type="cylinder" size="{stud_radius:g} {straight / 2:g}" '
                f'pos="{x:g} {y:g} {z_top + straight / 2:g}" rgba="0.15 0.4 0.8 1" {f}/>\n')
        fix += (f'<geom name="cap{i}" class="fixture" type="ellipsoid" size="{stud_radius:g} {stud_radius:g} {cap:g}" '
                f'pos="{x:g} {y:g} {z_top + straight:g}" rgba="0.15 0.4 0.8 1" {f}/>\n')
    points = np.array([[0.0, 0.0, -H], [w, w, 0.0], [w, -w, 0.0]])
    return Scene("lego", held, fix, points, tool_target=np.array([0.0, 0.0, z_top + H]), depth_point=0,
                 depth_goal=z_top + 1 * MM, corners=np.array([[w, w], [w, -w], [-w, w], [-w, -w]]),
                 description="a Duplo-sized 2x2 block onto another fixed to the table")


def ring(friction=1.0, peg_radius=1.0 * CM, clearance=0.2 * MM, peg_length=5 * CM, ring_height=1.2 * CM,
         ring_width=0.8 * CM, sides=12, base_height=1 * CM, mass=0.03, hold=6 * CM):
    """A ring onto a tight-fitting peg with a rounded top.

    The peg is a capsule of ``peg_radius`` (1 cm) standing ``peg_length`` (5 cm, its hemispherical
    top included) on a base plate ``base_height`` thick. The ring is ``sides`` (12) boxes around
    its axis whose inner faces are ``clearance`` (0.2 mm) from the peg (a 12-gon inscribed in the
    bore: MuJoCo collides meshes as convex hulls, so a bore must be built from pieces), 8 mm wide
    radially and ``ring_height`` tall; friction ``friction`` (1.0: the paper's "very high"
    friction between the wooden ring and the peg). The ring hangs ``hold`` below the tool frame,
    held at its rim. Points: the ring's centre and a point 5 cm above it on its axis (2 points,
    like the paper's radially symmetric objects). Inserted: the ring's bore resting on a dome
    collar at the peg's foot, 1 mm above the base plate.
    Success also asks the ring's bottom to be at least 2 cm down the peg.
    """
    r_in = peg_radius + clearance
    half_t = (r_in + ring_width) * np.tan(np.pi / sides) + 0.2 * MM
    f = f'friction="{friction:g} 0.005 0.0001"'
    zc_ring = -hold + ring_height / 2  # ring centre in the tool frame
    held = ""
    for k in range(sides):
        a = 2 * np.pi * k / sides
        rc = r_in + ring_width / 2
        held += (f'<geom name="ring{k}" class="held" type="box" size="{ring_width / 2:g} {half_t:.6g} {ring_height / 2:g}" '
                 f'pos="{rc * np.cos(a):.6g} {rc * np.sin(a):.6g} {zc_ring:g}" euler="0 0 {a:.6g}" '
                 f'mass="{mass / sides:.6g}" rgba="0.95 0.75 0.35 1" {f}/>\n')
    held += _finger_pair(r_in + ring_width, -hold + 0.2 * ring_height, 2 * CM)
    fix = _box("base", (4 * CM, 4 * CM, base_height / 2), (0, 0, base_height / 2), "fixture",
               'rgba="0.35 0.35 0.38 1"')
    fix += (f'<geom name="peg" class="fixture" type="capsule" size="{peg_radius:g}" '
            f'fromto="0 0 0 0 0 {base_height + peg_length - peg_radius:g}" rgba="0.4 0.28 0.16 1" {f}/>\n')
    # the seat: a dome collar at the peg's foot that the ring's bore edge rests on, 1 mm above the
    # plate (a sphere touches each ring piece at one point: far fewer contacts than ring on plate)
    seat_r = 1.5 * peg_radius
    zc = base_height + 1 * MM - np.sqrt(seat_r**2 - r_in**2)
    fix += (f'<geom name="seat" class="fixture" type="sphere" size="{seat_r:g}" pos="0 0 {zc:.6g}" '
            f'rgba="0.4 0.28 0.16 1" {f}/>\n')
    points = np.array([[0.0, 0.0, zc_ring], [0.0, 0.0, zc_ring + 5 * CM]])
    top = base_height + peg_length
    bottom = base_height + 1 * MM  # where the ring's bottom rests
    return Scene("ring", held, fix, points, tool_target=np.array([0.0, 0.0, bottom + hold]), depth_point=0,
                 depth_goal=top - 2 * CM + ring_height / 2, corners=np.zeros((0, 2)),
                 description="a wooden-style ring onto a tight peg with a rounded top")


SCENES = {"lego": lego, "ring": ring}
