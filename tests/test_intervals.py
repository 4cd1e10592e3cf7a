"""The Wilson interval against SciPy's binomial test's Wilson interval and by its coverage."""
import numpy as np
import pytest
from scipy.stats import binomtest

from minigps_book import distinguishable, rate, wilson
from minigps_book import over_seeds, seeds_rate


@pytest.mark.parametrize("k,n", [(0, 5), (4, 5), (5, 5), (16, 20), (3, 7), (50, 100)])
def test_wilson_matches_scipy(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert np.allclose(wilson(k, n, z=1.959963984540054), (ci.low, ci.high), atol=1e-9)


def test_coverage_is_near_95_percent():
    rng = np.random.default_rng(0)
    n, p = 20, 0.8
    k = rng.binomial(n, p, size=4000)
    inside = [lo <= p <= hi for lo, hi in (wilson(int(x), n) for x in k)]
    assert 0.92 < np.mean(inside) < 0.99


def test_rate_and_distinguishable():
    assert rate(5, 5) == "5/5 [0.57-1.00]"
    assert not distinguishable(4, 5, 5, 5)       # 4/5 and 5/5 cannot be told apart
    assert distinguishable(2, 20, 19, 20)


@pytest.mark.parametrize("k,n", [(6, 5), (-1, 5), (1, 0), (1.5, 5), (True, 5)])
def test_bad_counts_are_refused(k, n):
    with pytest.raises(ValueError, match="k="):
        wilson(k, n)


def test_over_seeds_closed_form():
    # rates 0.5, 0.6, 0.7: mean 0.6, s = 0.1, t(0.975, 2) = 4.302653: half width 0.248414
    mean, lo, hi = over_seeds([10, 12, 14], 20)
    assert np.allclose((mean, lo, hi), (0.6, 0.6 - 0.248414, 0.6 + 0.248414), atol=1e-6)
    assert seeds_rate([10, 12, 14], 20) == "mean 0.60 [0.35-0.85]"
    assert over_seeds([20, 20, 20], 20) == (1.0, 1.0, 1.0)  # no spread: a zero-width interval
    assert over_seeds([0, 20], 20)[1:] == (0.0, 1.0)  # clipped to [0, 1]


def test_over_seeds_covers_where_pooling_does_not():
    # each seed's network has its own true rate (a random effect); 3 seeds of 20 trials each:
    # the interval over seeds covers the mean rate about 95 % of the time, the pooled Wilson
    # interval (60 trials counted as independent) far less often
    rng = np.random.default_rng(1)
    mu, covered, pooled = 0.6, 0, 0
    reps = 3000
    for _ in range(reps):
        p = np.clip(rng.normal(mu, 0.2, size=3), 0, 1)
        ks = [int(k) for k in rng.binomial(20, p)]
        _, lo, hi = over_seeds(ks, 20)
        covered += lo <= mu <= hi
        wlo, whi = wilson(sum(ks), 60)
        pooled += wlo <= mu <= whi
    assert 0.91 < covered / reps < 0.99
    assert pooled / reps < 0.8


@pytest.mark.parametrize("ks,n,level", [([5], 20, 0.95), ([21, 3], 20, 0.95), ([5, 6], 20, 1.0)])
def test_over_seeds_refuses_bad_input(ks, n, level):
    with pytest.raises(ValueError, match="ks|k=|level"):
        over_seeds(ks, n, level)
