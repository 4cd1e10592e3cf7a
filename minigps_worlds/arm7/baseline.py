"""Rollouts on the arm and the paper's kinematic baseline (Section VII-A, Table I).

The baseline "planned a straight path in task space from a point 5 cm above the target to the
expected (unperturbed) target location". Here the tool first moves from its start to 5 cm above
the nominal inserted pose, then straight down to it, then holds; each path point becomes joint
angles by IK (warm-started along the path) and a joint-space PD with the full joint-space
inertia at the target, Kp = M omega^2, Kd = 2 zeta omega M, tracks them, with the joint damping
fed forward (gravity is compensated by the model). It never reacts to contact beyond its
stiffness, so a fixture moved by more than the lead-in can correct leaves the object jammed or
resting on top.
"""

import numpy as np

from minigps import validate

from ..control import _caller  # the same policy-calling convention as the 2D worlds


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


class KinematicBaseline:
    """Joint PD tracking of the straight task-space path to the *nominal* target.

    env: an ``ArmEnv``; condition: int; above: m, start height of the straight descent (paper:
    5 cm); t_approach, t_descend: s, durations of the move to that point and of the descent
    (smoothstep timing; the rest of the horizon holds the target); omega: rad/s, zeta: the PD's
    bandwidth and damping ratio. Attributes: tool_path (T, 3) m, q_ref (T, 7), qdot_ref (T, 7),
    kp, kd (7, 7). ``act(t, x) -> u (7,)`` N m, clipped to the torque limits.
    """

    def __init__(self, env, condition, above=0.05, t_approach=1.5, t_descend=1.5, omega=8.0, zeta=1.0):
        self.env = env
        c = env.check_condition(condition)
        above = validate.positive("above", above, allow_zero=True)
        t_approach = validate.positive("t_approach", t_approach)
        t_descend = validate.positive("t_descend", t_descend)
        omega, zeta = validate.positive("omega", omega), validate.positive("zeta", zeta)
        time = np.arange(env.T) * env.dt
        goal = env.tool_target(c)
        start, top = goal + env.start_offset, goal + np.array([0.0, 0.0, above])
        s1 = _smoothstep(time / t_approach)[:, None]
        s2 = _smoothstep((time - t_approach) / t_descend)[:, None]
        self._track(c, np.where(time[:, None] <= t_approach, start + s1 * (top - start), top + s2 * (goal - top)),
                    omega, zeta)

    def _track(self, c, tool_path, omega, zeta, roll=None):
        """Joint references for ``tool_path`` (T, 3) by IK from condition c's start pose (the wrist
        roll then moved by ``roll`` (T,) rad, if given) and the inertia-scaled PD gains."""
        env = self.env
        self.tool_path = tool_path
        q, qs = env.start_q(c), []
        for p in tool_path:
            q = env.kin.ik(p, seed=q)
            qs.append(q)
        self.q_ref = np.array(qs)
        if roll is not None:
            self.q_ref[:, 6] += roll
        self.qdot_ref = np.gradient(self.q_ref, env.dt, axis=0)
        self.qdot_ref[-1] = 0.0
        M = env.kin.mass_matrix(self.q_ref[-1])
        self.kp, self.kd = M * omega**2, 2 * zeta * omega * M
        self._c = np.array([env.model.dof_damping[i] for i in env.kin.dadr])
        self._lim = env.torque_limit

    def act(self, t, x):
        """Torque u: (7,) N m at step t for state x: (dX,)."""
        x = np.asarray(x, dtype=float)
        t = min(int(t), len(self.q_ref) - 1)
        q, qd = x[self.env.index["q"]], x[self.env.index["qdot"]]
        u = self.kp @ (self.q_ref[t] - q) + self.kd @ (self.qdot_ref[t] - qd) + self._c * self.qdot_ref[t]
        return np.clip(u, -self._lim, self._lim)


def rollout(env, policy, condition, rng, offset=None):
    """Run ``policy`` for one episode of env.T states (T - 1 steps), as ``minigps.trajopt.sample``.

    policy: an object with ``act(t, x)`` or ``act(t, x, rng)`` (a LinearGaussianController
    samples), or such a callable; rng: np.random.Generator (the perturbation, then the policy's
    noise); offset: a given fixture displacement (see ``ArmEnv.reset``). Returns dict(X (T, dX),
    U (T, dU), success (bool, at the last state), offset (3,), error (P, 3) m from the real
    targets, penetration (m, if ``env.track_penetration``)). Draw it with ``render.filmstrip``.
    """
    validate.rng("rng", rng)
    act = _caller(policy)
    X, U = np.empty((env.T, env.dX)), np.empty((env.T, env.dU))
    x = env.reset(condition, rng, offset=offset)
    for t in range(env.T):
        u = np.asarray(act(t, x, rng), dtype=float)
        X[t], U[t] = x, u
        if t < env.T - 1:
            x = env.step(u)
    return dict(X=X, U=U, success=env.success(), offset=env.offset.copy(), error=env.actual_point_error(),
                penetration=env.penetration, condition=int(condition))


def kinematic_baseline(env, condition, rng, offset=None, **kwargs):
    """One rollout of ``KinematicBaseline(env, condition, **kwargs)``: the ``rollout`` dict."""
    return rollout(env, KinematicBaseline(env, condition, **kwargs), condition, rng, offset=offset)


def successes(env, policy, condition, seeds, offset=None):
    """How many rollouts (one per seed, ``np.random.default_rng(seed)``) pass the scene's test."""
    return sum(bool(rollout(env, policy, condition, np.random.default_rng(s), offset=offset)["success"])
               for s in seeds)
