"""The PR2-like arm's MuJoCo model: composing a scene, the joint state, kinematics and inverse
kinematics (Section VII's robot, simulated).

The arm is ``assets/arm.xml`` (seven revolute joints in the PR2's order, torque-driven, every link
with ``gravcomp="1"``, the stand-in for the PR2's spring counterbalance). A scene adds two XML
pieces: the held object's geoms inside the body ``tool`` (so its weight is compensated with the
arm's and zero torque holds still) and the fixture, a mocap body that ``reset`` can move without
recompiling (the hidden perturbation). ``compose(held, fixture)`` does the text substitution. It also
appends the joints' motors (``safety_actuators``): the torque u goes in ``data.ctrl[:7]`` and every
physics step clips it into the PR2 safety controller's velocity band.

Units SI: m, kg, s, rad, N m.
"""
from importlib import resources

import numpy as np

from . import _gl  # noqa: F401  (MUJOCO_GL before mujoco is imported)
import mujoco

JOINTS = ("shoulder_pan", "shoulder_lift", "upper_arm_roll", "elbow_flex", "forearm_roll", "wrist_flex",
          "wrist_roll")
TORQUE_LIMIT = np.array([30.0, 30.0, 30.0, 30.0, 30.0, 10.0, 10.0])  # N m (the PR2's effort limits)
# The PR2's safety controller (pr2_description's URDF: ``<limit velocity=...>`` = 0.6 x the "alpha
# tested" speeds 3.48, 3.47, 5.45, 5.5, 6, 5.13, 6 rad/s, and ``<safety_controller k_velocity=...>``;
# pr2_mechanism_model's JointState::enforceLimits applies it at 1 kHz): a joint's torque is clipped
# into [k_v (-v_max - qdot), k_v (v_max - qdot)], so it is driven no faster than about v_max.
VELOCITY_LIMIT = 0.6 * np.array([3.48, 3.47, 5.45, 5.5, 6.0, 5.13, 6.0])  # rad/s
K_VELOCITY = np.array([10.0, 10.0, 2.0, 3.0, 1.0, 4.0, 2.0])  # N m s/rad
TABLE_Z = -0.40  # m, height of the table top in the shoulder-pan frame
TIMESTEP = 0.002  # s, physics step (25 per 20 Hz control step)


def arm_xml():
    """The arm's MJCF text, with the markers ``<!--HELD-->`` and ``<!--FIXTURE-->``."""
    return resources.files(__package__).joinpath("assets", "arm.xml").read_text()


def safety_actuators():
    """MJCF of the joints' motors with the PR2's safety controller (14 actuators, ctrl[:7] = u N m).

    Per joint, motor j applies u + k_v qdot clipped to +-k_v v_max (MuJoCo's forcerange) and
    damper j applies -k_v qdot, so the joint gets clip(u, k_v (-v_max - qdot), k_v (v_max - qdot)):
    u itself inside the band, which is the PR2 rule (it also caps the band at +-effort, which only
    matters beyond v_max + effort / k_v, 5 rad/s or more). MuJoCo evaluates it at every 2 ms step.
    The safety controller's soft position limits are left out (the joints' ranges are MuJoCo limits).
    """
    motors, dampers = [], []
    for n, v, k in zip(JOINTS, VELOCITY_LIMIT, K_VELOCITY):
        motors.append(f'<general name="{n}" joint="{n}" gainprm="1" biastype="affine" biasprm="0 0 {k:g}" '
                      f'forcerange="{-k * v:.6g} {k * v:.6g}"/>')
        dampers.append(f'<general name="{n}_band" joint="{n}" gainprm="0" biastype="affine" biasprm="0 0 {-k:g}"/>')
    return "<actuator>\n" + "\n".join(motors + dampers) + "\n</actuator>\n"


def compose(held="", fixture="", extra=""):
    """An MjModel of the arm holding ``held`` (geoms in the tool frame) with ``fixture`` in the world,
    driven by ``safety_actuators``; ``extra``: further top-level MJCF sections (e.g. ``<equality>``)."""
    xml = arm_xml().replace("<!--HELD-->", held).replace("<!--FIXTURE-->", fixture)
    xml = xml.replace("</mujoco>", safety_actuators() + extra + "</mujoco>")
    return mujoco.MjModel.from_xml_string(xml)


def joint_ids(model):
    """(qpos addresses (7,), dof addresses (7,)) of the arm's joints in the PR2's order."""
    jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in JOINTS]
    return np.array([model.jnt_qposadr[j] for j in jid]), np.array([model.jnt_dofadr[j] for j in jid])


def joint_limits(model):
    """(q_min (7,), q_max (7,)) rad; unlimited joints (the two rolls) get -inf, +inf."""
    lo, hi = np.full(7, -np.inf), np.full(7, np.inf)
    for i, n in enumerate(JOINTS):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
        if model.jnt_limited[j]:
            lo[i], hi[i] = model.jnt_range[j]
    return lo, hi


class Kinematics:
    """Forward kinematics, Jacobians, the joint-space inertia and IK of the arm in ``model``.

    Works on its own MjData, so it never disturbs a running simulation. q: (7,) rad; the tool
    pose is the site ``tool`` (position (3,) m, rotation (3, 3), z up when pointing down).
    """

    def __init__(self, model):
        self.model = model
        self.data = mujoco.MjData(model)
        self.qadr, self.dadr = joint_ids(model)
        self.q_min, self.q_max = joint_limits(model)
        self.site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tool")
        self._jp, self._jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))

    def _set(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be 7 finite joint angles, got {q!r}")
        self.data.qpos[self.qadr] = q
        mujoco.mj_kinematics(self.model, self.data)

    def tool_pose(self, q):
        """(position (3,), rotation (3, 3)) of the tool frame at joint angles q."""
        self._set(q)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def points(self, q, local):
        """World positions (P, 3) of points ``local`` (P, 3) given in the tool frame."""
        p, R = self.tool_pose(q)
        return p + np.asarray(local, dtype=float) @ R.T

    def jacobian(self, q, local=(0.0, 0.0, 0.0)):
        """(J_pos (3, 7), J_rot (3, 7)) of a point ``local`` (3,) of the tool frame."""
        p, R = self.tool_pose(q)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_jac(self.model, self.data, self._jp, self._jr, p + R @ np.asarray(local, dtype=float),
                      self.model.site_bodyid[self.site])
        return self._jp[:, self.dadr].copy(), self._jr[:, self.dadr].copy()

    def mass_matrix(self, q):
        """The joint-space inertia M(q): (7, 7) kg m^2 (armature included)."""
        self._set(q)
        mujoco.mj_comPos(self.model, self.data)
        mujoco.mj_crb(self.model, self.data)
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[np.ix_(self.dadr, self.dadr)]

    def ik(self, position, rotation=None, seed=None, iterations=200, tol=1e-6, damping=1e-4, posture=0.1):
        """Joint angles q (7,) putting the tool frame at ``position`` (3,) with ``rotation`` (3, 3).

        Damped least squares from ``seed`` (7,); a pull ``posture`` toward the seed acts in the
        Jacobian's null space (the arm has one redundant degree of freedom); clipped to the joint limits. Raises ValueError
        if the pose error stays above 0.1 mm / 1 mrad (out of reach or past a limit).
        """
        target = np.asarray(position, dtype=float)
        Rt = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        q = np.asarray(self.q_seed if seed is None else seed, dtype=float).copy()
        q0 = q.copy()
        for i in range(iterations):
            p, R = self.tool_pose(q)
            e = np.concatenate([target - p, 0.5 * (np.cross(R[:, 0], Rt[:, 0]) + np.cross(R[:, 1], Rt[:, 1])
                                                    + np.cross(R[:, 2], Rt[:, 2]))])
            if e @ e < tol**2:
                break
            Jp, Jr = self.jacobian(q)
            J = np.vstack([Jp, Jr])
            Jp_inv = J.T @ np.linalg.inv(J @ J.T + damping * np.eye(6))
            pull = posture if i < iterations // 2 and e @ e > 1e-10 else 0.0  # then polish without it
            dq = Jp_inv @ e + pull * (np.eye(7) - Jp_inv @ J) @ (q0 - q)  # the pull acts in the null space
            q = np.clip(q + dq, self.q_min, self.q_max)
        p, R = self.tool_pose(q)
        err_p = np.linalg.norm(target - p)
        err_r = np.linalg.norm(R - Rt)
        if err_p > 1e-4 or err_r > 1e-3:
            raise ValueError(f"no IK solution within 0.1 mm / 1 mrad for position {target} (error "
                             f"{err_p * 1e3:.2f} mm, {err_r * 1e3:.2f} mrad)")
        return q

    # an insertion posture (tool pointing down at about (0.6, -0.2, -0.33)), found once by IK from
    # random seeds; IK starts from it so that every scene uses the same arm configuration
    q_seed = np.array([-0.824, 0.172, -1.796, -1.341, -1.692, -1.314, -2.59])
