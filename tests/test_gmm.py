import itertools

import numpy as np
import pytest
from scipy.special import logsumexp
from scipy.stats import multivariate_normal

from minigps.gmm import GMM, fit_gmm, log_density, log_gaussian, log_likelihood, responsibilities

WEIGHTS = np.array([0.5, 0.3, 0.2])
MEANS = np.array([[0.0, 0.0, 0.0], [6.0, 0.0, 2.0], [0.0, 7.0, -3.0]])
COVS = np.array([np.diag([1.0, 0.5, 2.0]),
                 [[1.0, 0.6, 0.0], [0.6, 1.0, 0.3], [0.0, 0.3, 0.8]],
                 0.3 * np.eye(3)])


def sample(rng, n, weights=WEIGHTS, means=MEANS, covs=COVS):
    labels = rng.choice(len(weights), size=n, p=weights)
    L = np.linalg.cholesky(covs)
    return means[labels] + np.einsum("nij,nj->ni", L[labels], rng.standard_normal((n, means.shape[1])))


def random_spd(rng, d):
    A = rng.standard_normal((d, d))
    return A @ A.T / d + 0.1 * np.eye(d)


def match(gmm, means):
    """The permutation of gmm's clusters closest to the given means."""
    return min(itertools.permutations(range(len(means))),
               key=lambda p: np.linalg.norm(gmm.means[list(p)] - means))


def test_em_recovers_a_known_mixture():
    rng = np.random.default_rng(0)
    gmm, info = fit_gmm(sample(rng, 3000), 3, rng)
    p = list(match(gmm, MEANS))
    assert info["converged"]
    np.testing.assert_allclose(gmm.means[p], MEANS, atol=0.12)
    np.testing.assert_allclose(gmm.weights[p], WEIGHTS, atol=0.03)
    np.testing.assert_allclose(gmm.covariances[p], COVS, atol=0.15)


def test_log_likelihood_never_decreases():
    rng = np.random.default_rng(1)
    # overlapping clusters: EM takes many steps, each must not lower the likelihood
    Z = sample(rng, 1000, means=MEANS / 3)
    gmm, info = fit_gmm(Z, 4, rng, max_iter=60, tol=0.0)
    ll = info["log_likelihood"]
    assert info["iterations"] == 60 and len(ll) == 60
    ll = np.r_[ll, log_density(gmm, Z).mean()]  # the returned model, one step past the trace
    assert np.all(np.diff(ll) >= -1e-9 * np.abs(ll[1:]))
    assert ll[-1] > ll[0]


def test_log_gaussian_matches_scipy():
    rng = np.random.default_rng(2)
    mean, cov = rng.standard_normal(5), random_spd(rng, 5)
    Z = 3.0 * rng.standard_normal((50, 5))
    np.testing.assert_allclose(log_gaussian(Z, mean, cov), multivariate_normal(mean, cov).logpdf(Z), rtol=1e-10)


def test_mixture_density_and_responsibilities_match_scipy():
    rng = np.random.default_rng(3)
    K, D = 4, 6
    w = rng.dirichlet(np.ones(K))
    gmm = GMM(w, 2.0 * rng.standard_normal((K, D)), np.array([random_spd(rng, D) for _ in range(K)]))
    Z = 2.0 * rng.standard_normal((40, D))
    comp = np.stack([multivariate_normal(m, c).logpdf(Z) for m, c in zip(gmm.means, gmm.covariances)], axis=1)
    joint = comp + np.log(w)
    np.testing.assert_allclose(log_density(gmm, Z), logsumexp(joint, axis=1), rtol=1e-10)
    np.testing.assert_allclose(log_likelihood(gmm, Z), log_density(gmm, Z))
    np.testing.assert_allclose(responsibilities(gmm, Z), np.exp(joint - logsumexp(joint, axis=1, keepdims=True)), atol=1e-12)
    # far from every cluster, log-sum-exp keeps things finite
    far = log_density(gmm, np.full((1, D), 1e3))
    assert np.isfinite(far).all() and far[0] < -1e4
    assert np.allclose(responsibilities(gmm, np.full((1, D), 1e3)).sum(), 1.0)


def assert_finite(gmm, info, Z):
    for a in (gmm.weights, gmm.means, gmm.covariances, info["log_likelihood"], log_density(gmm, Z)):
        assert np.all(np.isfinite(a))
    np.linalg.cholesky(gmm.covariances)
    assert np.isclose(gmm.weights.sum(), 1.0)


@pytest.mark.parametrize("case", ["duplicated", "all_identical", "zero_variance_dim", "clusters_near_points"])
def test_degenerate_inputs_give_finite_results(case):
    rng = np.random.default_rng(4)
    if case == "duplicated":  # 5 distinct points, 8 clusters: some seeds must be re-seeded
        Z, K = np.repeat(rng.standard_normal((5, 3)), 20, axis=0), 8
    elif case == "all_identical":
        Z, K = np.ones((30, 4)), 3
    elif case == "zero_variance_dim":
        Z = sample(rng, 300)
        Z[:, 1] = 2.5
        K = 3
    else:
        Z, K = rng.standard_normal((12, 3)), 11
    gmm, info = fit_gmm(Z, K, rng)
    assert gmm.K == K
    assert_finite(gmm, info, Z)


def test_convergence_test_fires_for_negative_log_likelihood():
    rng = np.random.default_rng(5)
    Z = 10.0 * sample(rng, 1000)  # wide clusters: density << 1, log-likelihood < 0
    gmm, info = fit_gmm(Z, 3, rng, max_iter=100)
    assert info["log_likelihood"][-1] < 0
    assert info["converged"] and info["iterations"] < 100


def test_warm_start_converges_in_few_iterations():
    rng = np.random.default_rng(6)
    Z = sample(rng, 2000, means=MEANS / 2)
    cold, info_cold = fit_gmm(Z, 3, rng)
    # the next "iteration": fresh points from the same distribution
    warm, info_warm = fit_gmm(sample(rng, 2000, means=MEANS / 2), 3, rng, init=cold)
    assert info_warm["converged"] and info_warm["iterations"] <= 3 < info_cold["iterations"]
    p = list(match(warm, cold.means))
    np.testing.assert_allclose(warm.means[p], cold.means, atol=0.2)


def scipy_em_step(Z, gmm, reg):
    """One EM step the plain way, for the oracle test: scipy log-densities, all points for every
    cluster, covariances plus reg times each column's variance (fit_gmm's ridge)."""
    ridge = reg * np.diag(Z.var(axis=0))
    log_joint = np.stack([np.log(w) + multivariate_normal(m, c + ridge).logpdf(Z)
                          for w, m, c in zip(gmm.weights, gmm.means, gmm.covariances)], axis=1)
    R = np.exp(log_joint - logsumexp(log_joint, axis=1, keepdims=True))
    n = R.sum(axis=0)
    means = R.T @ Z / n[:, None]
    covs = np.array([(R[:, k, None] * (Z - means[k])).T @ (Z - means[k]) / n[k] + ridge for k in range(gmm.K)])
    return n / len(Z), means, covs, logsumexp(log_joint, axis=1).mean()


@pytest.mark.parametrize("D, K, scale", [(3, 3, 1.0), (12, 5, 1.0), (12, 5, 1e3)])
def test_one_em_step_matches_the_plain_computation(D, K, scale):
    # the fast path (whitened residuals per cluster, an M-step over the points each cluster owns)
    # against scipy; far-apart clusters make most responsibilities ~0, so the M-step prunes
    rng = np.random.default_rng(10 + D)
    truth = GMM(rng.dirichlet(np.ones(K) * 3), 8.0 * rng.standard_normal((K, D)),
                np.array([random_spd(rng, D) for _ in range(K)]))
    labels = rng.choice(K, size=400, p=truth.weights)
    Z = truth.means[labels] + np.einsum("nij,nj->ni", truth.chol[labels], rng.standard_normal((400, D)))
    start = GMM(truth.weights, truth.means + rng.standard_normal((K, D)), truth.covariances)
    Z, start = Z * scale, GMM(start.weights, start.means * scale, start.covariances * scale**2)
    got, info = fit_gmm(Z, K, rng, init=start, max_iter=1, tol=0.0, reg=1e-3)
    w, m, c, ll0 = scipy_em_step(Z, start, 1e-3)
    assert info["iterations"] == 1
    np.testing.assert_allclose(info["log_likelihood"][0], ll0, rtol=1e-10)
    np.testing.assert_allclose(got.weights, w, atol=1e-12)
    np.testing.assert_allclose(got.means, m, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(got.covariances, c, rtol=1e-8, atol=1e-9 * scale**2)
    assert len(info["log_likelihood"]) == 1 and log_density(got, Z).mean() > ll0


def test_kmeans_rounds_reach_a_fixed_point_of_lloyds_algorithm():
    rng = np.random.default_rng(11)
    Z = sample(rng, 600, means=MEANS / 2)
    gmm, info = fit_gmm(Z, 4, rng, max_iter=0, kmeans_iter=100)
    assert info["iterations"] == 0
    # the one M-step from the k-means partition: every point is nearest (in the standardised
    # coordinates k-means works in) to the mean of its own part
    Y, centres = (Z - Z.mean(axis=0)) / Z.std(axis=0), (gmm.means - Z.mean(axis=0)) / Z.std(axis=0)
    part = ((Y[:, None] - centres[None]) ** 2).sum(axis=2).argmin(axis=1)
    np.testing.assert_allclose(gmm.weights, np.bincount(part, minlength=4) / len(Z), atol=1e-12)
    np.testing.assert_allclose(gmm.means, np.array([Z[part == k].mean(axis=0) for k in range(4)]), atol=1e-10)
    # refining the seeds by k-means starts EM higher than the seeds alone
    seeds_only = fit_gmm(Z, 4, np.random.default_rng(12), max_iter=0)[1]["log_likelihood"][0]
    refined = fit_gmm(Z, 4, np.random.default_rng(12), max_iter=0, kmeans_iter=20)[1]["log_likelihood"][0]
    assert refined > seeds_only


def test_fit_does_not_depend_on_the_units_of_a_column():
    rng = np.random.default_rng(12)
    Z = sample(rng, 500)
    Z[:, 2] *= 1e-3  # one column in other units, e.g. metres where the others are millimetres
    units = np.array([1.0, 1.0, 1e5])
    for kw in (dict(), dict(kmeans_iter=5, max_iter=3)):
        a, _ = fit_gmm(Z, 3, np.random.default_rng(0), **kw)
        b, _ = fit_gmm(Z * units, 3, np.random.default_rng(0), **kw)
        np.testing.assert_allclose(b.means, a.means * units, rtol=1e-8)
        np.testing.assert_allclose(b.covariances, a.covariances * np.outer(units, units), rtol=1e-6)
        np.testing.assert_allclose(b.weights, a.weights, atol=1e-10)


def bad_fit_gmm_cases():
    Z = np.random.default_rng(7).standard_normal((20, 2))
    nan, row = Z.copy(), Z[:1]
    nan[3, 1] = np.nan
    g2 = GMM([0.5, 0.5], np.zeros((2, 2)), np.array([np.eye(2)] * 2))
    g3 = GMM([0.5, 0.5], np.zeros((2, 3)), np.array([np.eye(3)] * 2))
    rng = np.random.default_rng(0)
    return [
        ("nan", dict(points=nan, n_clusters=2, rng=rng), ValueError, "points"),
        ("inf", dict(points=np.inf * Z, n_clusters=2, rng=rng), ValueError, "points"),
        ("1d", dict(points=Z[:, 0], n_clusters=2, rng=rng), ValueError, "points"),
        ("3d", dict(points=Z[None], n_clusters=2, rng=rng), ValueError, "points"),
        ("empty", dict(points=np.zeros((0, 2)), n_clusters=1, rng=rng), ValueError, "points"),
        ("no_columns", dict(points=np.zeros((5, 0)), n_clusters=1, rng=rng), ValueError, "points"),
        ("strings", dict(points=[["a", "b"]], n_clusters=1, rng=rng), ValueError, "points"),
        ("K_zero", dict(points=Z, n_clusters=0, rng=rng), ValueError, "n_clusters"),
        ("K_float", dict(points=Z, n_clusters=2.5, rng=rng), ValueError, "n_clusters"),
        ("K_bool", dict(points=Z, n_clusters=True, rng=rng), ValueError, "n_clusters"),
        ("K_none", dict(points=Z, n_clusters=None, rng=rng), ValueError, "n_clusters"),
        ("K_above_N", dict(points=Z, n_clusters=21, rng=rng), ValueError, "n_clusters"),
        ("rng_int", dict(points=Z, n_clusters=2, rng=0), TypeError, "rng"),
        ("rng_legacy", dict(points=Z, n_clusters=2, rng=np.random.RandomState(0)), TypeError, "rng"),
        ("tol_negative", dict(points=Z, n_clusters=2, rng=rng, tol=-1.0), ValueError, "tol"),
        ("tol_nan", dict(points=Z, n_clusters=2, rng=rng, tol=np.nan), ValueError, "tol"),
        ("reg_zero", dict(points=Z, n_clusters=2, rng=rng, reg=0.0), ValueError, "reg"),
        ("reg_tiny", dict(points=Z, n_clusters=2, rng=rng, reg=1e-12), ValueError, "reg"),
        ("reg_array", dict(points=Z, n_clusters=2, rng=rng, reg=[1e-3, 1e-3]), ValueError, "reg"),
        ("max_iter_negative", dict(points=Z, n_clusters=2, rng=rng, max_iter=-1), ValueError, "max_iter"),
        ("max_iter_float", dict(points=Z, n_clusters=2, rng=rng, max_iter=1.5), ValueError, "max_iter"),
        ("kmeans_iter_negative", dict(points=Z, n_clusters=2, rng=rng, kmeans_iter=-1), ValueError, "kmeans_iter"),
        ("kmeans_iter_str", dict(points=Z, n_clusters=2, rng=rng, kmeans_iter="five"), ValueError, "kmeans_iter"),
        ("init_other_K", dict(points=Z, n_clusters=3, rng=rng, init=g2), ValueError, "init"),
        ("init_other_D", dict(points=Z, n_clusters=2, rng=rng, init=g3), ValueError, "init"),
        ("init_array", dict(points=Z, n_clusters=2, rng=rng, init=np.zeros((2, 2))), TypeError, "init"),
    ]


@pytest.mark.parametrize("kwargs, error, name", [c[1:] for c in bad_fit_gmm_cases()],
                         ids=[c[0] for c in bad_fit_gmm_cases()])
def test_fit_gmm_bad_input_names_the_argument(kwargs, error, name):
    with pytest.raises(error, match=name):
        fit_gmm(**kwargs)


GOOD = dict(weights=[0.5, 0.5], means=np.zeros((2, 2)), covariances=np.array([np.eye(2)] * 2))
GMM2 = GMM(**GOOD)
Z2 = np.random.default_rng(8).standard_normal((6, 2))
NAN2 = np.where(np.arange(12).reshape(6, 2) == 5, np.nan, Z2)
BAD_CALLS = [
    ("gmm_cov_negative", lambda: GMM(**{**GOOD, "covariances": np.array([np.eye(2), -np.eye(2)])}), ValueError, "covariances"),
    ("gmm_cov_asymmetric", lambda: GMM(**{**GOOD, "covariances": np.array([np.eye(2), [[1.0, 0.5], [0.0, 1.0]]])}),
     ValueError, "covariances"),
    ("gmm_cov_shape", lambda: GMM(**{**GOOD, "covariances": np.zeros((2, 3, 3))}), ValueError, "covariances"),
    ("gmm_cov_nan", lambda: GMM(**{**GOOD, "covariances": np.full((2, 2, 2), np.nan)}), ValueError, "covariances"),
    ("gmm_weights_sum", lambda: GMM(**{**GOOD, "weights": [0.7, 0.7]}), ValueError, "weights"),
    ("gmm_weights_negative", lambda: GMM(**{**GOOD, "weights": [1.5, -0.5]}), ValueError, "weights"),
    ("gmm_weights_length", lambda: GMM(**{**GOOD, "weights": [1.0]}), ValueError, "weights"),
    ("gmm_means_nan", lambda: GMM(**{**GOOD, "means": [[0.0, np.nan], [0.0, 0.0]]}), ValueError, "means"),
    ("gmm_means_1d", lambda: GMM(**{**GOOD, "means": [0.0, 0.0]}), ValueError, "means"),
    ("gmm_means_empty", lambda: GMM([], np.zeros((0, 2)), np.zeros((0, 2, 2))), ValueError, "means"),
    ("log_gaussian_cov_negative", lambda: log_gaussian(Z2, np.zeros(2), np.diag([1.0, -1.0])), ValueError, "cov"),
    ("log_gaussian_cov_asymmetric", lambda: log_gaussian(Z2, np.zeros(2), [[1.0, 0.5], [0.0, 1.0]]), ValueError, "cov"),
    ("log_gaussian_cov_shape", lambda: log_gaussian(Z2, np.zeros(2), np.eye(3)), ValueError, "cov"),
    ("log_gaussian_points_D", lambda: log_gaussian(Z2[:, :1], np.zeros(2), np.eye(2)), ValueError, "points"),
    ("log_gaussian_points_nan", lambda: log_gaussian(NAN2, np.zeros(2), np.eye(2)), ValueError, "points"),
    ("log_gaussian_mean_2d", lambda: log_gaussian(Z2, np.zeros((1, 2)), np.eye(2)), ValueError, "mean"),
    ("log_density_points_D", lambda: log_density(GMM2, np.zeros((5, 3))), ValueError, "points"),
    ("log_density_points_1d", lambda: log_density(GMM2, np.zeros(2)), ValueError, "points"),
    ("log_density_points_nan", lambda: log_density(GMM2, NAN2), ValueError, "points"),
    ("log_density_not_gmm", lambda: log_density((GOOD["weights"], GOOD["means"]), Z2), TypeError, "gmm"),
    ("responsibilities_points_nan", lambda: responsibilities(GMM2, NAN2), ValueError, "points"),
    ("responsibilities_points_D", lambda: responsibilities(GMM2, np.zeros((4, 1))), ValueError, "points"),
    ("responsibilities_not_gmm", lambda: responsibilities(None, Z2), TypeError, "gmm"),
]


@pytest.mark.parametrize("call, error, name", [c[1:] for c in BAD_CALLS], ids=[c[0] for c in BAD_CALLS])
def test_gmm_functions_bad_input_name_the_argument(call, error, name):
    with pytest.raises(error, match=name):
        call()
