"""Kinematics and rigid-body quantities of a planar serial arm (NumPy only, no simulator).

Conventions (SI units: metres, kilograms, seconds, radians, newton metres):

- The arm has n revolute joints (n = 2 or 3). Joint 1 sits at ``base``; link i runs from joint i
  to joint i+1 along its own local x axis and has length ``lengths[i]``.
- Joint angles are relative: q_1 is link 1's angle from the world x axis, q_i (i > 1) is link i's
  angle relative to link i-1. The absolute angle of link i is theta_i = q_1 + ... + q_i.
- Each link's frame has its origin at its proximal joint and its x axis along the link, so a point
  fixed to link i has constant local coordinates ``r`` and world position o_i + R(theta_i) r.
- The held object is part of the last link (welded at its end), so points on the object are local
  points of the last link.

The simulator (``minigps_worlds.planar``) builds its bodies from the same numbers, so the forward
kinematics here matches the simulated arm up to the joint drift of the iterative constraint solver
(measured < 0.05 mm).
"""
from dataclasses import dataclass

import numpy as np


def rot(theta):
    """2x2 rotation matrix (or a stack (..., 2, 2) for an array of angles)."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def _perp(v):
    """z x v for planar vectors v: (..., 2)."""
    return np.stack([-v[..., 1], v[..., 0]], -1)


@dataclass(frozen=True)
class PlanarArm:
    """A planar torque-controlled arm.

    lengths, masses, moments, damping, torque_limit, q_min, q_max: (n,); coms: (n, 2) local centre of
    mass of each link (including the held object for the last link); moments are about the centre
    of mass and include the reflected rotor inertia of the joint motor (MuJoCo's "armature");
    damping in N m s/rad acts on the relative joint velocity; torque_limit in N m (|u_i| is clipped
    to it); joint limits in rad; base: (2,) position of joint 1 in metres.
    """

    lengths: tuple
    masses: tuple
    coms: tuple
    moments: tuple
    damping: tuple
    torque_limit: tuple
    q_min: tuple
    q_max: tuple
    base: tuple = (0.0, 0.0)

    def __post_init__(self):
        n = len(self.lengths)
        if n not in (2, 3):
            raise ValueError(f"lengths must have 2 or 3 entries (links), got {n}")
        for name in ("masses", "moments", "damping", "torque_limit", "q_min", "q_max"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (n,) or not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be {n} finite numbers, got {getattr(self, name)!r}")
        for name in ("lengths", "masses", "moments", "torque_limit"):
            if np.any(np.asarray(getattr(self, name), dtype=float) <= 0):
                raise ValueError(f"{name} must be > 0")
        if np.any(np.asarray(self.damping, dtype=float) < 0):
            raise ValueError("damping must be >= 0")
        if np.any(np.asarray(self.q_min, dtype=float) >= np.asarray(self.q_max, dtype=float)):
            raise ValueError("q_min must be < q_max")
        if np.asarray(self.coms, dtype=float).shape != (n, 2):
            raise ValueError(f"coms must have shape ({n}, 2)")

    @property
    def n(self):
        """Number of joints (= dU)."""
        return len(self.lengths)

    def _check_q(self, q):
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q must be {self.n} finite joint angles (shape ({self.n},)), got {q!r}")
        return q

    def frames(self, q):
        """Joint positions and absolute link angles.

        q: (n,) -> (origins (n+1, 2), theta (n,)). origins[i] is joint i+1 (link i's origin);
        origins[n] is the end of the last link (the flange where the object is welded).
        """
        q = self._check_q(q)
        theta = np.cumsum(q)
        L = np.asarray(self.lengths, dtype=float)
        steps = L[:, None] * np.stack([np.cos(theta), np.sin(theta)], -1)
        origins = np.asarray(self.base, dtype=float) + np.vstack([np.zeros(2), np.cumsum(steps, 0)])
        return origins, theta

    def points(self, q, local):
        """World positions of points fixed to the last link: local (P, 2) -> (P, 2)."""
        origins, theta = self.frames(q)
        local = np.asarray(local, dtype=float).reshape(-1, 2)
        return origins[self.n - 1] + local @ rot(theta[-1]).T

    def point_jacobian(self, q, local):
        """d points / d q for points fixed to the last link: local (P, 2) -> (P, 2, n)."""
        origins, _ = self.frames(q)
        p = self.points(q, local)
        return np.stack([_perp(p - origins[j]) for j in range(self.n)], -1)

    def mass_matrix(self, q):
        """Joint-space inertia M(q): (n, n), sum over links of m J_c^T J_c + I J_w^T J_w."""
        origins, theta = self.frames(q)
        M = np.zeros((self.n, self.n))
        coms = np.asarray(self.coms, dtype=float)
        for i in range(self.n):
            c = origins[i] + rot(theta[i]) @ coms[i]
            Jc = np.zeros((2, self.n))
            for j in range(i + 1):
                Jc[:, j] = _perp(c - origins[j])
            Jw = np.zeros(self.n)
            Jw[: i + 1] = 1.0
            M += self.masses[i] * Jc.T @ Jc + self.moments[i] * np.outer(Jw, Jw)
        return M

    def ik(self, position, angle=None, local=(0.0, 0.0), elbow=-1):
        """Closed-form inverse kinematics.

        Finds q: (n,) that puts the last-link point ``local`` (2,) at world ``position`` (2,) and, for
        n = 3, the last link at absolute angle ``angle`` (rad). For n = 2 ``angle`` must be None (two
        joints fix only the point's position; the orientation follows from it). ``elbow`` = -1 or +1 picks the sign of q_2. Raises ``ValueError`` if the point is out of reach.
        Joint limits are not enforced here (see ``within_limits``).
        """
        position = np.asarray(position, dtype=float)
        local = np.asarray(local, dtype=float)
        for name, v in (("position", position), ("local", local)):
            if v.shape != (2,) or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be a finite (2,) vector, got {v!r}")
        if angle is not None and not np.isfinite(angle):
            raise ValueError(f"angle must be a finite number of radians, got {angle!r}")
        if elbow not in (-1, 1):
            raise ValueError(f"elbow must be -1 or +1, got {elbow!r}")
        L = np.asarray(self.lengths, dtype=float)
        if self.n == 3:
            if angle is None:
                raise ValueError("angle is required for a 3-link arm")
            wrist = position - rot(angle) @ local  # joint 3
            q12 = self._ik2(wrist - np.asarray(self.base), L[0], L[1], elbow, "position")
            return np.array([q12[0], q12[1], angle - q12[0] - q12[1]])
        if angle is not None:
            raise ValueError("angle must be None for a 2-link arm (it cannot be chosen)")
        # 2 links: the point is at local r in link 2's frame (origin at joint 2), i.e. a virtual
        # second link of length |r| turned by atan2(r_y, r_x) from link 2's axis.
        l2 = np.hypot(*local)
        off = np.arctan2(local[1], local[0])
        q = self._ik2(position - np.asarray(self.base), L[0], l2, elbow, "position")
        return np.array([q[0], q[1] - off])

    @staticmethod
    def _ik2(p, l1, l2, elbow, name):
        d2 = p @ p
        c2 = (d2 - l1**2 - l2**2) / (2 * l1 * l2)
        if not -1.0 <= c2 <= 1.0:
            raise ValueError(f"{name} is out of reach of the arm (distance {np.sqrt(d2):.4f} m)")
        q2 = elbow * np.arccos(c2)
        q1 = np.arctan2(p[1], p[0]) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        return np.array([q1, q2])

    def within_limits(self, q, margin=0.0):
        """True if q_min + margin <= q <= q_max - margin elementwise."""
        q = self._check_q(q)
        return bool(np.all(q >= np.asarray(self.q_min) + margin) and np.all(q <= np.asarray(self.q_max) - margin))
