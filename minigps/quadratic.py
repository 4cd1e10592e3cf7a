"""Local quadratic cost models: the form every backward pass and expected cost works with.

A ``QuadraticCost`` holds, for each time step t, the quadratic function of z = [x; u]

    l_t(z) = 1/2 z^T C_t z + c_t^T z + c0_t

in absolute coordinates (not around a nominal trajectory). Costs add and scale, so the
KL-constrained update's modified cost l/eta - log p_hat(u|x) (Section IV-A) and, later, the
guided-policy-search term are just more ``QuadraticCost`` terms added before one backward pass.
"""
from dataclasses import dataclass

import numpy as np

from . import validate


@dataclass(frozen=True, eq=False)
class QuadraticCost:
    """C: (T, dZ, dZ) Hessians (symmetric), c: (T, dZ) gradients at z = 0, c0: (T,) constants."""

    C: np.ndarray
    c: np.ndarray
    c0: np.ndarray

    def __post_init__(self):
        C = validate.array("C", self.C, ndim=3)
        T, dZ, _ = C.shape
        if C.shape != (T, dZ, dZ) or T < 1 or dZ < 1:
            raise ValueError(f"C must have shape (T, dZ, dZ) with T, dZ >= 1, got {C.shape}")
        object.__setattr__(self, "C", validate.symmetric("C", C))
        object.__setattr__(self, "c", validate.array("c", self.c, (T, dZ)))
        object.__setattr__(self, "c0", validate.array("c0", self.c0, (T,)))

    @property
    def T(self):
        return self.C.shape[0]

    @property
    def dZ(self):
        return self.C.shape[1]

    def __add__(self, other):
        if not isinstance(other, QuadraticCost):
            return NotImplemented
        if other.C.shape != self.C.shape:
            raise ValueError(f"cannot add QuadraticCost of shapes {self.C.shape} and {other.C.shape}")
        return QuadraticCost(self.C + other.C, self.c + other.c, self.c0 + other.c0)

    def __mul__(self, scale):
        """Scale by a number, or step by step by an array of shape (T,)."""
        if np.ndim(scale):
            s = validate.array("scale", scale, (self.T,))
            return QuadraticCost(s[:, None, None] * self.C, s[:, None] * self.c, s * self.c0)
        s = float(scale)
        if not np.isfinite(s):
            raise ValueError(f"scale must be finite, got {scale!r}")
        return QuadraticCost(s * self.C, s * self.c, s * self.c0)

    __rmul__ = __mul__

    def __truediv__(self, scale):
        return self * (1.0 / validate.positive("scale", scale))

    def __call__(self, Z):
        """Evaluate at Z: (..., T, dZ) -> (..., T)."""
        Z = np.asarray(Z, dtype=float)
        return 0.5 * np.einsum("...ti,tij,...tj->...t", Z, self.C, Z) + np.einsum("...ti,ti->...t", Z, self.c) + self.c0

    @classmethod
    def from_expansion(cls, z_bar, l, l_z, l_zz):
        """Second-order Taylor expansion about z_bar, moved to absolute coordinates.

        z_bar: (T, dZ), l: (T,), l_z: (T, dZ), l_zz: (T, dZ, dZ) give
        l_t(z) ~ l + l_z^T (z - z_bar) + 1/2 (z - z_bar)^T l_zz (z - z_bar).
        """
        z_bar = validate.array("z_bar", z_bar, ndim=2)
        T, dZ = z_bar.shape
        l = validate.array("l", l, (T,))
        l_z = validate.array("l_z", l_z, (T, dZ))
        l_zz = validate.array("l_zz", l_zz, (T, dZ, dZ))
        Hz = np.einsum("tij,tj->ti", l_zz, z_bar)
        c = l_z - Hz
        c0 = l - np.einsum("ti,ti->t", l_z, z_bar) + 0.5 * np.einsum("ti,ti->t", z_bar, Hz)
        return cls(l_zz, c, c0)

    @classmethod
    def average(cls, costs):
        """The mean of several quadratic costs (e.g. one expansion per sample)."""
        costs = list(costs)
        if not costs:
            raise ValueError("costs must not be empty")
        total = costs[0]
        for q in costs[1:]:
            total = total + q
        return total * (1.0 / len(costs))
