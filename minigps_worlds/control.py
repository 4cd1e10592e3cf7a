"""Rollouts and the paper's kinematic baseline (Section VII-A, Table I).

The baseline "planned a straight path in task space from a point 5 cm above the target to the
expected (unperturbed) target location": here the object's tip first moves from its start to 5 cm
above the nominal target, then straight down to the nominal target, then holds. Each path point
is turned into joint angles by closed-form inverse kinematics (``PlanarArm.ik``) and tracked by a
joint PD controller. The controller does not react to contact beyond its PD stiffness, so when
the fixture is displaced by more than the chamfer or rounded top can correct against that
stiffness, the object jams or lands on the fixture.
"""
import inspect

import numpy as np

from minigps import validate as _checks  # the public input checks shared with the algorithm


def _smoothstep(s):
    s = np.clip(s, 0.0, 1.0)
    return s * s * (3.0 - 2.0 * s)


class KinematicBaseline:
    """Joint PD tracking of the straight task-space path to the *nominal* target.

    env: an ``InsertionEnv``; condition: int; above: height (m) of the point above the target
    where the straight descent starts (paper: 5 cm); t_approach, t_descend: durations (s) of the
    move to that point and of the descent (each with smoothstep timing; the rest of the horizon
    holds the target); omega (rad/s), zeta: PD bandwidth and damping ratio, with gain matrices
    scaled by the joint-space inertia at the target, Kp = M omega^2, Kd = 2 zeta omega M (n, n)
    (every mode of the arm gets the same bandwidth; scaling by diag(M) alone over-damps the light
    elbow-wrist mode, which then oscillates at the 20 Hz hold rate);
    tilt: an orientation error (rad) of the whole path, to show a misaligned insertion jamming.

    Attributes: tip_path (T, 2) m, q_ref (T, n) rad, qdot_ref (T, n) rad/s, kp, kd (n, n).
    ``act(t, x) -> u (n,)``: u = Kp (q_ref - q) + Kd (qdot_ref - qdot) + c qdot_ref (the joint
    damping c fed forward), clipped to the torque limits.
    """

    def __init__(self, env, condition, above=0.05, t_approach=1.0, t_descend=1.0, omega=8.0, zeta=1.0,
                 tilt=0.0):
        self.env = env
        c = env.check_condition(condition)
        above = _checks.positive("above", above, allow_zero=True)
        t_approach = _checks.positive("t_approach", t_approach)
        t_descend = _checks.positive("t_descend", t_descend)
        omega, zeta = _checks.positive("omega", omega), _checks.positive("zeta", zeta)
        tilt = float(_checks.array("tilt", tilt, ()))
        T, dt, arm = env.T, env.dt, env.arm
        time = np.arange(T) * dt
        start, goal = env.start_tip(c), env.conditions[c]
        top = goal + np.array([0.0, above])
        s1 = _smoothstep(time / t_approach)[:, None]
        s2 = _smoothstep((time - t_approach) / t_descend)[:, None]
        self.tip_path = np.where(time[:, None] <= t_approach, start + s1 * (top - start), top + s2 * (goal - top))
        angle = env.target_angle + tilt
        self.q_ref = np.array([arm.ik(p, angle, env.scene.tip_local, elbow=-1) for p in self.tip_path])
        self.qdot_ref = np.gradient(self.q_ref, dt, axis=0)
        self.qdot_ref[-1] = 0.0
        M = arm.mass_matrix(self.q_ref[-1])
        self.kp, self.kd = M * omega**2, 2 * zeta * omega * M
        self._c = np.asarray(arm.damping, dtype=float)
        self._lim = np.asarray(arm.torque_limit, dtype=float)

    def act(self, t, x):
        """Torque u: (n,) N m at step t for state x: (dX,)."""
        x = _checks.array("x", x, (self.env.dX,))
        t = min(_checks.count("t", t), len(self.q_ref) - 1)
        q, qd = x[self.env.index["q"]], x[self.env.index["qdot"]]
        u = self.kp @ (self.q_ref[t] - q) + self.kd @ (self.qdot_ref[t] - qd) + self._c * self.qdot_ref[t]
        return np.clip(u, -self._lim, self._lim)


def _caller(policy):
    """Turn a policy into f(t, x, rng) -> u. Accepts objects with act(t, x[, rng]) or callables."""
    f = policy.act if hasattr(policy, "act") else policy
    if not callable(f):
        raise TypeError(f"policy must be callable or have an act method, got {type(policy).__name__}")
    try:
        params = [p for p in inspect.signature(f).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD, p.VAR_POSITIONAL)]
        three = len(params) >= 3 or any(p.kind == p.VAR_POSITIONAL for p in params)
    except (TypeError, ValueError):
        three = False
    return (lambda t, x, rng: f(t, x, rng)) if three else (lambda t, x, rng: f(t, x))


def rollout(env, policy, condition, rng, offset=None, frames=True):
    """Run ``policy`` for one episode of env.T states (T - 1 steps), as ``minigps.trajopt.sample``.

    policy: an object with ``act(t, x)`` or ``act(t, x, rng)`` (e.g. a LinearGaussianController),
    or such a callable; condition: int; rng: np.random.Generator (the fixture perturbation, then the
    policy's noise); offset: optional (2,) m fixture displacement instead of a sampled one.
    Returns dict(X (T, dX), U (T, dU), frames (list of T ``Frame``, or None), success (bool, at the
    last state), offset (2,) m, error (P, 2) m: the points' final error from the real targets).
    """
    _checks.rng("rng", rng)
    act = _caller(policy)
    T = env.T
    X, U = np.empty((T, env.dX)), np.empty((T, env.dU))
    fr = [] if frames else None
    x = env.reset(condition, rng, offset=offset)
    for t in range(T):
        u = np.asarray(act(t, x, rng), dtype=float)
        X[t], U[t] = x, u
        if frames:
            fr.append(env.frame())
        if t < T - 1:
            x = env.step(u)
    return dict(X=X, U=U, frames=fr, success=env.success(), offset=env.offset.copy(),
                error=env.actual_point_error())


def kinematic_baseline(env, condition, rng, offset=None, frames=True, **kwargs):
    """Run the ``KinematicBaseline`` once: returns (X (T, dX), U (T, dU), success: bool).

    The fixture displacement is sampled from ``rng`` per the env's perturbation settings, or given
    as ``offset`` (2,) m. kwargs go to ``KinematicBaseline``. For the frames, use
    ``rollout(env, KinematicBaseline(env, condition), condition, rng)``.
    """
    r = rollout(env, KinematicBaseline(env, condition, **kwargs), condition, rng, offset=offset, frames=frames)
    return r["X"], r["U"], r["success"]
