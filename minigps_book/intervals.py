"""Success rates with their uncertainty: the Wilson score interval for k successes in n trials.

Every "k/n" the book compares comes with its 95 % interval (the Wilson interval behaves at k = 0
and k = n, where the normal approximation gives a zero-width interval).
"""
import math


def wilson(k, n, z=1.96):
    """(low, high): the Wilson score interval for k successes in n trials (z = 1.96: 95 %)."""
    if isinstance(k, bool) or isinstance(n, bool) or int(n) != n or int(k) != k or n < 1 or not 0 <= k <= n:
        raise ValueError(f"need integers 0 <= k <= n, n >= 1; got k={k!r}, n={n!r}")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def rate(k, n, z=1.96):
    """'k/n [lo-hi]': the rate with its 95 % Wilson interval, as fractions rounded to 2 digits."""
    lo, hi = wilson(k, n, z)
    return f"{k}/{n} [{lo:.2f}-{hi:.2f}]"


def distinguishable(k1, n1, k2, n2, z=1.96):
    """True when the two rates' intervals do not overlap (a conservative test that they differ)."""
    lo1, hi1 = wilson(k1, n1, z)
    lo2, hi2 = wilson(k2, n2, z)
    return hi1 < lo2 or hi2 < lo1
