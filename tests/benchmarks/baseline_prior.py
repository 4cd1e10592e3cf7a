"""Frozen copy of minigps's GMM prior as it was before issue 8 (gmm.py and dynamics.py of commit
606e91d, unchanged but for the imports): the baseline that tests/benchmarks/iteration.py times and
scores beside the current code in the same run. Not part of the library; do not edit.
"""
from dataclasses import dataclass, field

import numpy as np

from minigps import validate
from minigps.linear_gaussian import LinearGaussianDynamics

_LOG_2PI = np.log(2.0 * np.pi)


def _count(name, value, minimum):
    """``value`` as an int >= ``minimum`` (bool and non-integral floats are refused)."""
    if isinstance(value, bool) or not float(value).is_integer() or int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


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


def _component_log_pdf(Y, means, chols):
    """log N(y_n | mu_k, L_k L_k^T) for Y: (N, D), means: (K, D), chols: (K, D, D) -> (N, K).

    One triangular inverse per cluster, then the whitened residuals L_k^-1 (y_n - mu_k) of all
    points at once (a matrix product), so the cost is dominated by K (N x D x D) products.
    """
    K, D = means.shape
    L_inv = np.linalg.solve(chols, np.broadcast_to(np.eye(D), chols.shape))
    W = Y @ np.swapaxes(L_inv, 1, 2) - np.einsum("kij,kj->ki", L_inv, means)[:, None, :]
    maha = np.einsum("knd,knd->kn", W, W)
    logdet = 2.0 * np.log(np.diagonal(chols, axis1=1, axis2=2)).sum(axis=1)
    return -0.5 * (maha + logdet[:, None] + D * _LOG_2PI).T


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


def _seed(Y, K, rng):
    """k-means++ seeding: K distinct points chosen with probability ~ squared distance to the
    nearest seed so far, then every point assigned to its nearest seed.

    Returns hard responsibilities (N, K) and each point's squared distance to its seed (N,).
    """
    N = Y.shape[0]
    seeds = [int(rng.integers(N))]
    d2 = ((Y - Y[seeds[0]]) ** 2).sum(axis=1)
    for _ in range(1, K):
        total = d2.sum()
        i = int(rng.choice(N, p=d2 / total)) if total > 0 else int(rng.integers(N))
        seeds.append(i)
        d2 = np.minimum(d2, ((Y - Y[i]) ** 2).sum(axis=1))
    C = Y[seeds]
    dist = (C**2).sum(axis=1) - 2.0 * Y @ C.T
    R = np.zeros((N, K))
    R[np.arange(N), dist.argmin(axis=1)] = 1.0
    return R, d2


def _fast_log_pdf(Y, Y2, mu, S):
    """``_component_log_pdf`` for the normalised data Y: (N, D) of ``fit_gmm``; S: (K, D, D).

    Y2: (D(D+1)/2, N) holds the products y_i y_j (i <= j) of every point, computed once per fit,
    so the Mahalanobis terms y'P_k y - 2 y'P_k mu_k + mu_k'P_k mu_k of all points and clusters
    are one matrix product with the precisions P_k. (Fine for data of unit variance; the
    public functions use whitened residuals, which stay accurate far from the origin.)
    """
    D = Y.shape[1]
    L = np.linalg.cholesky(S)
    L_inv = np.linalg.solve(L, np.broadcast_to(np.eye(D), L.shape))
    P = np.swapaxes(L_inv, 1, 2) @ L_inv
    i, j = np.triu_indices(D)
    Pmu = np.einsum("kij,kj->ki", P, mu)
    maha = (P[:, i, j] * np.where(i == j, 1.0, 2.0)) @ Y2 - 2.0 * Pmu @ Y.T + (Pmu * mu).sum(axis=1)[:, None]
    logdet = 2.0 * np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
    return -0.5 * (maha + logdet[:, None] + D * _LOG_2PI).T


def _m_step(Y, Y2, R, badness, reg):
    """Weights, means and regularised covariances from responsibilities R: (N, K).

    Second moments come from Y2 (see ``_fast_log_pdf``); in the normalised coordinates the
    rounding error of E[yy'] - mu mu' (~1e-15) is far below the ridge ``reg``.
    A cluster owning (almost) no point (sum_n R[n, k] < 1e-8 N) is re-seeded at the points with
    the largest ``badness`` (N,), i.e. those the current model explains worst, with the identity
    covariance (the data's variance, in these coordinates) and one point's worth of weight.
    """
    N, D = Y.shape
    Nk = R.sum(axis=0)
    empty = Nk < 1e-8 * N
    Nk_safe = np.where(empty, 1.0, Nk)
    mu = (R.T @ Y) / Nk_safe[:, None]
    i, j = np.triu_indices(D)
    S = np.empty((len(Nk), D, D))
    S[:, i, j] = S[:, j, i] = (Y2 @ R).T / Nk_safe[:, None]
    S += reg * np.eye(D) - mu[:, :, None] * mu[:, None, :]
    if empty.any():
        worst = np.argsort(badness)[::-1][: empty.sum()]
        mu[empty] = Y[worst]
        S[empty] = (1.0 + reg) * np.eye(D)
        Nk = np.where(empty, 1.0, Nk)
    return Nk / Nk.sum(), mu, S


def fit_gmm(points, n_clusters, rng, max_iter=100, tol=1e-4, reg=1e-6, init=None):
    """Fit a K-component GMM to points: (N, D) by EM. Returns ``(GMM, info)``.

    info: ``iterations`` (EM steps taken), ``log_likelihood`` (mean log p(z_n) per point of
    the initial model and after each step, length iterations + 1), ``converged`` (bool).

    Choices the paper leaves open:

    - Coordinates. EM runs on the data centred and divided by each dimension's standard
      deviation, so no dimension dominates by its units; the result is mapped back.
      A zero-variance dimension gets the standard deviation sqrt(1e-6 mean variance)
      (1 if all variances are 0) instead of 0, so nothing divides by zero.
    - Regularisation. ``reg`` is added to every covariance's diagonal in those coordinates,
      i.e. ``reg`` times each dimension's data variance in the original ones: clusters with fewer
      points than dimensions (usual here: ~100 points per cluster in D = 85) stay positive
      definite whatever the units. (The ridge makes EM monotone only up to O(reg).)
    - Initialisation. ``init=None``: k-means++ seeding with ``rng``, every point assigned to its
      nearest seed, and one M-step. ``init`` a GMM with ``n_clusters`` components: a warm start
      from it (e.g. the previous iteration's prior; the ridge is added to its covariances too),
      which needs only a few steps.
    - Empty clusters are re-seeded at the worst-explained points (see ``_m_step``); K is kept.
    - Convergence: stop when |ll_i - ll_{i-1}| <= tol * max(1, |ll_i'|) for the mean
      log-likelihood per point ll, a test that works whatever the sign of ll; ll' is ll in the
      normalised coordinates (ll plus the sum of log standard deviations), so that the test
      does not depend on the data's units (|ll'| is roughly 1.4 D for unclustered data).
    """
    Z = validate.array("points", points, ndim=2)
    N, D = Z.shape
    if N < 1 or D < 1:
        raise ValueError(f"points must have shape (N, D) with N, D >= 1, got {Z.shape}")
    K = _count("n_clusters", n_clusters, 1)
    if K > N:
        raise ValueError(f"n_clusters ({K}) must not exceed the number of points ({N})")
    validate.rng("rng", rng)
    max_iter = _count("max_iter", max_iter, 0)
    tol = validate.positive("tol", tol, allow_zero=True)
    reg = validate.positive("reg", reg)
    if reg < 1e-10:
        raise ValueError(f"reg must be >= 1e-10 (relative to the data variance), got {reg!r}")

    shift, var = Z.mean(axis=0), Z.var(axis=0)
    floor = 1e-6 * var.mean() if var.mean() > 0 else 1.0
    scale = np.sqrt(np.maximum(var, floor))
    Y = (Z - shift) / scale
    log_jacobian = np.log(scale).sum()
    Yt, Y2, row = np.ascontiguousarray(Y.T), np.empty((D * (D + 1) // 2, N)), 0
    for a in range(D):  # rows in np.triu_indices order: (a, a), (a, a+1), ..., (a, D-1)
        np.multiply(Yt[a], Yt[a:], out=Y2[row : row + D - a])
        row += D - a
    if init is None:
        w, mu, S = _m_step(Y, Y2, *_seed(Y, K, rng), reg)
    elif not isinstance(init, GMM):
        raise TypeError(f"init must be a GMM or None, got {type(init).__name__}")
    elif init.means.shape != (K, D):
        raise ValueError(f"init must have n_clusters={K} components in D={D}, got {init.means.shape}")
    else:
        S = init.covariances / np.outer(scale, scale) + reg * np.eye(D)
        w, mu = init.weights, (init.means - shift) / scale

    trace, converged, steps = [], False, 0
    while True:
        with np.errstate(divide="ignore"):
            lj = _fast_log_pdf(Y, Y2, mu, S) + np.log(w)
        lse = _log_sum_exp(lj)
        ll = lse.mean() - log_jacobian
        converged = bool(trace) and abs(ll - trace[-1]) <= tol * max(1.0, abs(lse.mean()))
        trace.append(ll)
        if converged or steps == max_iter:
            break
        w, mu, S = _m_step(Y, Y2, np.exp(lj - lse[:, None]), -lse, reg)
        steps += 1
    gmm = GMM(w, shift + mu * scale, S * np.outer(scale, scale))
    return gmm, {"iterations": steps, "log_likelihood": np.array(trace), "converged": converged}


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


def _ridge(S, reg):
    """reg * diag(S), each variance floored at 1e-6 of their mean: (..., n, n).

    Data with no spread at all (e.g. a deterministic reset) keeps a negligible ridge (variances
    floored at 1e-12 in the data's units) rather than a unit-dependent one: its Gaussian is a
    point."""
    d = np.diagonal(S, axis1=-2, axis2=-1)
    mean = d.mean(axis=-1, keepdims=True)
    d = np.maximum(d, np.where(mean > 1e-6, 1e-6 * mean, 1e-12))
    return reg * d[..., None] * np.eye(S.shape[-1])


def _niw(mean, cov, N, mu_p, Sigma_p, strength):
    """NIW posterior mean and covariance (module docstring) from N samples' moments."""
    d = mean - mu_p
    mu = (strength * mu_p + N * mean) / (strength + N)
    outer = d[..., :, None] * d[..., None, :]
    return mu, (strength * Sigma_p + N * cov + (N * strength / (N + strength)) * outer) / (N + strength)


def _condition(mu, Sigma, dZ, reg):
    """Condition N(mu (T,D), Sigma (T,D,D)) of (z, y) on z = first dZ entries -> F, f, noise."""
    Szz = Sigma[:, :dZ, :dZ]
    Szz = Szz + _ridge(Szz, reg)
    F = np.swapaxes(np.linalg.solve(Szz, Sigma[:, :dZ, dZ:]), 1, 2)  # Sigma_yz Sigma_zz^-1
    f = mu[:, dZ:] - np.einsum("tij,tj->ti", F, mu[:, :dZ])
    M = np.concatenate([-F, np.broadcast_to(np.eye(F.shape[1]), F.shape[:2] + (F.shape[1],))], axis=2)
    noise = M @ Sigma @ np.swapaxes(M, 1, 2)  # Cov[x_{t+1} - F_t z_t]: PSD, bias O(reg^2)
    return F, f, 0.5 * (noise + np.swapaxes(noise, 1, 2))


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
        dX, dU = _count("dX", self.dX, 1), _count("dU", self.dU, 1)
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
              reg=1e-3, max_iter=50, tol=1e-3):
    """Fit the GMM prior to the points of trajectories X: (N, T, dX), U: (N, T, dU).

    Pass the last ~20 trajectories (several iterations stacked along N, as in the paper's
    "current iteration and several prior iterations"). The number of clusters is
    K = min(max_clusters, N (T-1) // min_points_per_cluster), at least 1 (the authors' 20 and
    40). ``init``, a previous DynamicsPrior (or GMM), warm-starts EM when it has the same K;
    otherwise (while the history is still growing) EM starts cold with k-means++ seeding.
    The remaining arguments go to ``gmm.fit_gmm``; its tolerance here is looser than
    ``fit_gmm``'s default (1e-3 against 1e-4, and at most 50 EM steps): a prior needs the clusters,
    not the last 0.1 nats per point, and in D = 85 EM creeps on for 40+ steps (the benchmark).
    The covariance ridge is larger too (reg = 1e-3 of each dimension's variance, against 1e-6):
    clusters of ~60 points in D = 37 (the 2D arm) otherwise fit directions that are noise, and
    the conditioned dynamics came out with spectral radius ~2 where the arm's is ~1, so the
    model's marginals under the learned controller exploded (measured in the 2D worlds: with
    1e-6, 3 of 8 learning runs failed; with 1e-3, 0 of 8).
    """
    X, U = _samples(X, U)
    N, T, dX = X.shape
    P = _points(X, U).reshape(N * (T - 1), -1)
    K = max(1, min(_count("max_clusters", max_clusters, 1),
                   len(P) // _count("min_points_per_cluster", min_points_per_cluster, 1)))
    init = init.gmm if isinstance(init, DynamicsPrior) else init
    if init is not None and not isinstance(init, GMM):
        raise TypeError(f"init must be a DynamicsPrior, a GMM or None, got {type(init).__name__}")
    if init is not None and init.D != P.shape[1]:
        raise ValueError(f"init must have dimension {P.shape[1]}, got {init.D}")
    gmm, info = fit_gmm(P, K, rng, max_iter=max_iter, tol=tol, reg=reg,
                        init=init if init is not None and init.K == K else None)
    x0_mean, x0_cov = initial_state(X[:, 0], reg=reg)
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


def initial_state(X0, prior=None, reg=1e-6):
    """Initial-state distribution N(mu0, Sigma0) from initial states X0: (N, dX).

    Without a prior: the sample mean and ML covariance. With one: the NIW posterior of the
    module docstring, with the prior data's initial-state moments (prior.x0_mean, x0_cov) and
    strength s, normalised by N + s, so Sigma0 stays a covariance of the right size (the authors
    add the prior without dividing, inflating it). Either way reg times the diagonal (floored,
    see ``_condition``) is added, so Sigma0 is positive definite even for N = 1 or a
    deterministic reset. Returns mu0: (dX,), Sigma0: (dX, dX).
    """
    X0 = validate.array("X0", X0, ndim=2)
    if X0.shape[0] < 1:
        raise ValueError(f"X0 must have shape (N, dX) with N >= 1, got {X0.shape}")
    reg = validate.positive("reg", reg)
    mean, cov = _moments(X0)
    if prior is not None:
        if not isinstance(prior, DynamicsPrior):
            raise TypeError(f"prior must be a DynamicsPrior or None, got {type(prior).__name__}")
        if X0.shape[1] != prior.dX:
            raise ValueError(f"X0 must have dX={prior.dX} columns like the prior, got {X0.shape[1]}")
        mean, cov = _niw(mean, cov, X0.shape[0], prior.x0_mean, prior.x0_cov, prior.strength)
    return mean, cov + _ridge(cov, reg)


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
    mean, cov = _moments(_points(X, U))
    if prior is not None:
        mean, cov = _niw(mean, cov, N, *step_prior(prior, X, U), prior.strength)
    F, f, noise = _condition(mean, cov, dX + U.shape[2], reg)
    return LinearGaussianDynamics(F, f, noise, *initial_state(X[:, 0], prior, reg))
