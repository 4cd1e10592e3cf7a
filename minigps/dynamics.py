"""Fitting time-varying linear-Gaussian dynamics to samples, with a GMM prior (Section IV-B).

At each step t the N samples give points P_t = (x_t, u_t, x_{t+1}) of dimension D = 2dX + dU.
Fitting a Gaussian to them and conditioning on (x_t, u_t) gives the dynamics

    p(x_{t+1} | x_t, u_t) = N(F_t [x_t; u_t] + f_t, noise_t)

(plain conditioning of the empirical Gaussian is least-squares regression). With fewer
samples than state dimensions that Gaussian is degenerate, so the paper fits a GMM to the
points of recent trajectories (all steps, several iterations) and, per step, turns the
clusters the step's points belong to into a normal-inverse-Wishart (NIW) prior:

    w_t = average over the N samples of the cluster responsibilities of P_t,
    mu_p = sum_k w_tk mu_k,
    Sigma_p = sum_k w_tk (Sigma_k + (mu_k - mu_p)(mu_k - mu_p)^T)     (moment matching).

With prior strength s (used as both the mean's pseudo-count m and the covariance's n0), the
step's sample mean z_bar and ML covariance S (scatter / N), the posterior is

    mu = (s mu_p + N z_bar) / (s + N),
    Sigma = (s Sigma_p + N S + (N s / (N + s)) (z_bar - mu_p)(z_bar - mu_p)^T) / (N + s),

i.e. the NIW posterior scale matrix with Phi = s Sigma_p, divided by N + n0. Choices the paper
leaves open:

- Normalisation by N + n0 (not by the inverse-Wishart mode's n0 + N + D + 1 or mean's
  n0 + N - D - 1): Sigma is a weighted average of the prior covariance (as s pseudo-samples)
  and the data's, so it is positive definite for any N >= 1 (the prior term is) and is not
  shrunk (mode) or undefined (mean, N < D + 1 - n0) when N is smaller than D. Then the
  conditional F_t follows the data in directions the samples span and the prior elsewhere.
- Strength s = 1 by default (the authors' value, see the notes on their code): the prior is
  worth one sample, so the N samples' own spread gets weight N against 1, and the prior fills
  the directions N samples cannot span (rank <= N - 1 < dX + dU). On the test systems
  (dX = 10, N = 5) s from 0.1 to 20 gave about the same error, all ~8x below regression.
- Conditioning adds reg times the diagonal of the (x, u) block (each variance floored at 1e-6
  of that dimension's variance over all steps) to that block, so unvisited or constant
  dimensions (e.g. a deterministic x_0) get F columns of ~0 instead of a singular solve; every
  ridge is relative to its own dimension's scale, so the fit does not depend on the units
  (states in millimetres give the same F, up to rounding and the change of units). noise_t is the
  covariance of the residual x_{t+1} - F_t z_t under the fitted Gaussian (the Schur complement
  when reg = 0): positive semi-definite by construction, and biased only by O(reg^2), whereas
  the Schur complement of the ridged block would be inflated by ~reg Var[x_{t+1}].
- Covariances are ML (divided by N), not unbiased: N - 1 fails at N = 1 and the regression's
  N - dX - dU - 1 is negative exactly in the regime of interest.
"""
from dataclasses import dataclass, field

import numpy as np

from . import validate
from .gmm import GMM, _variances, fit_gmm, responsibilities
from .linear_gaussian import LinearGaussianDynamics


def _samples(X, U):
    """Check X: (N, T, dX), U: (N, T, dU) with N >= 1, T >= 2."""
    X = validate.array("X", X, ndim=3)
    N, T, dX = X.shape
    if N < 1 or T < 2 or dX < 1:
        raise ValueError(f"X must have shape (N, T, dX) with N >= 1, T >= 2, dX >= 1, got {X.shape}")
    U = validate.array("U", U, (N, T, None))
    if U.shape[2] < 1:
        raise ValueError(f"U must have shape (N, T, dU) with dU >= 1, got {U.shape}")
    return X, U


def _points(X, U):
    """Points (x_t, u_t, x_{t+1}) for t = 0..T-2: (N, T-1, 2dX + dU). U[:, T-1] is unused."""
    return np.concatenate([X[:, :-1], U[:, :-1], X[:, 1:]], axis=2)


def _moments(P):
    """Mean (..., D) and ML covariance (..., D, D) over the first axis of P: (N, ..., D)."""
    mean = P.mean(axis=0)
    C = np.moveaxis(P - mean, 0, -1)  # (..., D, N)
    return mean, C @ np.swapaxes(C, -1, -2) / P.shape[0]


def _ridge(S, reg, variances):
    """reg * diag(S): (..., n, n), each variance floored at 1e-6 of its dimension's ``variances``
    (n,) over all the data (``gmm._variances``): a dimension with no spread at one step (e.g. a
    deterministic reset) keeps a ridge in its own units, so the fit does not depend on them."""
    d = np.maximum(np.diagonal(S, axis1=-2, axis2=-1), 1e-6 * variances)
    return reg * d[..., None] * np.eye(S.shape[-1])


def _niw(mean, cov, N, mu_p, Sigma_p, strength):
    """NIW posterior mean and covariance (module docstring) from N samples' moments."""
    d = mean - mu_p
    mu = (strength * mu_p + N * mean) / (strength + N)
    outer = d[..., :, None] * d[..., None, :]
    return mu, (strength * Sigma_p + N * cov + (N * strength / (N + strength)) * outer) / (N + strength)


def _condition(mu, Sigma, dZ, reg, variances):
    """Condition N(mu (T,D), Sigma (T,D,D)) of (z, y) on z = first dZ entries -> F, f, noise."""
    Szz = Sigma[:, :dZ, :dZ]
    Szz = Szz + _ridge(Szz, reg, variances[:dZ])
    F = np.swapaxes(np.linalg.solve(Szz, Sigma[:, :dZ, dZ:]), 1, 2)  # Sigma_yz Sigma_zz^-1
    f = mu[:, dZ:] - np.einsum("tij,tj->ti", F, mu[:, :dZ])
    M = np.concatenate([-F, np.broadcast_to(np.eye(F.shape[1]), F.shape[:2] + (F.shape[1],))], axis=2)
    noise = M @ Sigma @ np.swapaxes(M, 1, 2)  # Cov[x_{t+1} - F_t z_t]: PSD, bias O(reg^2)
    noise = 0.5 * (noise + np.swapaxes(noise, 1, 2))
    try:
        np.linalg.cholesky(noise)  # positive definite: the usual case with a prior
    except np.linalg.LinAlgError:
        # Sigma is PSD (a sum of PSD terms), so M Sigma M' is too: an eigenvalue below 0 is rounding
        # (of the order of 1e-16 |M|^2 |Sigma|, which may exceed the residual's own size when the
        # samples are fitted exactly, N <= dX + dU): set it to 0.
        lam, V = np.linalg.eigh(noise)
        noise = (V * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(V, 1, 2)
    return F, f, noise


@dataclass(frozen=True, eq=False)
class DynamicsPrior:
    """The GMM prior of Section IV-B over points (x_t, u_t, x_{t+1}).

    gmm: a GMM in D = 2 dX + dU; x0_mean: (dX,), x0_cov: (dX, dX) moments of the prior data's
    initial states (the prior for ``initial_state``); strength: the NIW pseudo-count s = m = n0;
    info: the EM record of ``fit_prior`` (iterations, log-likelihood trace).
    """

    gmm: GMM
    dX: int
    dU: int
    x0_mean: np.ndarray
    x0_cov: np.ndarray
    strength: float = 1.0
    info: dict = field(default=None, repr=False)

    def __post_init__(self):
        if not isinstance(self.gmm, GMM):
            raise TypeError(f"gmm must be a GMM, got {type(self.gmm).__name__}")
        dX, dU = validate.count("dX", self.dX, 1), validate.count("dU", self.dU, 1)
        if self.gmm.D != 2 * dX + dU:
            raise ValueError(f"gmm must have dimension 2 dX + dU = {2 * dX + dU}, got {self.gmm.D}")
        object.__setattr__(self, "dX", dX)
        object.__setattr__(self, "dU", dU)
        object.__setattr__(self, "x0_mean", validate.array("x0_mean", self.x0_mean, (dX,)))
        x0_cov = validate.array("x0_cov", self.x0_cov, (dX, dX))
        validate.cholesky("x0_cov", x0_cov)
        object.__setattr__(self, "x0_cov", x0_cov)
        object.__setattr__(self, "strength", validate.positive("strength", self.strength))


def fit_prior(X, U, rng, max_clusters=20, min_points_per_cluster=40, init=None, strength=1.0,
              reg=1e-3, max_iter=3, tol=1e-3, kmeans_iter=0, warm_iter=1):
    """Fit the GMM prior to the points of trajectories X: (N, T, dX), U: (N, T, dU).

    Pass the last ~20 trajectories (several iterations stacked along N, as in the paper's
    "current iteration and several prior iterations"). The number of clusters is
    K = min(max_clusters, N (T-1) // min_points_per_cluster), at least 1 (the authors' 20 and
    40). ``init``, a previous DynamicsPrior (or GMM), warm-starts EM when it has the same K;
    otherwise (while the history is still growing) EM starts cold with k-means++ seeding.
    The remaining arguments go to ``gmm.fit_gmm``. EM is short here: a cold start (k-means++
    seeds) runs at most ``max_iter`` = 3 EM steps; a warm start (from the previous iteration's
    GMM, fitted to 15 of the window's 20 trajectories) runs ``warm_iter`` = 1 step, so that EM
    goes on across iterations, one step each on the sliding window. An EM step costs ~25 ms at
    D = 85 with 2,000 points on one core. A prior needs the clusters, not the likelihood's last
    nats: on the benchmark (tests/benchmarks/iteration.py: 8 systems with 6 modes each, recorded
    2D peg rollouts) the held-out one-step prediction error was 14.64 and 0.2955 this way,
    against 14.71 and 0.2952 with EM run to a tolerance of 1e-3 (6-17 steps, the previous
    default). Refining the seeds by k-means (``kmeans_iter`` = 10) scored better there (13.99,
    0.281) but, in D = 45 with ~60 points per cluster, made one 2D ring run's clusters fit
    noise (conditioned dynamics with spectral radius 2.4 where the arm's is ~1), so it is off.
    The covariance ridge is larger than ``fit_gmm``'s (reg = 1e-3 of each dimension's variance, not 1e-6):
    clusters of ~60 points in D = 37 (the 2D arm) otherwise fit directions that are noise, and
    the conditioned dynamics came out with spectral radius ~2 where the arm's is ~1, so the
    model's marginals under the learned controller exploded (measured in the 2D worlds: with
    1e-6, 3 of 8 learning runs failed; with 1e-3, 0 of 8).
    """
    X, U = _samples(X, U)
    N, T, dX = X.shape
    P = _points(X, U).reshape(N * (T - 1), -1)
    K = max(1, min(validate.count("max_clusters", max_clusters, 1),
                   len(P) // validate.count("min_points_per_cluster", min_points_per_cluster, 1)))
    init = init.gmm if isinstance(init, DynamicsPrior) else init
    if init is not None and not isinstance(init, GMM):
        raise TypeError(f"init must be a DynamicsPrior, a GMM or None, got {type(init).__name__}")
    if init is not None and init.D != P.shape[1]:
        raise ValueError(f"init must have dimension {P.shape[1]}, got {init.D}")
    warm, warm_iter = init is not None and init.K == K, validate.count("warm_iter", warm_iter, 1)
    gmm, info = fit_gmm(P, K, rng, max_iter=warm_iter if warm else max_iter, tol=tol, reg=reg,
                        kmeans_iter=kmeans_iter, init=init if warm else None)
    x0_mean, x0_cov = initial_state(X[:, 0], reg=reg, variances=_variances(X.reshape(-1, dX)))
    return DynamicsPrior(gmm, dX, U.shape[2], x0_mean, x0_cov, strength, info)


def step_prior(prior, X, U):
    """Per-step prior moments from the clusters the samples' points belong to.

    X: (N, T, dX), U: (N, T, dU) -> mu_p: (T-1, D), Sigma_p: (T-1, D, D), D = 2 dX + dU:
    the moment-matched mixture of the clusters, weighted by the average responsibilities of
    the N points at each step.
    """
    X, U = _check_prior(prior, *_samples(X, U))
    P = _points(X, U)
    g = prior.gmm
    w = responsibilities(g, P.reshape(-1, g.D)).reshape(*P.shape[:2], g.K).mean(axis=0)  # (T-1, K)
    mu = w @ g.means
    dm = g.means[None] - mu[:, None]  # (T-1, K, D)
    Sigma = np.tensordot(w, g.covariances, axes=(1, 0)) + np.swapaxes(dm * w[..., None], 1, 2) @ dm
    return mu, Sigma


def _check_prior(prior, X, U):
    if not isinstance(prior, DynamicsPrior):
        raise TypeError(f"prior must be a DynamicsPrior or None, got {type(prior).__name__}")
    if (X.shape[2], U.shape[2]) != (prior.dX, prior.dU):
        raise ValueError(f"X, U must have dX={prior.dX}, dU={prior.dU} like the prior, got {X.shape[2]}, {U.shape[2]}")
    return X, U


def initial_state(X0, prior=None, reg=1e-6, variances=None):
    """Initial-state distribution N(mu0, Sigma0) from initial states X0: (N, dX).

    Without a prior: the sample mean and ML covariance. With one: the NIW posterior of the
    module docstring, with the prior data's initial-state moments (prior.x0_mean, x0_cov) and
    strength s, normalised by N + s, so Sigma0 stays a covariance of the right size (the authors
    add the prior without dividing, inflating it). Either way reg times the diagonal is added,
    each variance floored at 1e-6 of that dimension's ``variances`` (dX,) (default: over X0;
    ``fit_dynamics`` passes those over all steps), so Sigma0 is positive definite even for N = 1
    or a deterministic reset. Returns mu0: (dX,), Sigma0: (dX, dX).
    """
    X0 = validate.array("X0", X0, ndim=2)
    if X0.shape[0] < 1:
        raise ValueError(f"X0 must have shape (N, dX) with N >= 1, got {X0.shape}")
    reg = validate.positive("reg", reg)
    variances = _variances(X0) if variances is None else validate.array("variances", variances, (X0.shape[1],))
    mean, cov = _moments(X0)
    if prior is not None:
        if not isinstance(prior, DynamicsPrior):
            raise TypeError(f"prior must be a DynamicsPrior or None, got {type(prior).__name__}")
        if X0.shape[1] != prior.dX:
            raise ValueError(f"X0 must have dX={prior.dX} columns like the prior, got {X0.shape[1]}")
        mean, cov = _niw(mean, cov, X0.shape[0], prior.x0_mean, prior.x0_cov, prior.strength)
    return mean, cov + _ridge(cov, reg, variances)


def fit_linear_gaussian(X, U, reg=1e-6):
    """Per-step least-squares dynamics (no prior): regress x_{t+1} on [x_t; u_t; 1].

    X: (N, T, dX), U: (N, T, dU) -> LinearGaussianDynamics with F: (T-1, dX, dX+dU), f, noise
    (the residual covariance) for t = 0..T-2 and the initial state from X[:, 0]. Computed as
    the conditional of the empirical Gaussian of (x_t, u_t, x_{t+1}) with the ridge of
    ``_condition``, so it is defined (minimum-norm-like) for N < dX + dU.
    """
    return fit_dynamics(X, U, None, reg)


def fit_dynamics(X, U, prior=None, reg=1e-6):
    """Fit the dynamics of samples X: (N, T, dX), U: (N, T, dU) (Section IV-B).

    prior=None: plain per-step regression. prior a ``DynamicsPrior`` (``fit_prior``): the
    per-step NIW posterior of the module docstring, then conditioning on (x_t, u_t).
    Returns ``LinearGaussianDynamics`` (F: (T-1, dX, dX+dU), f: (T-1, dX), noise: (T-1, dX, dX),
    mu0, Sigma0 from ``initial_state`` with the same prior).
    """
    X, U = _samples(X, U)
    reg = validate.positive("reg", reg)
    N, _, dX = X.shape
    P = _points(X, U)
    variances = _variances(P.reshape(-1, P.shape[2]))
    mean, cov = _moments(P)
    if prior is not None:
        mean, cov = _niw(mean, cov, N, *step_prior(prior, X, U), prior.strength)
    F, f, noise = _condition(mean, cov, dX + U.shape[2], reg, variances)
    return LinearGaussianDynamics(F, f, noise, *initial_state(X[:, 0], prior, reg, variances[:dX]))
