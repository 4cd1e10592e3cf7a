"""The KL-constrained LQG update of Section IV-A, with dual gradient descent on eta.

    min_p E_p[l(tau)] - sum_t nu_t H(p(u_t|x_t))   s.t.   KL(p(tau) || p_hat(tau)) <= epsilon

The paper's problem is nu = 0. Its Lagrangian E_p[l] + eta (KL - epsilon) has the form of a
maximum-entropy problem under the modified cost

    l~(x, u) = (l(x, u) - eta log p_hat(u|x)) / (eta + nu)        (nu = 0: l/eta - log p_hat),

so one LQR backward pass (``minigps.lqr.backward``, with cost l - eta log p_hat and
temperature eta + nu_t) minimises it for a given eta. The dual
variable eta is then found by a bracketing search on the monotone function
eta -> KL(p_eta || p_hat): a secant step in (log eta, log KL) space, kept inside the bracket
once there is one (Illinois-style regula falsi, with bisection as the fallback).

nu > 0 adds an entropy bonus (nu = 1 is the maximum-entropy problem whose unconstrained answer
is the max-ent LQR controller N(K, k, Q_uu^-1)); then eta = 0 is allowed, and is returned when
the unconstrained solution already satisfies the bound. Guided policy search uses a per-step
nu_t = lambda_t together with the cost term -lambda_t log pi(u_t|x_t) (``minigps.gps``).
"""
from dataclasses import dataclass, field

import numpy as np

from . import validate
from .lqr import NotPositiveDefiniteError, backward
from .marginals import _check_pair, kl_divergence, state_factors
from .quadratic import QuadraticCost


def neg_log_prob(controller):
    """-log p(u|x) of a linear-Gaussian controller as a QuadraticCost in z = [x; u].

    -log N(u; K x + k, C) = 1/2 (u - K x - k)^T C^-1 (u - K x - k) + 1/2 log det(2 pi C).
    Returns C: (T, dX+dU, dX+dU), c: (T, dX+dU), c0: (T,).
    """
    T, dU, dX = controller.K.shape
    M = np.concatenate([-controller.K, np.broadcast_to(np.eye(dU), (T, dU, dU))], axis=2)  # u - Kx = M z
    P = controller.inv_C
    PM = P @ M
    C = np.swapaxes(M, 1, 2) @ PM
    c = -np.einsum("tij,ti->tj", PM, controller.k)
    c0 = 0.5 * (np.einsum("ti,tij,tj->t", controller.k, P, controller.k) + controller.logdet_C + dU * np.log(2 * np.pi))
    return QuadraticCost(C, c, c0)


@dataclass
class UpdateInfo:
    """What the dual search did: the final eta and KL, and every pass tried."""

    eta: float
    kl: float
    epsilon: float
    passes: int
    converged: bool
    constraint_active: bool
    trace: list = field(default_factory=list)  # (eta, kl) per backward pass; kl = inf when Q_uu was not PD


def kl_update(prev, dynamics, cost, epsilon, eta=1.0, nu=0.0, tol=0.1, eta_min=1e-8, eta_max=1e16, max_passes=30):
    """Return (new LinearGaussianController, UpdateInfo) with (1 - tol) epsilon <= KL(p || p_prev) <= epsilon.

    prev: the previous controller p_hat (T, dU, dX); dynamics: LinearGaussianDynamics fitted around
    it; cost: QuadraticCost (T, dZ, dZ) - the task cost plus any extra quadratic terms (guided
    policy search adds its policy term here); epsilon: bound on the total KL over the trajectory;
    eta: warm start (pass the previous iteration's eta); nu: entropy weight, a scalar >= 0 or
    (T,) (0 in the paper's trajectory optimization; lambda_t in guided policy search).
    The search aims at epsilon and stops at the first pass in that band, so the bound holds: a pass
    above epsilon by less than tol is not accepted, the search then aims at (1 - tol/2) epsilon (one
    more pass). Only when ``max_passes`` runs out without a pass in the band is the feasible pass
    closest to epsilon returned (converged False), or else the closest one within tol above it.
    """
    _check_pair(prev, dynamics, "prev")
    if not isinstance(cost, QuadraticCost):
        raise TypeError(f"cost must be a QuadraticCost, got {type(cost).__name__}")
    dZ = prev.dX + prev.dU
    if cost.C.shape != (prev.T, dZ, dZ):
        raise ValueError(f"cost must have C of shape {(prev.T, dZ, dZ)} to match prev, got {cost.C.shape}")
    epsilon = validate.positive("epsilon", epsilon)
    if np.ndim(nu):
        nu = validate.array("nu", nu, (prev.T,))
        if np.any(nu < 0):
            raise ValueError("nu must be >= 0 at every step")
    else:
        nu = validate.positive("nu", nu, allow_zero=True)
    tol = validate.positive("tol", tol)
    if tol >= 1:
        raise ValueError(f"tol must be < 1 (a fraction of epsilon), got {tol!r}")
    eta_min, eta_max = validate.positive("eta_min", eta_min), validate.positive("eta_max", eta_max)
    if eta_min > eta_max:
        raise ValueError(f"eta_min must be <= eta_max, got {eta_min:g} > {eta_max:g}")
    max_passes = validate.count("max_passes", max_passes, 1)
    eta = min(max(validate.positive("eta", eta, allow_zero=True), eta_min), eta_max)
    nll = neg_log_prob(prev)
    trace, solutions = [], {}

    def solve(eta):
        try:
            new, _ = backward(dynamics, cost + eta * nll, temperature=eta + nu)
        except NotPositiveDefiniteError as err:
            trace.append((eta, np.inf))
            return np.inf, err.t
        kl = float(kl_divergence(new, prev, dynamics).sum())
        trace.append((eta, kl))
        solutions[eta] = (new, kl)
        return kl, None

    def finish(eta, converged, active=True):
        new, kl = solutions[eta]
        return new, UpdateInfo(eta, kl, epsilon, len(trace), converged, active, trace)

    if np.all(nu > 0):  # the unconstrained solution (eta = 0) may already satisfy the bound
        if solve(0.0)[0] <= epsilon:
            return finish(0.0, True, active=False)
    lo = hi = None  # (log eta, log(KL/epsilon)) where KL is too large / small enough
    last_side, points, aim = None, [], epsilon
    log_eta = np.log(eta)
    while len(trace) < max_passes:
        kl, bad_t = solve(np.exp(log_eta))
        if (1 - tol) * epsilon <= kl <= epsilon:
            return finish(np.exp(log_eta), True)
        if epsilon < kl <= (1 + tol) * epsilon and aim == epsilon:  # just above: aim inside the band now
            aim, d = epsilon * (1 - tol / 2), -np.log(1 - tol / 2)
            points = [(x, g + d) for x, g in points]
            hi = None if hi is None else (hi[0], hi[1] + d)
        g = np.log(kl / aim) if np.isfinite(kl) else np.inf
        side = "lo" if kl > epsilon else "hi"
        if side == last_side:  # Illinois: the end kept twice in a row counts half
            if side == "lo" and hi is not None:
                hi = (hi[0], hi[1] / 2)
            elif side == "hi" and lo is not None and np.isfinite(lo[1]):
                lo = (lo[0], lo[1] / 2)
        if side == "lo":
            lo = (log_eta, g)
        else:
            hi = (log_eta, g)
        last_side = side
        if np.isfinite(g):
            points.append((log_eta, g))
        if hi is None and log_eta >= np.log(eta_max):
            if not points:
                raise ValueError(f"cost is not convex in u: Q_uu is not positive definite (at t={bad_t}) even "
                                 f"at eta = eta_max = {eta_max:g}, where the KL term adds eta C_prev^-1")
            _, _, t0, why = state_factors(prev, dynamics)
            raise ValueError(f"no eta <= eta_max = {eta_max:g} satisfies KL <= epsilon = {epsilon:g}" + (
                f": {why} for prev under these dynamics (their closed loop is unstable), so the KL, an "
                "expectation over p(x_t), is round-off there; the fitted dynamics, not epsilon, are at fault"
                if t0 < prev.T else ""))
        if lo is None and log_eta <= np.log(eta_min):  # constraint inactive even at the smallest eta
            return finish(np.exp(log_eta), True, active=False)
        log_eta = _next_log_eta(lo, hi, points, np.log(eta_min), np.log(eta_max))
    # No convergence within the budget: the feasible solution closest to the bound, else one within tol.
    ok = [e for e, (_, kl) in solutions.items() if kl <= epsilon * (1 + tol)]
    if not ok:
        raise ValueError(f"no pass of max_passes = {max_passes} reached KL <= (1 + tol) epsilon = "
                         f"{(1 + tol) * epsilon:g} (smallest KL {min(k for _, k in trace):.3g}); raise max_passes")
    return finish(max(ok, key=lambda e: (solutions[e][1] <= epsilon, -abs(solutions[e][1] - epsilon))), False)


def _next_log_eta(lo, hi, points, log_min, log_max):
    """The next trial log eta from the bracket ends lo (KL > epsilon) and hi (KL <= epsilon).

    Each end is (log eta, log(KL/epsilon)); ``points`` lists every finite (log eta, log(KL/eps))
    tried. log KL is close to linear in log eta, so a secant step through the last two points is
    accurate: inside a bracket it is taken when it falls strictly inside, otherwise regula falsi on
    the ends (halved Illinois-style by the caller). Before there is a bracket, the secant
    extrapolates (slope -2 with one point: KL ~ 1/eta^2 for large eta), at most a factor 1000 in
    eta per pass; after a non-PD Q_uu, eta is raised tenfold.
    """
    slope = -2.0
    if len(points) >= 2 and points[-2][0] != points[-1][0]:
        s = (points[-1][1] - points[-2][1]) / (points[-1][0] - points[-2][0])
        if s < 0:
            slope = min(s, -0.05)
    if lo is not None and hi is not None:
        (a, ga), (b, gb) = lo, hi
        x = points[-1][0] - points[-1][1] / slope if len(points) >= 2 else np.nan
        if min(a, b) < x < max(a, b):
            return x
        x = 0.5 * (a + b) if not np.isfinite(ga) else a - ga * (b - a) / (gb - ga)
        margin = 0.05 * abs(b - a)
        return x if min(a, b) + margin < x < max(a, b) - margin else 0.5 * (a + b)
    if hi is None and not np.isfinite(lo[1]):
        return min(lo[0] + np.log(10.0), log_max)
    x0, g0 = points[-1]
    step = np.clip(-g0 / slope, -np.log(1e3), np.log(1e3))
    return float(np.clip(x0 + step, log_min, log_max))
