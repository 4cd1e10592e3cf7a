"""Gaussian mixture models fitted by expectation-maximisation: the prior of Section IV-B.

The paper builds, at every iteration, a GMM over points (x_t, u_t, x_{t+1}) of recent
trajectories; each cluster's conditional is a linear-Gaussian dynamics model and its marginal
over (x_t, u_t) the region where that model holds (module ``dynamics`` turns it into a prior).
This module is the generic part: a ``GMM`` value type, densities, and ``fit_gmm``.

The paper does not say how EM is run. The choices made here (all in ``fit_gmm``'s docstring):
k-means++ seeding refined by k-means, or a warm start, covariances regularised relative to each
dimension's data variance, empty clusters re-seeded, and a convergence test on the mean
log-likelihood per point that also works when that log-likelihood is negative.
"""
from dataclasses import dataclass

import numpy as np

from . import validate

_LOG_2PI = np.log(2.0 * np.pi)


@dataclass(frozen=True, eq=False)
class GMM:
    """p(z) = sum_k weights[k] N(z | means[k], covariances[k]).

    weights: (K,) non-negative, summing to 1; means: (K, D); covariances: (K, D, D) symmetric
    positive definite. ``chol`` (K, D, D) holds their lower Cholesky factors.
    """

    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray

    def __post_init__(self):
        means = validate.array("means", self.means, ndim=2)
        K, D = means.shape
        if K < 1 or D < 1:
            raise ValueError(f"means must have shape (K, D) with K, D >= 1, got {means.shape}")
        w = validate.array("weights", self.weights, (K,))
        if np.any(w < 0) or abs(w.sum() - 1.0) > 1e-6:
            raise ValueError(f"weights must be non-negative and sum to 1, got sum {w.sum():.6g}")
        covs = validate.array("covariances", self.covariances, (K, D, D))
        object.__setattr__(self, "chol", validate.cholesky("covariances", covs))
        object.__setattr__(self, "weights", w / w.sum())
        object.__setattr__(self, "means", means)
        object.__setattr__(self, "covariances", 0.5 * (covs + np.swapaxes(covs, 1, 2)))

    @property
    def K(self):
        return self.means.shape[0]

    @property
    def D(self):
        return self.means.shape[1]


def _variances(Z):
    """Each column's variance over the rows of Z: (n, D) -> (D,), for scaling and ridges.

    A column that is constant up to rounding (variance <= 1e-20 of its mean square) gets 1e-20
    of its mean square instead, and one that is exactly zero gets 1: so every column is scaled by
    its own spread, never by another's (whose units may differ), and nothing divides by zero."""
    var, square = Z.var(axis=0), (Z**2).mean(axis=0)
    return np.where(var > 1e-20 * square, var, np.where(square > 0, 1e-20 * square, 1.0))


def _component_log_pdf(Y, means, chols):
    """log N(y_n | mu_k, L_k L_k^T) for Y: (N, D), means: (K, D), chols: (K, D, D) -> (N, K).

    One triangular inverse per cluster, then one matrix product per cluster for the whitened
    residuals L_k^-1 (y_n - mu_k) of all points: [y_n, 1] times [L_k^-T; -(L_k^-1 mu_k)^T],
    whose squared norms are the Mahalanobis distances. Cost: K (N x (D+1) x D) products, at the
    matmul's rate (the benchmark prints it).
    """
    K, D = means.shape
    L_inv = np.linalg.solve(chols, np.broadcast_to(np.eye(D), chols.shape))
    A = np.concatenate([np.swapaxes(L_inv, 1, 2), -np.einsum("kij,kj->ki", L_inv, means)[:, None, :]], axis=1)
    Y1 = np.concatenate([Y, np.ones((Y.shape[0], 1))], axis=1)
    maha = np.empty((Y.shape[0], K))
    for k in range(K):
        W = Y1 @ A[k]
        maha[:, k] = np.einsum("nd,nd->n", W, W)
    logdet = 2.0 * np.log(np.diagonal(chols, axis1=1, axis2=2)).sum(axis=1)
    return -0.5 * (maha + logdet + D * _LOG_2PI)


def _log_sum_exp(a):
    """log sum_k exp(a[n, k]) -> (N,), stable for large |a|."""
    top = a.max(axis=1, keepdims=True)
    top = np.where(np.isfinite(top), top, 0.0)
    return top[:, 0] + np.log(np.exp(a - top).sum(axis=1))


def _log_joint(gmm, points):
    """log w_k + log N(z_n | mu_k, Sigma_k): (N, K), checking ``points``."""
    if not isinstance(gmm, GMM):
        raise TypeError(f"gmm must be a GMM, got {type(gmm).__name__}")
    Z = validate.array("points", points, (None, gmm.D))
    with np.errstate(divide="ignore"):
        return _component_log_pdf(Z, gmm.means, gmm.chol) + np.log(gmm.weights)


def log_gaussian(points, mean, cov):
    """log N(z_n | mean, cov) for points: (N, D), mean: (D,), cov: (D, D) SPD -> (N,)."""
    mean = validate.array("mean", mean, ndim=1)
    Z = validate.array("points", points, (None, mean.shape[0]))
    cov = validate.array("cov", cov, (mean.shape[0], mean.shape[0]))
    return _component_log_pdf(Z, mean[None], validate.cholesky("cov", cov)[None])[:, 0]


def log_density(gmm, points):
    """log p(z_n) under the mixture, points: (N, D) -> (N,) (log-sum-exp over clusters)."""
    return _log_sum_exp(_log_joint(gmm, points))


log_likelihood = log_density  # the same thing, under the name EM texts use


def responsibilities(gmm, points):
    """Posterior cluster probabilities p(k | z_n), points: (N, D) -> (N, K), rows sum to 1."""
    lj = _log_joint(gmm, points)
    return np.exp(lj - _log_sum_exp(lj)[:, None])


def _seed(Y, K, rng, kmeans_iter=0):
    """k-means++ seeding: K distinct points chosen with probability ~ squared distance to the
    nearest seed so far, then ``kmeans_iter`` rounds of k-means (Lloyd's algorithm: every point to
    its nearest centre, every centre to the mean of its points; stops early once no point moves).

    Returns hard responsibilities (N, K) and each point's squared distance to its centre (N,).
    """
    N = Y.shape[0]
    seeds = [int(rng.integers(N))]
    d2 = ((Y - Y[seeds[0]]) ** 2).sum(axis=1)
    for _ in range(1, K):
        total = d2.sum()
        i = int(rng.choice(N, p=d2 / total)) if total > 0 else int(rng.integers(N))
        seeds.append(i)
        d2 = np.minimum(d2, ((Y - Y[i]) ** 2).sum(axis=1))
    C, label = Y[seeds], None
    for i in range(kmeans_iter + 1):
        dist = (C**2).sum(axis=1) - 2.0 * Y @ C.T  # squared distance to each centre, minus |y|^2
        new = dist.argmin(axis=1)
        if label is not None and np.array_equal(new, label):
            break
        label = new
        R = np.zeros((N, K))
        R[np.arange(N), label] = 1.0
        if i < kmeans_iter:  # a centre that lost all its points stays where it is
            n = R.sum(axis=0)
            C = np.where(n[:, None] > 0, R.T @ Y / np.maximum(n, 1.0)[:, None], C)
    return R, ((Y - C[label]) ** 2).sum(axis=1)


def _m_step(Y, R, badness, reg):
    """Weights, means and regularised covariances from responsibilities R: (N, K).

    Each covariance is the weighted scatter of the points around the cluster's mean, summed only
    over the points with R[n, k] > 1e-12 max_n R[n, k]: in D = 85 almost every point belongs to
    one or two clusters, so this is ~10x less work than all N points for every cluster, and what
    it leaves out weighs less than 1e-12 N of the cluster's max_n R[n, k] <= N_k.
    A cluster owning (almost) no point (sum_n R[n, k] < 1e-8 N) is re-seeded at the points with
    the largest ``badness`` (N,), i.e. those the current model explains worst, with the identity
    covariance (the data's variance, in these coordinates) and one point's worth of weight.
    """
    N, D = Y.shape
    Nk = R.sum(axis=0)
    empty = Nk < 1e-8 * N
    Nk_safe = np.where(empty, 1.0, Nk)
    mu = (R.T @ Y) / Nk_safe[:, None]
    S = np.empty((len(Nk), D, D))
    for k in range(len(Nk)):
        near = R[:, k] > 1e-12 * R[:, k].max()
        d = Y[near] - mu[k]
        S[k] = (d * R[near, k, None]).T @ d / Nk_safe[k] + reg * np.eye(D)
    if empty.any():
        worst = np.argsort(badness)[::-1][: empty.sum()]
        mu[empty] = Y[worst]
        S[empty] = (1.0 + reg) * np.eye(D)
        Nk = np.where(empty, 1.0, Nk)
    return Nk / Nk.sum(), mu, S


def fit_gmm(points, n_clusters, rng, max_iter=100, tol=1e-4, reg=1e-6, init=None, kmeans_iter=0):
    """Fit a K-component GMM to points: (N, D) by EM. Returns ``(GMM, info)``.

    info: ``iterations`` (EM steps taken), ``log_likelihood`` (mean log p(z_n) per point of the
    model before each step, the initial one first: length ``iterations``, or 1 for max_iter = 0),
    ``converged`` (bool). The returned model is the last M-step's, one step past the last entry
    (EM never lowers the likelihood, up to the ridge): evaluating it would cost a whole E-step,
    as much as the step itself, which the prior of ``dynamics`` does not need (max_iter = 0
    returns the initial model and its log-likelihood).

    Choices the paper leaves open:

    - Coordinates. EM runs on the data centred and divided by each dimension's standard
      deviation, so no dimension dominates by its units; the result is mapped back, and the
      same points in other units (a column in millimetres) give the same fit up to rounding.
      A constant dimension gets a tiny standard deviation instead of 0 (``_variances``).
    - Regularisation. ``reg`` is added to every covariance's diagonal in those coordinates,
      i.e. ``reg`` times each dimension's data variance in the original ones: clusters with fewer
      points than dimensions (usual here: ~100 points per cluster in D = 85) stay positive
      definite whatever the units. (The ridge makes EM monotone only up to O(reg).)
    - Initialisation. ``init=None``: k-means++ seeding with ``rng``, every point assigned to its
      nearest seed, ``kmeans_iter`` rounds of k-means (each ~100x less arithmetic than an EM
      step in D = 85, and they do much of its work), and one M-step. ``init`` a GMM with
      ``n_clusters`` components: a warm start from it (e.g. the previous iteration's prior; the
      ridge is added to its covariances too), which needs only a few steps.
    - Empty clusters are re-seeded at the worst-explained points (see ``_m_step``); K is kept.
    - Convergence: stop (after the M-step at hand) when |ll_i - ll_{i-1}| <= tol * max(1, |ll_i'|)
      for the mean log-likelihood per point ll, a test that works whatever the sign of ll; ll' is
      ll in the normalised coordinates (ll plus the sum of log standard deviations), so that the
      test does not depend on the data's units (|ll'| is roughly 1.4 D for unclustered data).
    """
    Z = validate.array("points", points, ndim=2)
    N, D = Z.shape
    if N < 1 or D < 1:
        raise ValueError(f"points must have shape (N, D) with N, D >= 1, got {Z.shape}")
    K = validate.count("n_clusters", n_clusters, 1)
    if K > N:
        raise ValueError(f"n_clusters ({K}) must not exceed the number of points ({N})")
    validate.rng("rng", rng)
    max_iter = validate.count("max_iter", max_iter, 0)
    kmeans_iter = validate.count("kmeans_iter", kmeans_iter, 0)
    tol = validate.positive("tol", tol, allow_zero=True)
    reg = validate.positive("reg", reg)
    if reg < 1e-10:
        raise ValueError(f"reg must be >= 1e-10 (relative to the data variance), got {reg!r}")

    shift, scale = Z.mean(axis=0), np.sqrt(_variances(Z))
    Y = (Z - shift) / scale
    log_jacobian = np.log(scale).sum()
    if init is None:
        w, mu, S = _m_step(Y, *_seed(Y, K, rng, kmeans_iter), reg)
    elif not isinstance(init, GMM):
        raise TypeError(f"init must be a GMM or None, got {type(init).__name__}")
    elif init.means.shape != (K, D):
        raise ValueError(f"init must have n_clusters={K} components in D={D}, got {init.means.shape}")
    else:
        S = init.covariances / np.outer(scale, scale) + reg * np.eye(D)
        w, mu = init.weights, (init.means - shift) / scale

    trace, converged, steps = [], False, 0
    while True:  # E-step (and the log-likelihood of the current model), then M-step
        with np.errstate(divide="ignore"):
            lj = _component_log_pdf(Y, mu, np.linalg.cholesky(S)) + np.log(w)
        lse = _log_sum_exp(lj)
        ll = lse.mean() - log_jacobian
        converged = bool(trace) and abs(ll - trace[-1]) <= tol * max(1.0, abs(lse.mean()))
        trace.append(ll)
        if steps == max_iter:
            break
        w, mu, S = _m_step(Y, np.exp(lj - lse[:, None]), -lse, reg)
        steps += 1
        if converged or steps == max_iter:
            break
    gmm = GMM(w, shift + mu * scale, S * np.outer(scale, scale))
    return gmm, {"iterations": steps, "log_likelihood": np.array(trace), "converged": converged}
