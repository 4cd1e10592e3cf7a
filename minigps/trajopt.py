"""Trajectory optimization under unknown dynamics (Section IV): the learning loop.

Per iteration and training condition i (Algorithm 1 without the policy):
  1. run the current linear-Gaussian controller p_i(u|x) N times on the system,
  2. fit time-varying linear-Gaussian dynamics with the GMM prior over recent trajectories (IV-B),
  3. expand the cost to second order around the samples,
  4. adapt epsilon from the last step's predicted and actual improvement, and N from the gap
     between the analytic and the Monte Carlo cost (IV-C),
  5. update p_i under KL(p_new || p_i) <= epsilon (IV-A).

The system is anything that follows the environment protocol (``Environment``); the cost follows
the interface of ``minigps.cost`` (``cost(X, U) -> (N, T)``, ``cost.derivatives(x, u)``).

The interface, shared with ``minigps.gps``: the knobs are one frozen ``Settings`` record;
``train(env, cost, controllers, settings, rng)`` returns a ``Result`` (controllers, ``History`` of
``Row`` records, and the policy in GPS) and calls ``callback(iteration, result)`` after each
iteration. One iteration is ``iteration(env, cost, states, rng, settings)``: per condition
``fit_condition`` (steps 1-4), ``kl_update`` (5) and ``finish_condition``, each taking a frozen
``ConditionState`` and returning a new one.
"""
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Protocol

import numpy as np

from . import validate, adaptive, dynamics as dynamics_fit
from .cost import expand
from .kl_update import UpdateInfo, kl_update
from .linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from .marginals import expected_cost, forward, state_factors
from .quadratic import QuadraticCost


class Environment(Protocol):
    """What the loop needs of a system: sizes, a horizon, a reset per condition and a step."""

    dX: int
    dU: int
    T: int
    dt: float

    def reset(self, condition: int, rng: np.random.Generator) -> np.ndarray:
        """Start a rollout in ``condition``; returns x_0: (dX,)."""

    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply u: (dU,) for one control step of length dt; returns the next state (dX,)."""


def sample(env, controller, condition, n, rng):
    """Run ``controller`` n times from ``condition``: X (n, T, dX), U (n, T, dU).

    controller: a ``LinearGaussianController`` or any policy with ``act(t, x, rng)``. Raises
    ValueError when the controller's T, dX or dU differ from the environment's, or when
    ``env.reset`` or ``env.step`` returns a state of the wrong shape or with NaN (saying which
    rollout and step).
    """
    validate.rng("rng", rng)
    n = validate.count("n", n, 1)
    if not hasattr(controller, "act"):
        raise TypeError(f"controller must have act(t, x, rng), got {type(controller).__name__}")
    if isinstance(controller, LinearGaussianController):
        _check_controller("controller", controller, env)
    T, dX = env.T, env.dX
    X, U = np.empty((n, T, dX)), np.empty((n, T, env.dU))
    for j in range(n):
        x = _state(env.reset(condition, rng), dX, "env.reset", j, 0, condition)
        for t in range(T):
            u = controller.act(t, x, rng)
            X[j, t], U[j, t] = x, u
            if t < T - 1:
                x = _state(env.step(u), dX, "env.step", j, t + 1, condition)
    return X, U


def _state(x, dX, where, j, t, condition):
    x = np.asarray(x, dtype=float)
    if x.shape != (dX,) or not np.all(np.isfinite(x)):
        what = f"shape {x.shape}, expected ({dX},)" if x.shape != (dX,) else "NaN or infinite values"
        raise ValueError(f"{where} returned {what} at step {t} of rollout {j} (condition {condition})")
    return x


def initial_controller(T, dX, dU, variance, K=None, k=None):
    """A controller N(K x + k, variance I) with the same gains at every step.

    K: (dU, dX) (default 0), k: (dU,) (default 0), variance > 0: the initial exploration noise.
    """
    variance = validate.positive("variance", variance)
    T, dX, dU = validate.count("T", T, 1), validate.count("dX", dX, 1), validate.count("dU", dU, 1)
    K = np.zeros((dU, dX)) if K is None else validate.array("K", K, (dU, dX))
    k = np.zeros(dU) if k is None else validate.array("k", k, (dU,))
    return LinearGaussianController.constant(T, K, k, variance * np.eye(dU))


def pd_controller(T, dX, q_index, qdot_index, q_ref, kp, kd, variance, u0=None):
    """A joint PD controller u = kp (q_ref - q) - kd qdot + u0, with action noise ``variance``.

    q_index, qdot_index: slices (or index arrays) of the joint angles and velocities in x (dU of
    each); q_ref: (dU,) the joint angles to hold, kp, kd: gains (scalars or (dU,)).
    """
    q_i = np.arange(dX)[q_index]
    v_i = np.arange(dX)[qdot_index]
    dU = q_i.size
    if v_i.size != dU:
        raise ValueError(f"q_index and qdot_index must select the same number of entries, got {q_i.size} and {v_i.size}")
    q_ref = validate.array("q_ref", q_ref, (dU,))
    kp = np.broadcast_to(validate.array("kp", kp), (dU,))
    kd = np.broadcast_to(validate.array("kd", kd), (dU,))
    K = np.zeros((dU, dX))
    K[np.arange(dU), q_i] = -kp
    K[np.arange(dU), v_i] = -kd
    k = kp * q_ref + (np.zeros(dU) if u0 is None else validate.array("u0", u0, (dU,)))
    return initial_controller(T, dX, dU, variance, K, k)


@dataclass(frozen=True)
class Settings:
    """The knobs of both learning loops (``train`` and ``minigps.gps.train``): build, pass, print.

    iterations: how many; epsilon: the initial KL step (total over the trajectory, nats);
    n_samples: the initial N per condition; adaptive_epsilon / adaptive_samples: the rules of IV-C
    (off for ablations); eps_min / eps_max: bounds of the adapted epsilon (None: epsilon / 100 and
    epsilon * 100); N stays in [n_min, n_max]; prior_trajectories: the GMM prior (IV-B) is refitted
    every iteration on that many of the condition's latest trajectories, warm-started from the last
    GMM; prior_options: keyword arguments of ``minigps.dynamics.fit_prior``.
    Guided policy search only (Section V): inner: policy/trajectory alternations per dual step;
    alpha: the dual step size (cost units per nat); lam0: the initial lambda; n_synthetic:
    synthetic states per controller and step (V-B; 0 = the real samples' states only).
    """

    iterations: int = 10
    epsilon: float = 1.0
    n_samples: int = 5
    adaptive_epsilon: bool = True
    adaptive_samples: bool = True
    eps_min: float = None
    eps_max: float = None
    n_min: int = 2
    n_max: int = 20
    prior_trajectories: int = 20
    prior_options: dict = field(default_factory=dict)
    inner: int = 2
    alpha: float = 1.0
    lam0: float = 1e-2
    n_synthetic: int = 50

    def __post_init__(self):
        for name, low in dict(iterations=0, n_samples=1, n_min=1, n_max=1, prior_trajectories=1, inner=1,
                              n_synthetic=0).items():
            object.__setattr__(self, name, validate.count(name, getattr(self, name), low))
        for name in ("epsilon", "eps_min", "eps_max", "alpha", "lam0"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, validate.positive(name, getattr(self, name), name == "alpha"))
        for name in ("adaptive_epsilon", "adaptive_samples"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise TypeError(f"{name} must be True or False, got {getattr(self, name)!r}")
        if not isinstance(self.prior_options, Mapping):
            raise TypeError(f"prior_options must be a dict of fit_prior's keyword arguments, got {self.prior_options!r}")
        object.__setattr__(self, "prior_options", dict(self.prior_options))
        for low, high, lo, hi in (("eps_min", "eps_max", *self.epsilon_bounds()), ("n_min", "n_max", self.n_min, self.n_max)):
            if lo > hi:
                raise ValueError(f"{low} ({lo:g}) must not exceed {high} ({hi:g})")

    def epsilon_bounds(self):
        """(eps_min, eps_max), with the defaults epsilon / 100 and epsilon * 100 filled in."""
        return (self.epsilon / 100 if self.eps_min is None else self.eps_min,
                self.epsilon * 100 if self.eps_max is None else self.eps_max)


@dataclass(frozen=True, eq=False)
class Fit:
    """What steps 1-4 of iteration k leave for the update: the samples X (N,T,dX), U (N,T,dU),
    their total costs (N,), the fitted ``dynamics``, the ``cost`` expansion (QuadraticCost) and the
    analytic cost l_k^k of the sampled controller under them."""

    X: np.ndarray
    U: np.ndarray
    totals: np.ndarray
    dynamics: LinearGaussianDynamics
    cost: QuadraticCost
    analytic: float
    diverged: int = 0  # steps from which p(x_t) of the sampled controller under ``dynamics`` diverges



@dataclass(frozen=True)
class Prediction:
    """What an update leaves for the next step-size rule (IV-C): ``cost`` = l_{k-1}^{k-1}, the sampled
    controller's analytic cost, and ``predicted`` = l_{k-1}^k, the updated controller's, both under
    the same fit."""

    cost: float
    predicted: float


@dataclass(frozen=True, eq=False)
class ConditionState:
    """What the loop keeps for one condition between iterations (frozen: an iteration returns a new one).

    controller: the current p_i; epsilon, n_samples: the current step size and N; eta: the last
    update's dual variable (the next search's start); X, U: tuples of the latest trajectories
    (T, dX), (T, dU) for the prior; prior: the last ``DynamicsPrior`` (None at first); last: a
    ``Prediction`` (None at first); fit: this iteration's ``Fit`` (None until ``fit_condition``);
    lam: guided policy search's multipliers lambda_{i,t} (T,) (None: ``Settings.lam0``).
    """

    controller: LinearGaussianController
    epsilon: float
    n_samples: int
    eta: float = 1.0
    X: tuple = ()
    U: tuple = ()
    prior: object = None
    last: Prediction = None
    fit: Fit = None
    lam: np.ndarray = None

    def __post_init__(self):
        if not isinstance(self.controller, LinearGaussianController):
            raise TypeError(f"controller must be a LinearGaussianController, got {type(self.controller).__name__}")
        object.__setattr__(self, "epsilon", validate.positive("epsilon", self.epsilon))
        object.__setattr__(self, "n_samples", validate.count("n_samples", self.n_samples, 1))
        object.__setattr__(self, "X", tuple(self.X))
        object.__setattr__(self, "U", tuple(self.U))


@dataclass(frozen=True)
class Row:
    """One (iteration, condition) of a run: the samples' count, mean total cost (Monte Carlo) and its
    spread, the analytic cost of the sampled controller, the predicted cost of the updated one, the
    update's KL, epsilon, eta and eta search passes, the samples' mean final distance to the target
    (NaN if the environment has no ``index["point_err"]``); GPS adds the policy KL (sum over t of
    the paper's KL), lam (mean over t of lambda), NaN in trajectory optimization, and diverged_steps:
    the steps from the first at which the sampled controller's own p(x_t) diverged under the fitted
    dynamics (``Fit.diverged``: that condition kept its controller), in both loops; GPS reports the
    larger of that and the steps at which the real states stood in for the synthetic ones because an
    updated controller's p(x_t) diverged (``gps.synthetic_or_real``). 0: no divergence."""

    iteration: int
    condition: int
    samples: int
    mc_cost: float
    mc_std: float
    analytic_cost: float
    predicted_cost: float
    kl: float
    epsilon: float
    eta: float
    eta_passes: int
    final_distance: float = float("nan")
    policy_kl: float = float("nan")
    lam: float = float("nan")
    diverged_steps: int = 0


@dataclass(frozen=True)
class History:
    """The rows of a run, in order: what a chapter plots."""

    rows: tuple = ()

    def column(self, name, condition=None):
        """One ``Row`` field as an array (optionally for one condition), in iteration order."""
        if name not in Row.__dataclass_fields__:
            raise ValueError(f"name must be a Row field ({', '.join(Row.__dataclass_fields__)}), got {name!r}")
        return np.array([getattr(r, name) for r in self.rows if condition is None or r.condition == condition])

    def samples_used(self):
        """Cumulative samples over all conditions after each iteration: (n_iterations,)."""
        its = sorted({r.iteration for r in self.rows})
        return np.cumsum([sum(r.samples for r in self.rows if r.iteration == i) for i in its])


@dataclass(frozen=True, eq=False)
class Result:
    """What a run leaves: the controllers (one per condition), the ``History``, and for guided
    policy search the trained policy (a ``minigps.gps.GaussianPolicy``; None otherwise)."""

    controllers: tuple
    history: History
    policy: object = None


class TrainingError(ValueError):
    """An iteration failed; ``result`` holds the ``Result`` of the iterations before it."""

    def __init__(self, message, result):
        super().__init__(message)
        self.result = result


def train(env, cost, controllers, settings, rng, conditions=None, callback=None):
    """Learn one linear-Gaussian controller per condition (Section IV); returns a ``Result``.

    env: follows ``Environment``; cost: a ``minigps.cost`` cost; controllers: the initial
    controllers, one per condition (``conditions`` defaults to 0..len-1); settings: ``Settings``.
    ``callback(iteration, result)`` runs after each iteration with the ``Result`` so far; returning
    True stops the run there (e.g. once the task is solved). If an iteration fails (e.g. the world
    returns NaN), a ``TrainingError`` says where, and its ``result`` keeps what was learned before.
    """
    states, conditions = _start(env, cost, controllers, settings, rng, conditions, callback)
    return _loop(lambda it, states, _: iteration(env, cost, states, rng, settings, it, conditions) + (None,),
                 states, None, settings, callback)


def _start(env, cost, controllers, settings, rng, conditions, callback):
    """Check what both loops are given; returns (the initial ConditionStates, conditions)."""
    validate.rng("rng", rng)
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be a minigps.trajopt.Settings, got {type(settings).__name__}")
    missing = [a for a in ("dX", "dU", "T", "reset", "step") if not hasattr(env, a)]
    if missing:
        raise TypeError(f"env must follow the Environment protocol; it has no {', '.join(missing)}")
    if not (callable(cost) and hasattr(cost, "derivatives")):
        raise TypeError(f"cost must be a minigps.cost cost (callable, with .derivatives), got {type(cost).__name__}")
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable(iteration, result), got {type(callback).__name__}")
    if isinstance(controllers, LinearGaussianController):
        raise TypeError("controllers must be a list of controllers, one per condition (wrap a single one in a list)")
    controllers = list(controllers)
    if not controllers:
        raise ValueError("controllers must hold at least one controller")
    for i, c in enumerate(controllers):
        _check_controller(f"controllers[{i}]", c, env)
    conditions = list(range(len(controllers))) if conditions is None else list(conditions)
    if len(conditions) != len(controllers):
        raise ValueError(f"conditions ({len(conditions)}) and controllers ({len(controllers)}) must have the same length")
    conditions = [validate.count(f"conditions[{i}]", c) for i, c in enumerate(conditions)]
    return tuple(ConditionState(c, settings.epsilon, settings.n_samples) for c in controllers), conditions


def _check_controller(name, c, env):
    if not isinstance(c, LinearGaussianController):
        raise TypeError(f"{name} must be a LinearGaussianController, got {type(c).__name__}")
    for size in ("T", "dX", "dU"):
        if getattr(c, size) != getattr(env, size):
            raise ValueError(f"{name} has {size} = {getattr(c, size)}, but the environment's {size} = {getattr(env, size)}")


def _loop(step, states, policy, settings, callback):
    """Run ``step(it, states, policy) -> (states, rows, policy)`` for the iterations; returns the Result."""
    result = Result(tuple(s.controller for s in states), History(), policy)
    for it in range(settings.iterations):
        try:
            states, rows, policy = step(it, states, policy)
        except ValueError as e:
            raise TrainingError(f"iteration {it}: {e} (the exception's .result holds the {it} iterations "
                                "before)", result) from e
        result = Result(tuple(s.controller for s in states), History(result.history.rows + tuple(rows)), policy)
        if callback is not None and callback(it, result) is True:
            break
    return result


def iteration(env, cost, states, rng, settings, it=0, conditions=None):
    """One iteration of the loop for every condition: steps 1-5 of the module docstring.

    states: one ``ConditionState`` per condition (``conditions``, default 0..len-1); it: the
    iteration's number (for the History rows). Returns (new states, rows): a tuple of
    ``ConditionState`` and one ``Row`` per condition. Built from ``fit_condition`` (steps 1-4),
    ``kl_update`` (step 5) and ``finish_condition`` (its bookkeeping).
    """
    _check_step(states, settings)
    new, rows = [], []
    for cond, s in zip(range(len(states)) if conditions is None else conditions, states):
        s = fit_condition(env, cost, cond, s, rng, settings)
        controller, info = kept(s) if s.fit.diverged else \
            kl_update(s.controller, s.fit.dynamics, s.fit.cost, s.epsilon, eta=s.eta)
        s, row = finish_condition(env, cond, s, controller, info, it, settings)
        new.append(s)
        rows.append(row)
    return tuple(new), tuple(rows)


def kept(s):
    """The update of a condition whose fitted model diverged (``Fit.diverged``): its controller
    unchanged, the eta -> infinity limit of the KL-constrained update (KL = 0 meets any bound)."""
    return s.controller, UpdateInfo(s.eta, 0.0, s.epsilon, 0, False, False)


def _check_step(states, settings):
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be a minigps.trajopt.Settings, got {type(settings).__name__}")
    for i, s in enumerate(states):
        if not isinstance(s, ConditionState):
            raise TypeError(f"states[{i}] must be a ConditionState, got {type(s).__name__}")


def fit_condition(env, cost, cond, s, rng, settings):
    """Steps 1-4 for one condition: sample, fit the prior and the dynamics, expand the cost, adapt epsilon.

    Returns the new ``ConditionState``, with this iteration's ``Fit`` in ``.fit``, the trajectory
    window and prior updated, and epsilon adapted from ``s.last`` (if any).
    """
    X, U = sample(env, s.controller, cond, s.n_samples, rng)
    keep = settings.prior_trajectories
    Xw, Uw = (s.X + tuple(X))[-keep:], (s.U + tuple(U))[-keep:]
    prior = dynamics_fit.fit_prior(np.array(Xw), np.array(Uw), rng, init=s.prior, **settings.prior_options)
    dyn = dynamics_fit.fit_dynamics(X, U, prior)
    q = expand(cost, X, U)
    marginals = forward(s.controller, dyn)
    analytic = float(expected_cost(*marginals, q).sum())  # l_k^k
    # The sampled controller's own marginal under the fitted model: where it diverges (an unstable
    # fitted closed loop, while the real samples stayed bounded) the model contradicts the data,
    # and its analytic costs are round-off: no step-size change from them, no update from it.
    diverged = s.controller.T - state_factors(s.controller, dyn, marginals)[2]
    epsilon = s.epsilon
    if settings.adaptive_epsilon and s.last is not None and not diverged:
        epsilon = adaptive.new_epsilon(epsilon, s.last.cost, s.last.predicted, analytic, *settings.epsilon_bounds())
    return replace(s, epsilon=epsilon, X=Xw, U=Uw, prior=prior,
                   fit=Fit(X, U, cost(X, U).sum(axis=1), dyn, q, analytic, diverged))


def finish_condition(env, cond, s, new, info, it, settings):
    """Step 5's bookkeeping: adopt the updated controller ``new`` (with its ``UpdateInfo``), adapt N.

    Returns (the new ``ConditionState``, its History ``Row``).
    """
    fit, n = s.fit, s.n_samples
    if fit is None:
        raise ValueError("s.fit is None: call fit_condition before finish_condition")
    predicted = float(expected_cost(*forward(new, fit.dynamics), fit.cost).sum())  # next l_{k-1}^k
    final = float("nan")
    if hasattr(env, "index") and "point_err" in env.index:
        final = float(np.linalg.norm(fit.X[:, -1, env.index["point_err"]], axis=-1).mean())
    row = Row(it, cond, n, float(fit.totals.mean()), float(fit.totals.std(ddof=1)) if n > 1 else float("nan"),
              fit.analytic, predicted, info.kl, s.epsilon, info.eta, info.passes, final)
    if settings.adaptive_samples:
        n = adaptive.new_sample_count(n, fit.analytic, fit.totals, settings.n_min, settings.n_max)
    last = None if fit.diverged else Prediction(fit.analytic, predicted)
    return replace(s, controller=new, n_samples=n, eta=info.eta, last=last), replace(row, diverged_steps=fit.diverged)
