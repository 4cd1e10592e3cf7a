"""The LQR backward pass of Section IV-A.

For time-varying linear dynamics x_{t+1} = F_t z_t + f_t + noise (z_t = [x_t; u_t]) and a
quadratic cost l_t(z) = 1/2 z^T C_t z + c_t^T z + c0_t, the Q-function and value function are
quadratic and satisfy the paper's recursion, here in absolute coordinates:

    Q_zz,t = C_t + F_t^T V_xx,t+1 F_t
    Q_z,t  = c_t + F_t^T (V_xx,t+1 f_t + V_x,t+1)
    V_xx,t = Q_xx,t - Q_ux,t^T Q_uu,t^-1 Q_ux,t
    V_x,t  = Q_x,t  - Q_ux,t^T Q_uu,t^-1 Q_u,t

with K_t = -Q_uu,t^-1 Q_ux,t and k_t = -Q_uu,t^-1 Q_u,t. The linear-Gaussian controller
N(K_t x_t + k_t, Q_uu,t^-1) solves the maximum-entropy problem min E[l(tau)] - H(p(tau))
(the paper, citing Levine & Koltun 2013). With an entropy weight (temperature) tau_t per step,
min sum_t E[l_t] - tau_t H(p(u_t|x_t)), the answer is N(K_t x_t + k_t, tau_t Q_uu,t^-1) with the
same K, k and V (the entropy only adds constants to V). There is exactly one copy of this
recursion in minigps: the KL-constrained update and guided policy search change the cost and the
temperature, not the pass.
"""
from dataclasses import dataclass

import numpy as np

from . import validate
from .linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from .quadratic import QuadraticCost


class NotPositiveDefiniteError(ValueError):
    """Q_uu,t is not positive definite: the (modified) cost is not convex enough in u."""

    def __init__(self, t):
        self.t = t
        super().__init__(
            f"Q_uu is not positive definite at t={t}: the cost is not convex enough in u along the "
            "value function (add a torque penalty, or raise eta in the KL-constrained update)")


@dataclass(frozen=True, eq=False)
class ValueFunction:
    """V_t(x) = 1/2 x^T Vxx_t x + Vx_t^T x + const, and Q_uu: the pass's by-products.

    Vxx: (T, dX, dX), Vx: (T, dX), Quu: (T, dU, dU).
    """

    Vxx: np.ndarray
    Vx: np.ndarray
    Quu: np.ndarray


def backward(dynamics, cost, temperature=1.0):
    """Solve the LQG problem: returns (LinearGaussianController, ValueFunction).

    dynamics: LinearGaussianDynamics with F (T-1, dX, dX+dU); cost: QuadraticCost with
    C (T, dX+dU, dX+dU); temperature: the entropy weight tau_t > 0, a scalar or (T,). The
    controller's covariance is tau_t Q_uu^-1 (maximum entropy).
    Raises NotPositiveDefiniteError (a ValueError) naming the first failing step.
    """
    if not isinstance(dynamics, LinearGaussianDynamics):
        raise TypeError(f"dynamics must be a LinearGaussianDynamics, got {type(dynamics).__name__}")
    if not isinstance(cost, QuadraticCost):
        raise TypeError(f"cost must be a QuadraticCost, got {type(cost).__name__}")
    T, dX, dU = dynamics.T, dynamics.dX, dynamics.dU
    if cost.C.shape != (T, dX + dU, dX + dU):
        raise ValueError(f"cost must have C of shape {(T, dX + dU, dX + dU)} to match dynamics, got {cost.C.shape}")
    tau = np.broadcast_to(validate.array("temperature", temperature), (T,)) if np.ndim(temperature) else \
        np.full(T, validate.positive("temperature", temperature))
    if np.any(tau <= 0):
        raise ValueError("temperature must be > 0 at every step")
    x, u = slice(0, dX), slice(dX, dX + dU)
    K, k = np.empty((T, dU, dX)), np.empty((T, dU))
    Vxx, Vx = np.empty((T, dX, dX)), np.empty((T, dX))
    Quu_all, C = np.empty((T, dU, dU)), np.empty((T, dU, dU))
    eye = np.eye(dU)
    for t in range(T - 1, -1, -1):
        Qzz, Qz = cost.C[t].copy(), cost.c[t].copy()
        if t < T - 1:
            Ft = dynamics.F[t]
            Qzz += Ft.T @ Vxx[t + 1] @ Ft
            Qz += Ft.T @ (Vxx[t + 1] @ dynamics.f[t] + Vx[t + 1])
        Quu = 0.5 * (Qzz[u, u] + Qzz[u, u].T)
        try:
            L = np.linalg.cholesky(Quu)
        except np.linalg.LinAlgError:
            raise NotPositiveDefiniteError(t) from None
        L_inv = np.linalg.solve(L, eye)
        Quu_inv = L_inv.T @ L_inv
        K[t] = -Quu_inv @ Qzz[u, x]
        k[t] = -Quu_inv @ Qz[u]
        V = Qzz[x, x] + Qzz[x, u] @ K[t]
        Vxx[t] = 0.5 * (V + V.T)
        Vx[t] = Qz[x] + Qzz[x, u] @ k[t]
        Quu_all[t], C[t] = Quu, tau[t] * Quu_inv
    return LinearGaussianController(K, k, C), ValueFunction(Vxx, Vx, Quu_all)
