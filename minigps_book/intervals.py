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


def over_seeds(ks, n, level=0.95):
    """(mean, low, high): the mean success rate over training seeds and its Student-t interval.

    ks: successes per seed, each of the same n trials (for example one network per seed, 20
    trials each). The trials of one network are not independent draws of "the method's" rate:
    the network itself is the larger random effect, so the unit of replication is the seed. The
    interval is mean +- t_{(1+level)/2, m-1} s / sqrt(m) over the m per-seed rates k_i / n,
    clipped to [0, 1]; it needs m >= 2 seeds and is wide for few (t = 4.30 for 3 seeds).
    """
    from scipy.stats import t as student  # book side: the library itself stays NumPy-only

    ks = list(ks)
    if len(ks) < 2:
        raise ValueError(f"ks needs successes from at least 2 seeds, got {len(ks)}")
    for k in ks:
        wilson(k, n)  # the same checks: integers 0 <= k <= n
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    rates = [k / n for k in ks]
    m = len(rates)
    mean = sum(rates) / m
    sd = math.sqrt(sum((r - mean) ** 2 for r in rates) / (m - 1))
    half = float(student.ppf((1 + level) / 2, m - 1)) * sd / math.sqrt(m)
    return mean, max(0.0, mean - half), min(1.0, mean + half)


def seeds_rate(ks, n, level=0.95):
    """'mean 0.xx [lo-hi]': ``over_seeds`` as text, rounded to 2 digits (as ``rate`` is ``over``
    trials; the caller says over how many seeds)."""
    mean, lo, hi = over_seeds(ks, n, level)
    return f"mean {mean:.2f} [{lo:.2f}-{hi:.2f}]"
