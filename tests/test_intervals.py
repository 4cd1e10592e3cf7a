"""The Wilson interval against SciPy's binomial test's Wilson interval and by its coverage."""
import numpy as np
import pytest
from scipy.stats import binomtest

from minigps_book import distinguishable, rate, wilson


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
