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
    _, info = fit_gmm(Z, 4, rng, max_iter=60, tol=0.0)
    ll = info["log_likelihood"]
    assert info["iterations"] == 60 and len(ll) == 61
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


def test_gmm_validates_its_fields():
    good = dict(weights=[0.5, 0.5], means=np.zeros((2, 2)), covariances=np.array([np.eye(2)] * 2))
    GMM(**good)
    with pytest.raises(ValueError, match="covariances"):
        GMM(**{**good, "covariances": np.array([np.eye(2), -np.eye(2)])})
    with pytest.raises(ValueError, match="covariances"):
        GMM(**{**good, "covariances": np.array([np.eye(2), [[1.0, 2.0], [0.0, 1.0]]])})
    with pytest.raises(ValueError, match="covariances"):
        GMM(**{**good, "covariances": np.zeros((2, 3, 3))})
    with pytest.raises(ValueError, match="weights"):
        GMM(**{**good, "weights": [0.7, 0.7]})
    with pytest.raises(ValueError, match="weights"):
        GMM(**{**good, "weights": [1.0]})
    with pytest.raises(ValueError, match="means"):
        GMM(**{**good, "means": [[0.0, np.nan], [0.0, 0.0]]})


def test_bad_input_names_the_argument():
    rng = np.random.default_rng(7)
    Z = rng.standard_normal((20, 2))
    bad = Z.copy()
    bad[3, 1] = np.nan
    for kwargs, name in [
        (dict(points=bad, n_clusters=2), "points"),
        (dict(points=np.inf * Z, n_clusters=2), "points"),
        (dict(points=Z[:, 0], n_clusters=2), "points"),
        (dict(points=Z, n_clusters=0), "n_clusters"),
        (dict(points=Z, n_clusters=2.5), "n_clusters"),
        (dict(points=Z, n_clusters=21), "n_clusters"),
        (dict(points=Z, n_clusters=2, tol=-1.0), "tol"),
        (dict(points=Z, n_clusters=2, reg=0.0), "reg"),
        (dict(points=Z, n_clusters=2, max_iter=-1), "max_iter"),
        (dict(points=Z, n_clusters=3, init=fit_gmm(Z, 2, rng)[0]), "init"),
    ]:
        with pytest.raises(ValueError, match=name):
            fit_gmm(rng=rng, **kwargs)
    with pytest.raises(TypeError, match="rng"):
        fit_gmm(Z, 2, rng=0)
    with pytest.raises(ValueError, match="cov"):
        log_gaussian(Z, np.zeros(2), np.diag([1.0, -1.0]))
    with pytest.raises(ValueError, match="points"):
        log_gaussian(Z[:, :1], np.zeros(2), np.eye(2))
    gmm, _ = fit_gmm(Z, 2, rng)
    with pytest.raises(ValueError, match="points"):
        log_density(gmm, rng.standard_normal((5, 3)))
    with pytest.raises(ValueError, match="points"):
        responsibilities(gmm, bad)
