"""Costs for robotic manipulation (Section VI).

The task is defined by where a few points on the grasped object should be. With p_t the
points (all concatenated) and p*_t their target, each step pays the penalty

    r(d) = w d^2 + v log(d^2 + alpha),       d = ||p_t - p*_t||,

whose squared part pulls the object into the neighbourhood of the target and whose log part (the
Lorentzian rho-function) is a funnel of depth ~ v log(alpha) and floor width ~ sqrt(alpha) that
rewards precise placement. The paper uses w = 1, v = 1, alpha = 1e-5, plus quadratic penalties on
joint velocities and torques. The state already holds p_t - p* (block ``env.index["point_err"]``),
so the point term's default target is zero; a nonzero, time-varying ``target: (T, dP)`` is an
offset from p*, e.g. the shoe-tree task's intermediate waypoint.

A cost is a sum of terms, each a function of a block y = z[idx] of z = [x; u] with exact first
and second derivatives. r is written as a function of d^2, which is smooth at d = 0:
with e = y - target and r_1, r_2 the derivatives of r in d^2,

    dl/dy = 2 r_1 e,     d2l/dy2 = 2 r_1 I + 4 r_2 e e^T       (r_2 = -v / (d^2 + alpha)^2 < 0).

The e e^T term is what gives the funnel its negative curvature. (The authors' code drops a factor
2 in this Hessian; here every derivative is checked against finite differences.)
"""
from dataclasses import dataclass

import numpy as np

from . import validate
from .quadratic import QuadraticCost


def _params(w, v, alpha):
    return (validate.positive("w", w, allow_zero=True), validate.positive("v", v, allow_zero=True),
            validate.positive("alpha", alpha))


def _r(d2, w, v, alpha):
    s = d2 + alpha
    return w * d2 + v * np.log(s), w + v / s, -v / s**2


def penalty(d2, w=1.0, v=1.0, alpha=1e-5):
    """The paper's r(d) = w d^2 + v log(d^2 + alpha), as a function of the squared distance.

    d2: any shape, >= 0. Returns (r, r_1, r_2), each shaped like d2: r and its first and second
    derivatives with respect to d2, r_1 = w + v / (d2 + alpha), r_2 = -v / (d2 + alpha)^2.
    r(0) = v log(alpha): the floor of the funnel.
    """
    d2 = validate.array("d2", d2)
    if np.any(d2 < 0):
        raise ValueError("d2 must be >= 0 (it is a squared distance)")
    return _r(d2, *_params(w, v, alpha))


def funnel(d, alphas=(1e-5, 1e-3, 1e-1), w=1.0, v=1.0):
    """r(d) and its curvature in d, for plotting the funnel at several alpha (Section VI figure).

    d: (n,) distances, alphas: (A,) -> (r, r_dd), both (A, n), where by the chain rule
    r_dd = d^2 r / dd^2 = 2 r_1 + 4 d^2 r_2 = 2 w + 2 v (alpha - d^2) / (d^2 + alpha)^2.
    For w << v / alpha the curvature changes sign near d = sqrt(alpha): concave beyond the floor.
    """
    d = validate.array("d", d, ndim=1)
    alphas = validate.array("alphas", alphas, ndim=1)
    rows = [_r(d**2, *_params(w, v, a)) for a in alphas]
    return np.array([r for r, _, _ in rows]), np.array([2 * r1 + 4 * d**2 * r2 for _, r1, r2 in rows])


def _broadcastable(name, a, shapes):
    if a.shape not in shapes:
        raise ValueError(f"{name} must have one of the shapes {sorted(set(shapes), key=len)}, got {a.shape}")


@dataclass(frozen=True, eq=False)
class PointDistance:
    """l_t = weights_t r(||x_t[idx] - target_t||^2): the point-distance term of Section VI.

    idx: slice or index array of the point-error block (``env.index["point_err"]``, size dP);
    target: () / (dP,) / (T, dP) offsets of the target from p* (default 0, i.e. p* itself);
    weights: () / (T,) per-step weights >= 0 (e.g. larger at the final step); w, v >= 0, alpha > 0.
    """

    idx: object
    target: np.ndarray = 0.0
    weights: np.ndarray = 1.0
    w: float = 1.0
    v: float = 1.0
    alpha: float = 1e-5
    on = "x"

    def __post_init__(self):
        object.__setattr__(self, "target", validate.array("target", self.target))
        object.__setattr__(self, "weights", _nonnegative("weights", self.weights))
        for name, value in zip(("w", "v", "alpha"), _params(self.w, self.v, self.alpha)):
            object.__setattr__(self, name, value)

    def check(self, T, k):
        _broadcastable("target", self.target, [(), (k,), (T, k)])
        _broadcastable("weights", self.weights, [(), (T,)])

    def __call__(self, Y):
        """Y: (..., T, dP) -> l: (..., T)."""
        return self.weights * _r(np.sum((Y - self.target) ** 2, -1), self.w, self.v, self.alpha)[0]

    def expand(self, Y):
        """Y: (..., T, dP) -> l (..., T), l_y (..., T, dP), l_yy (..., T, dP, dP)."""
        E = Y - self.target
        r, r1, r2 = _r(np.sum(E**2, -1), self.w, self.v, self.alpha)
        a, b = (self.weights * r1)[..., None], (self.weights * r2)[..., None, None]
        H = 2 * a[..., None] * np.eye(E.shape[-1]) + 4 * b * E[..., :, None] * E[..., None, :]
        return self.weights * r, 2 * a * E, H


@dataclass(frozen=True, eq=False)
class QuadraticPenalty:
    """l_t = 1/2 sum_i weight_ti (y_ti - target_ti)^2 with y = x[idx] (on="x") or u[idx] (on="u").

    The joint-velocity and torque penalties of Section VI (target 0), or extra terms such as the
    bottle task's wrist spin rate (idx = the wrist's qdot entry, target = the rate).
    weight >= 0 and target: () / (k,) per entry / (T, k) per step and entry, k = size of idx.
    """

    idx: object
    weight: np.ndarray = 1.0
    target: np.ndarray = 0.0
    on: str = "x"

    def __post_init__(self):
        if self.on not in ("x", "u"):
            raise ValueError(f"on must be 'x' or 'u', got {self.on!r}")
        object.__setattr__(self, "weight", _nonnegative("weight", self.weight))
        object.__setattr__(self, "target", validate.array("target", self.target))

    def check(self, T, k):
        _broadcastable("weight", self.weight, [(), (k,), (T, k)])
        _broadcastable("target", self.target, [(), (k,), (T, k)])

    def __call__(self, Y):
        return 0.5 * np.sum(self.weight * (Y - self.target) ** 2, -1)

    def expand(self, Y):
        E = Y - self.target
        W = np.broadcast_to(self.weight, E.shape)
        return 0.5 * np.sum(W * E**2, -1), W * E, W[..., :, None] * np.eye(E.shape[-1])


def waypoint(idx, positions, step, T, weight=1.0, w=1.0, v=1.0, alpha=1e-5):
    """The user's waypoint (Section VII, the shoe tree): a PointDistance paid at one time step only.

    l_t = weight r(||x_t[idx] - positions||^2) at t = step, 0 at every other t: the object points
    (block idx, p - p*, size dP) pulled to given positions. positions: (dP,) m, the waypoint's
    points relative to their targets p* (world positions minus p*); step: int in [0, T).
    """
    step = validate.count("step", step)
    if step >= validate.count("T", T, 1):
        raise ValueError(f"step must be in [0, T = {T}), got {step}")
    weights = np.zeros(T)
    weights[step] = validate.positive("weight", weight)
    return PointDistance(idx, validate.array("positions", positions, ndim=1), weights, w, v, alpha)


def wrist_spin(qdot_idx, rate, weight=1.0, joint=6):
    """The bottle cap's spin term (Section VII): l_t = 1/2 weight_t (qdot_t[joint] - rate_t)^2.

    qdot_idx: slice of the joint velocities in x (``env.index["qdot"]``); joint: which of them
    (6, the wrist roll); rate: rad/s, () or (T,) per step (negative turns a right-hand thread
    down); weight >= 0: () or (T,) (zero outside the steps where the wrist should spin).
    """
    if not isinstance(qdot_idx, slice) or qdot_idx.stop is None:
        raise ValueError(f"qdot_idx must be a slice with a stop (env.index['qdot']), got {qdot_idx!r}")
    cols, j = range(qdot_idx.stop)[qdot_idx], validate.count("joint", joint)
    if j >= len(cols):
        raise ValueError(f"joint must be in [0, {len(cols)}), got {j}")
    weight, rate = (validate.array(n, a) for n, a in (("weight", weight), ("rate", rate)))
    return QuadraticPenalty(cols[j], *(a[:, None] if a.ndim == 1 else a for a in (weight, rate)))


def _nonnegative(name, value):
    a = validate.array(name, value)
    if np.any(a < 0):
        raise ValueError(f"{name} must be >= 0")
    return a


def _indices(name, idx, n):
    """Resolve a slice / int / index array / mask into distinct integer indices into range(n)."""
    if isinstance(idx, slice) and any(b is not None and not -n <= b <= n for b in (idx.start, idx.stop)):
        raise ValueError(f"{name} = {idx!r} reaches beyond a block of size {n}")
    try:
        i = np.atleast_1d(np.arange(n)[idx])
    except (IndexError, TypeError, ValueError) as err:
        raise ValueError(f"{name} is not a valid index into a block of size {n}: {err}") from None
    if i.ndim != 1 or i.size == 0 or np.unique(i).size != i.size:
        raise ValueError(f"{name} must select at least one entry, each once, got {idx!r}")
    return i


class Cost:
    """A sum of terms, l_t(x, u) = sum_j term_j(z_t[idx_j]), implementing the DESIGN.md interface.

    terms: PointDistance / QuadraticPenalty objects (anything with ``idx``, ``on``,
    ``check(T, k)``, ``__call__(Y)`` and ``expand(Y)``); T, dX, dU: the problem sizes.
    """

    def __init__(self, terms, T, dX, dU):
        self.T, self.dX, self.dU = (validate.count(n, s, 1) for n, s in (("T", T), ("dX", dX), ("dU", dU)))
        self.terms = list(terms)
        self._blocks = []
        for j, term in enumerate(self.terms):
            size, offset = (self.dX, 0) if term.on == "x" else (self.dU, self.dX)
            i = _indices(f"terms[{j}].idx", term.idx, size)
            term.check(self.T, i.size)
            self._blocks.append(offset + i)

    def _z(self, X, U, names):
        """Check X: (..., T, dX), U: (..., T, dU) (exactly 2-D when names are lower case) -> Z."""
        X, U = validate.array(names[0], X), validate.array(names[1], U)
        for name, A, d in zip(names, (X, U), (self.dX, self.dU)):
            if A.ndim < 2 or A.shape[-2:] != (self.T, d) or (name.islower() and A.ndim != 2):
                lead = "" if name.islower() else "..., "
                raise ValueError(f"{name} must have shape ({lead}{self.T}, {d}), got {A.shape}")
        if X.shape[:-1] != U.shape[:-1]:
            raise ValueError(f"{names[0]} and {names[1]} must have the same leading shape, got {X.shape} and {U.shape}")
        return np.concatenate([X, U], -1)

    def __call__(self, X, U):
        """X: (..., T, dX), U: (..., T, dU) -> l: (..., T)."""
        Z = self._z(X, U, ("X", "U"))
        return sum(term(Z[..., i]) for term, i in zip(self.terms, self._blocks)) + np.zeros(Z.shape[:-1])

    def derivatives(self, x, u):
        """x: (T, dX), u: (T, dU) -> l (T,), l_x (T,dX), l_u (T,dU), l_xx (T,dX,dX), l_uu (T,dU,dU), l_ux (T,dU,dX)."""
        z = self._z(x, u, ("x", "u"))
        T, dZ = z.shape
        l, l_z, l_zz = np.zeros(T), np.zeros((T, dZ)), np.zeros((T, dZ, dZ))
        for term, i in zip(self.terms, self._blocks):
            li, gi, Hi = term.expand(z[:, i])
            l += li
            l_z[:, i] += gi
            l_zz[:, i[:, None], i] += Hi
        dX = self.dX
        return l, l_z[:, :dX], l_z[:, dX:], l_zz[:, :dX, :dX], l_zz[:, dX:, dX:], l_zz[:, dX:, :dX]


def manipulation_cost(env, target=0.0, weights=1.0, w=1.0, v=1.0, alpha=1e-5,
                      velocity_weight=1e-3, torque_weight=1e-3, extra=()):
    """The Section VI cost for an environment (``env.T, env.dX, env.dU, env.index``).

    Point distance on ``env.index["point_err"]`` (target, weights, w, v, alpha as in
    PointDistance) + 1/2 velocity_weight ||qdot||^2 on ``env.index["qdot"]`` + 1/2 torque_weight
    ||u||^2 (scalars or per-joint arrays) + any ``extra`` terms. The paper gives no values for the
    velocity and torque weights; the defaults are small so that the point term dominates.
    """
    terms = [PointDistance(env.index["point_err"], target, weights, w, v, alpha),
             QuadraticPenalty(env.index["qdot"], velocity_weight),
             QuadraticPenalty(slice(None), torque_weight, on="u"), *extra]
    return Cost(terms, env.T, env.dX, env.dU)


def expand(cost, X, U):
    """The average over samples of each sample's second-order expansion of ``cost``.

    X: (N, T, dX), U: (N, T, dU) -> QuadraticCost over z = [x; u] in absolute coordinates, with
    l_zz = [[l_xx, l_ux^T], [l_ux, l_uu]] (the local cost model of Section IV-A).
    """
    if not callable(getattr(cost, "derivatives", None)):
        raise TypeError(f"cost must have a derivatives(x, u) method (see DESIGN.md), got {type(cost).__name__}")
    X, U = validate.array("X", X, ndim=3), validate.array("U", U, ndim=3)
    if X.shape[:2] != U.shape[:2] or X.shape[0] == 0:
        raise ValueError(f"X and U must hold the same N >= 1 samples of T steps, got {X.shape} and {U.shape}")
    models = []
    for x, u in zip(X, U):
        l, l_x, l_u, l_xx, l_uu, l_ux = cost.derivatives(x, u)
        l_zz = np.concatenate([np.concatenate([l_xx, np.swapaxes(l_ux, 1, 2)], 2),
                               np.concatenate([l_ux, l_uu], 2)], 1)
        models.append(QuadraticCost.from_expansion(np.concatenate([x, u], -1), l, np.concatenate([l_x, l_u], -1), l_zz))
    return QuadraticCost.average(models)
