"""The start controller on the arm: a joint PD holding the start pose, with exploration noise,
both scaled by the joint-space inertia (Section IV's initial p(u|x); the paper leaves it to the user).

Why not the 2D recipe (gains and noise proportional to the torque limits, kp = 2 x limit per rad,
kd = 0.5 x limit per rad/s): the torque is held for a whole 20 Hz step, so a joint with inertia
M_jj and damping gain kd_j is stable only if kd_j dt / M_jj stays below ~2. The PR2's wrist has
M ~ 0.04 kg m^2 (mostly rotor inertia) and a 10 N m limit: kd = 5 N m s/rad gives kd dt / M ~ 6,
and the wrist oscillates with growing amplitude. Scaling by the inertia gives every joint the same
bandwidth omega: Kp_j = M_jj omega^2, Kd_j = 2 omega M_jj, so kd dt / M = 2 omega dt (0.6 at
omega = 6 rad/s). Noise: a torque std of beta x Kp_j (N m) is what a reference jitter of beta
rad would produce, so every joint explores by a similar angle.
"""
import numpy as np

from minigps import validate
from minigps.linear_gaussian import LinearGaussianController
from minigps.trajopt import pd_controller


def pd_gains(env, q, omega=6.0, zeta=1.0):
    """Inertia-scaled joint gains at q (7,): (kp (7,) N m/rad, kd (7,) N m s/rad)."""
    omega, zeta = validate.positive("omega", omega), validate.positive("zeta", zeta)
    m = np.diag(env.mass_matrix(q))
    return m * omega**2, 2 * zeta * omega * m


def start_controller(env, condition=0, omega=6.0, beta=0.05, zeta=1.0, spin=None):
    """A LinearGaussianController (T, 7, dX) holding condition's start pose with noise.

    u = Kp (q_start - q) - Kd qdot + noise, Kp, Kd from ``pd_gains`` at the start pose, noise
    N(0, diag((beta Kp)^2)) per step (beta in rad: 0.05 moves the object ~2 cm, 0.02 ~8 mm).
    spin: None, or dict(rate (rad/s), start (s)[, joint (default 6, the wrist roll)]): that
    joint's PD then tracks a reference turning at ``rate`` from ``start`` on, q_ref(t) = q_start +
    rate max(t dt - start, 0), qdot_ref = rate from then (its share of k per step).
    """
    q0 = env.start_q(condition)
    kp, kd = pd_gains(env, q0, omega, zeta)
    beta = validate.positive("beta", beta)
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], q0, kp=kp, kd=kd, variance=1.0)
    C = np.broadcast_to(np.diag((beta * kp) ** 2), pd.C.shape).copy()
    k = pd.k.copy()
    if spin is not None:
        j = validate.index("spin joint", spin.get("joint", 6), kp.size)
        rate = float(validate.array("spin rate", spin["rate"], ()))
        start = validate.positive("spin start", spin["start"], allow_zero=True)
        t = np.arange(env.T) * env.dt
        k[:, j] += kp[j] * rate * np.maximum(t - start, 0.0) + kd[j] * rate * (t >= start)
    return LinearGaussianController(pd.K, k, C)


def limit_scaled_controller(env, condition=0, kp=2.0, kd=0.5, noise=0.1):
    """The 2D worlds' recipe for comparison: gains kp, kd and noise std in units of each joint's
    torque limit (per rad, per rad/s, N m). Unstable on this arm (see the module doc)."""
    lim = env.torque_limit
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], env.start_q(condition), kp=kp * lim,
                       kd=kd * lim, variance=1.0)
    C = np.broadcast_to(np.diag((validate.positive("noise", noise, allow_zero=True) * lim) ** 2 + 1e-12),
                        pd.C.shape).copy()
    return LinearGaussianController(pd.K, pd.k, C)


def held_torque_step(m, c, dt):
    """One control step of a single joint driven by a torque held for dt: (Phi (2, 2), Gamma (2,)).

    m: inertia (kg m^2), c: viscous damping (N m s/rad); the joint obeys m qddot = u - c qdot with u
    constant over the step, so [q, qdot]_{k+1} = Phi [q, qdot]_k + Gamma u_k exactly.
    """
    a = c / m
    if a * dt < 1e-8:  # no damping: the limits of the expressions below
        e1, e2 = dt, dt**2 / 2
    else:
        e1 = (1 - np.exp(-a * dt)) / a  # integral of exp(-a s) over the step
        e2 = (dt - e1) / a  # integral of the above from 0 to s, over the step
    Phi = np.array([[1.0, e1], [0.0, np.exp(-a * dt)]])
    return Phi, np.array([e2, e1]) / m


def stationary_std(m, c, dt, kp, kd):
    """Stationary std (rad) of a joint's angle under u = -kp q - kd qdot + w, w ~ N(0, 1) N m held
    per step (the decoupled model of one joint). Raises ValueError if the loop is unstable."""
    Phi, G = held_torque_step(m, c, dt)
    A = Phi - np.outer(G, [kp, kd])
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1:
        raise ValueError(f"the loop kp={kp:g}, kd={kd:g} is unstable for inertia {m:g} at dt={dt:g}")
    # P = A P A' + G G'  <=>  (I - A kron A) vec(P) = vec(G G')
    P = np.linalg.solve(np.eye(4) - np.kron(A, A), np.outer(G, G).ravel()).reshape(2, 2)
    return float(np.sqrt(P[0, 0]))


def design_start_gains(m, c, lever, dt, omega, spread):
    """Gains and noise for the start controller from the joint-space inertia (all (n,) arrays).

    m: diag of M (kg m^2); c: joint damping; lever: |dp/dq_j| (m/rad), how far the object point
    moves per radian of joint j; dt: control step; omega: bandwidth (rad/s); spread: m, the rms
    distance by which the noise should move the object point. Each joint gets Kp = m omega^2,
    Kd = 2 omega m and a torque noise std sigma_j such that in the decoupled model its angle's
    stationary std is spread / (lever_j sqrt(n)) (equal shares of the point's variance).
    Returns (kp, kd, sigma), each (n,).
    """
    m, c, lever = (np.asarray(v, dtype=float) for v in (m, c, lever))
    kp, kd = m * omega**2, 2 * omega * m
    share = spread / (lever * np.sqrt(len(m)))
    sigma = np.array([share[j] / stationary_std(m[j], c[j], dt, kp[j], kd[j]) for j in range(len(m))])
    return kp, kd, sigma


def designed_controller(env, condition=0, omega=6.0, spread=0.01, point=0, min_lever=0.05):
    """The start controller with gains and noise from ``design_start_gains`` for object point
    ``point``; a joint that hardly moves that point (the wrist roll about the ring's axis) is
    treated as if its lever were ``min_lever`` m, so that it explores a bounded angle."""
    q0 = env.start_q(condition)
    Jp, Jr = env.kin.jacobian(q0, env.scene.points[point])
    lever = np.maximum(np.linalg.norm(Jp, axis=0), min_lever)
    c = env.model.dof_damping[env.kin.dadr]
    kp, kd, sigma = design_start_gains(np.diag(env.mass_matrix(q0)), c, lever, env.dt, omega, spread)
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], q0, kp=kp, kd=kd, variance=1.0)
    return LinearGaussianController(pd.K, pd.k, np.broadcast_to(np.diag(sigma**2), pd.C.shape).copy())
