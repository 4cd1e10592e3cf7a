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


def start_controller(env, condition=0, omega=6.0, beta=0.05, zeta=1.0):
    """A LinearGaussianController (T, 7, dX) holding condition's start pose with noise.

    u = Kp (q_start - q) - Kd qdot + noise, Kp, Kd from ``pd_gains`` at the start pose, noise
    N(0, diag((beta Kp)^2)) per step (beta in rad: 0.05 moves the object ~2 cm, 0.02 ~8 mm).
    """
    q0 = env.start_q(condition)
    kp, kd = pd_gains(env, q0, omega, zeta)
    beta = validate.positive("beta", beta)
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], q0, kp=kp, kd=kd, variance=1.0)
    C = np.broadcast_to(np.diag((beta * kp) ** 2), pd.C.shape).copy()
    return LinearGaussianController(pd.K, pd.k, C)


def limit_scaled_controller(env, condition=0, kp=2.0, kd=0.5, noise=0.1):
    """The 2D worlds' recipe for comparison: gains kp, kd and noise std in units of each joint's
    torque limit (per rad, per rad/s, N m). Unstable on this arm (see the module doc)."""
    lim = env.torque_limit
    pd = pd_controller(env.T, env.dX, env.index["q"], env.index["qdot"], env.start_q(condition), kp=kp * lim,
                       kd=kd * lim, variance=1.0)
    C = np.broadcast_to(np.diag((validate.positive("noise", noise, allow_zero=True) * lim) ** 2 + 1e-12),
                        pd.C.shape).copy()
    return LinearGaussianController(pd.K, pd.k, C)
