"""Adaptive step size and sample count (Section IV-C).

Step size. Let l_{k-1}^{k-1} be the expected cost of the previous controller under the previous
dynamics fit, l_{k-1}^k that of the current controller under the previous fit (the improvement
the last update predicted) and l_k^k that of the current controller under the current fit. The
paper models the change in cost as a linear gain plus a quadratic penalty for unmodeled changes
in the dynamics,

    l_k^k - l_{k-1}^{k-1} = a eps^2 + b eps,      b = (l_{k-1}^k - l_{k-1}^{k-1}) / eps,

solves for a, and takes the step that would have been best last time,

    eps' = -b / (2 a) = 1/2 eps (l_{k-1}^k - l_{k-1}^{k-1}) / (l_{k-1}^k - l_k^k).

In words, with the predicted improvement I = l_{k-1}^{k-1} - l_{k-1}^k and the penalty
P = a eps^2 = l_k^k - l_{k-1}^k (how much worse reality was than the prediction), the step
changes by the factor eps'/eps = I / (2 P). All three costs are analytic expected costs under
fitted linear-Gaussian models (module ``marginals``); the rule is invariant to the scale of eps.

Sample count. If the analytic expected cost under the fitted dynamics disagrees with the Monte
Carlo average of the rollouts' actual costs, the fit probably had too few samples: take one more
sample when they are more than one standard deviation apart, one fewer within half of one.
"""
import numpy as np

from . import validate


def _cost(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        v = np.nan
    if not np.isfinite(v):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return v


def step_size_factor(cost_prev_prev, cost_prev_new, cost_new_new, min_factor=0.1, max_factor=5.0):
    """The change factor eps'/eps = I / (2 P) of Section IV-C, with safeguards, and its reason.

    cost_prev_prev = l_{k-1}^{k-1}, cost_prev_new = l_{k-1}^k, cost_new_new = l_k^k (scalars).
    Returns (factor, reason), factor in [min_factor, max_factor]:

    - "no predicted improvement": I <= 0 (b >= 0). The model gains nothing from a step, so its
      optimum is eps' -> 0; shrink by min_factor. (I is at rounding level at convergence.)
    - "no dynamics penalty": P <= I / (2 max_factor), which covers P <= 0 (reality at least as
      good as predicted: a <= 0 and the quadratic model has no maximum) and P ~ 0 (division by
      ~zero). The data do not bound the step; grow it by max_factor.
    - "model": the paper's I / (2 P), clipped to [min_factor, max_factor].

    The per-iteration clip [0.1, 5] is the one the authors' code uses for its step multiplier;
    it keeps one noisy cost estimate from changing eps by orders of magnitude.
    """
    l_pp, l_pn, l_nn = (_cost(n, c) for n, c in (("cost_prev_prev", cost_prev_prev),
                                                  ("cost_prev_new", cost_prev_new), ("cost_new_new", cost_new_new)))
    min_factor, max_factor = validate.positive("min_factor", min_factor), validate.positive("max_factor", max_factor)
    if min_factor > 1 or max_factor < 1:
        raise ValueError(f"need min_factor <= 1 <= max_factor, got {min_factor} and {max_factor}")
    improvement = l_pp - l_pn                  # I = -b eps
    penalty = l_nn - l_pn                      # P = a eps^2
    rounding = 1e-12 * max(1.0, abs(l_pp), abs(l_pn), abs(l_nn))
    if improvement <= rounding:
        return min_factor, "no predicted improvement"
    if penalty <= improvement / (2 * max_factor):
        return max_factor, "no dynamics penalty"
    return min(max(improvement / (2 * penalty), min_factor), max_factor), "model"


def new_epsilon(epsilon, cost_prev_prev, cost_prev_new, cost_new_new, eps_min, eps_max,
                min_factor=0.1, max_factor=5.0):
    """The next KL step size eps' (Section IV-C): eps * step_size_factor(...), clipped to [eps_min, eps_max].

    epsilon > 0 is the bound used at the last update (total trajectory KL); the costs are
    l_{k-1}^{k-1}, l_{k-1}^k, l_k^k as in ``step_size_factor``. Returns a float.
    """
    epsilon = validate.positive("epsilon", epsilon)
    eps_min, eps_max = validate.positive("eps_min", eps_min), validate.positive("eps_max", eps_max)
    if eps_min > eps_max:
        raise ValueError(f"eps_min must be <= eps_max, got {eps_min} > {eps_max}")
    factor, _ = step_size_factor(cost_prev_prev, cost_prev_new, cost_new_new, min_factor, max_factor)
    return min(max(epsilon * factor, eps_min), eps_max)


def sample_count_change(analytic_cost, mc_mean, mc_std):
    """+1, -1 or 0: the paper's sample-count heuristic (Section IV-C).

    +1 if |analytic_cost - mc_mean| > mc_std, -1 if it is <= mc_std / 2, else 0. mc_std = NaN
    (undefined, one sample) gives +1.
    """
    gap = abs(_cost("analytic_cost", analytic_cost) - _cost("mc_mean", mc_mean))
    if isinstance(mc_std, (float, np.floating)) and np.isnan(mc_std):
        return 1
    std = validate.positive("mc_std", mc_std, allow_zero=True)
    return 1 if gap > std else (-1 if gap <= 0.5 * std else 0)


def new_sample_count(n, analytic_cost, mc_costs, n_min, n_max):
    """The number of samples for the next iteration (Section IV-C), an int in [n_min, n_max].

    n: current count; analytic_cost: expected total cost under the fitted dynamics;
    mc_costs: (N,) the rollouts' actual total costs, or a tuple (mc_mean, mc_std). The spread is
    the sample standard deviation (ddof=1) of the per-rollout costs, the paper's "standard
    deviation" (not the standard error of the mean); with one rollout it is undefined and the
    count increases.
    """
    n, n_min, n_max = (validate.count(k, v, 1) for k, v in (("n", n), ("n_min", n_min), ("n_max", n_max)))
    if n_min > n_max:
        raise ValueError(f"n_min must be <= n_max, got {n_min} > {n_max}")
    if isinstance(mc_costs, tuple):
        if len(mc_costs) != 2:
            raise ValueError(f"mc_costs as a tuple must be (mc_mean, mc_std), got {len(mc_costs)} entries")
        mean, std = mc_costs
    else:
        c = validate.array("mc_costs", mc_costs, ndim=1)
        if c.size == 0:
            raise ValueError("mc_costs must hold at least one rollout cost")
        mean, std = c.mean(), (c.std(ddof=1) if c.size > 1 else np.nan)
    return min(max(n + sample_count_change(analytic_cost, mean, std), n_min), n_max)
