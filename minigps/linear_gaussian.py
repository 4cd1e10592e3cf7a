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
        k = validate.array("k", self.k, (T, dU))
        C = validate.array("C", self.C, (T, dU, dU))
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "k", k)
        object.__setattr__(self, "C", 0.5 * (C + np.swapaxes(C, 1, 2)))
        object.__setattr__(self, "chol_C", validate.cholesky("C", self.C))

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
        x = np.asarray(x, dtype=float)
        return x @ self.K[t].T + self.k[t]

    def act(self, t, x, rng):
        """Sample u_t ~ p(u_t | x_t) with an explicit ``np.random.Generator``: (dU,)."""
        validate.rng("rng", rng)
        return self.mean(t, x) + self.chol_C[t] @ rng.standard_normal(self.dU)

    @classmethod
    def constant(cls, T, K, k, C):
        """A controller with the same K: (dU, dX), k: (dU,), C: (dU, dU) at every step."""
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
        if dXU <= dX:
            raise ValueError(f"F must have shape (T-1, dX, dX+dU) with dU >= 1, got {F.shape}")
        f = validate.array("f", self.f, (Tm1, dX))
        noise = validate.array("noise", self.noise, (Tm1, dX, dX))
        mu0 = validate.array("mu0", self.mu0, (dX,))
        Sigma0 = validate.array("Sigma0", self.Sigma0, (dX, dX))
        for name, S in (("noise", noise), ("Sigma0", Sigma0)):
            S = 0.5 * (S + np.swapaxes(S, -1, -2))
            scale = 1e-9 * (1.0 + np.abs(S).max(initial=0.0))
            if np.linalg.eigvalsh(S).min(initial=0.0) < -scale:
                raise ValueError(f"{name} must be positive semi-definite")
            object.__setattr__(self, name, S)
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
        mean = self.F[t] @ np.concatenate([x, u]) + self.f[t]
        if rng is None:
            return mean
        validate.rng("rng", rng)
        return rng.multivariate_normal(mean, self.noise[t], method="eigh")

    @classmethod
    def time_invariant(cls, T, A, B, c=None, noise=None, mu0=None, Sigma0=None):
        """Dynamics x' = A x + B u + c with the same noise at every step (all optional but A, B)."""
        A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
        dX = A.shape[0]
        c = np.zeros(dX) if c is None else np.asarray(c, dtype=float)
        noise = np.zeros((dX, dX)) if noise is None else np.asarray(noise, dtype=float)
        mu0 = np.zeros(dX) if mu0 is None else mu0
        Sigma0 = np.zeros((dX, dX)) if Sigma0 is None else Sigma0
        F = np.repeat(np.hstack([A, B])[None], T - 1, 0)
        return cls(F, np.repeat(c[None], T - 1, 0), np.repeat(noise[None], T - 1, 0), mu0, Sigma0)
