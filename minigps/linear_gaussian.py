"""Linear-Gaussian controllers and dynamics: the two value types of Section IV.

A time-varying linear-Gaussian controller (Section III)

    p(u_t | x_t) = N(K_t x_t + k_t, C_t),                 t = 0 .. T-1

and time-varying linear-Gaussian dynamics (Section IV)

    p(x_{t+1} | x_t, u_t) = N(F_t [x_t; u_t] + f_t, noise_t),   t = 0 .. T-2,
    p(x_0) = N(mu0, Sigma0).

Notation. The paper writes the dynamics as N(f_xt x_t + f_ut u_t, F_t); here ``F[t]`` is the
Jacobian [f_xt f_ut] of shape (dX, dX+dU), ``f[t]`` the offset, and the paper's noise covariance
(bold F_t) is called ``noise``. There are T-1 transitions for T time steps.

Both types are frozen dataclasses that check their input on construction; derived quantities
(Cholesky factor, precision) are computed once, on first use.
"""
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import validate


@dataclass(frozen=True, eq=False)
class LinearGaussianController:
    """p(u_t|x_t) = N(K_t x_t + k_t, C_t).

    K: (T, dU, dX) feedback gains, k: (T, dU) open-loop terms, C: (T, dU, dU) action covariances
    (symmetric positive definite).
    """

    K: np.ndarray
    k: np.ndarray
    C: np.ndarray

    def __post_init__(self):
        K = validate.array("K", self.K, ndim=3)
        T, dU, dX = K.shape
        if min(K.shape) < 1:
            raise ValueError(f"K must have shape (T, dU, dX) with T, dU, dX >= 1, got {K.shape}")
        k = validate.array("k", self.k, (T, dU))
        C = validate.symmetric("C", validate.array("C", self.C, (T, dU, dU)))
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "chol_C", validate.cholesky("C", C))

    @property
    def T(self):
        return self.K.shape[0]

    @property
    def dU(self):
        return self.K.shape[1]

    @property
    def dX(self):
        return self.K.shape[2]

    @cached_property
    def inv_C(self):
        """Precision C_t^-1: (T, dU, dU)."""
        eye = np.broadcast_to(np.eye(self.dU), self.C.shape)
        L_inv = np.linalg.solve(self.chol_C, eye)
        return np.swapaxes(L_inv, 1, 2) @ L_inv

    @cached_property
    def logdet_C(self):
        """log det C_t: (T,)."""
        return 2.0 * np.log(np.diagonal(self.chol_C, axis1=1, axis2=2)).sum(axis=1)

    def mean(self, t, x):
        """Mean action K_t x + k_t for one state x: (dX,) or a batch (N, dX)."""
        t, x = _step(t, self.T, "T"), validate.array("x", x)
        if x.ndim not in (1, 2) or x.shape[-1] != self.dX:
            raise ValueError(f"x must have shape ({self.dX},) or (N, {self.dX}), got {x.shape}")
        return x @ self.K[t].T + self.k[t]

    def act(self, t, x, rng):
        """Sample u_t ~ p(u_t | x_t) with an explicit ``np.random.Generator``: (dU,)."""
        validate.rng("rng", rng)
        return self.mean(t, validate.array("x", x, (self.dX,))) + self.chol_C[t] @ rng.standard_normal(self.dU)

    @classmethod
    def constant(cls, T, K, k, C):
        """A controller with the same K: (dU, dX), k: (dU,), C: (dU, dU) at every step."""
        T = validate.count("T", T, 1)
        K, k, C = (np.asarray(a, dtype=float) for a in (K, k, C))
        return cls(np.repeat(K[None], T, 0), np.repeat(k[None], T, 0), np.repeat(C[None], T, 0))


@dataclass(frozen=True, eq=False)
class LinearGaussianDynamics:
    """x_{t+1} ~ N(F_t [x_t; u_t] + f_t, noise_t), x_0 ~ N(mu0, Sigma0).

    F: (T-1, dX, dX+dU), f: (T-1, dX), noise: (T-1, dX, dX) (symmetric positive semi-definite),
    mu0: (dX,), Sigma0: (dX, dX) (symmetric positive semi-definite). dU is inferred from F.
    """

    F: np.ndarray
    f: np.ndarray
    noise: np.ndarray
    mu0: np.ndarray
    Sigma0: np.ndarray

    def __post_init__(self):
        F = validate.array("F", self.F, ndim=3)
        Tm1, dX, dXU = F.shape
        if dXU <= dX or dX < 1:
            raise ValueError(f"F must have shape (T-1, dX, dX+dU) with dX, dU >= 1, got {F.shape}")
        f = validate.array("f", self.f, (Tm1, dX))
        noise = validate.array("noise", self.noise, (Tm1, dX, dX))
        mu0 = validate.array("mu0", self.mu0, (dX,))
        Sigma0 = validate.array("Sigma0", self.Sigma0, (dX, dX))
        x_scale = np.max(np.abs(np.vstack([mu0, np.sqrt(np.abs(np.diag(Sigma0))), f])), axis=0)  # |x_i|
        object.__setattr__(self, "noise", validate.psd("noise", noise, x_scale))
        object.__setattr__(self, "Sigma0", validate.psd("Sigma0", Sigma0, x_scale))
        object.__setattr__(self, "F", F)
        object.__setattr__(self, "f", f)
        object.__setattr__(self, "mu0", mu0)

    @property
    def T(self):
        return self.F.shape[0] + 1

    @property
    def dX(self):
        return self.F.shape[1]

    @property
    def dU(self):
        return self.F.shape[2] - self.F.shape[1]

    def step(self, t, x, u, rng=None):
        """Next state mean F_t [x; u] + f_t, plus a noise sample when ``rng`` is given."""
        t = _step(t, self.T - 1, "T-1")
        x, u = validate.array("x", x, (self.dX,)), validate.array("u", u, (self.dU,))
        mean = self.F[t] @ np.concatenate([x, u]) + self.f[t]
        if rng is None:
            return mean
        validate.rng("rng", rng)
        return rng.multivariate_normal(mean, self.noise[t], method="eigh")

    @classmethod
    def time_invariant(cls, T, A, B, c=None, noise=None, mu0=None, Sigma0=None):
        """Dynamics x' = A x + B u + c with the same noise at every step (all optional but A, B)."""
        T = validate.count("T", T, 1)
        A = validate.array("A", A, ndim=2)
        dX = A.shape[0]
        A, B = validate.array("A", A, (dX, dX)), validate.array("B", B, (dX, None))
        if B.shape[1] < 1:
            raise ValueError(f"B must have shape (dX, dU) with dU >= 1, got {B.shape}")
        c = np.zeros(dX) if c is None else validate.array("c", c, (dX,))
        noise = np.zeros((dX, dX)) if noise is None else validate.array("noise", noise, (dX, dX))
        mu0 = np.zeros(dX) if mu0 is None else mu0
        Sigma0 = np.zeros((dX, dX)) if Sigma0 is None else Sigma0
        F = np.repeat(np.hstack([A, B])[None], T - 1, 0)
        return cls(F, np.repeat(c[None], T - 1, 0), np.repeat(noise[None], T - 1, 0), mu0, Sigma0)


def _step(t, n, bound):
    """A time index t in [0, n) (``bound`` names n in the message)."""
    if isinstance(t, (bool, np.bool_)) or not isinstance(t, (int, np.integer)) or not 0 <= t < n:
        raise ValueError(f"t must be an integer time step in [0, {bound} = {n}), got {t!r}")
    return int(t)
