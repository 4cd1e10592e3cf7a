"""Constrained guided policy search with unknown dynamics (Section V, Algorithm 1).

    min_{theta, p_i} sum_i E_{p_i}[l(tau)]  s.t.  KL(p_i(x_t) pi_theta(u_t|x_t) || p_i(x_t, u_t)) = 0  for all i, t

is relaxed with dual variables lambda_{i,t}. Per iteration k (Algorithm 1):
  1. sample each linear-Gaussian controller p_i (the policy never runs on the system);
  2. policy step: minimise sum_{i,t} lambda_{i,t} KL(p_i(x_t) pi || p_i(x_t, u_t)) over theta. With
     pi(u|x) = N(mu_theta(x), Sigma_pi) and p_i(u|x) = N(K x + k, C) this is
       1/2 sum lambda E_{p_i(x_t)}[(mu_theta(x) - K x - k)^T C^-1 (...)] + covariance terms:
     a regression of the controllers' mean actions weighted by lambda C^-1 (the Q_uu weighting of
     V-A: C = Q_uu^-1), with the states drawn from the marginals p_i(x_t) (synthetic samples, V-B),
     and Sigma_pi = (sum lambda C^-1 / sum lambda)^-1 in closed form;
  3. trajectory step: the KL-constrained LQG update of each p_i with the policy term added;
  4. dual step: lambda_{i,t} += alpha KL(p_i(x_t) pi || p_i(x_t, u_t)).
Steps 2 and 3 alternate ``inner`` times before each dual step.

The trajectory step (choices the paper leaves to its references). The paper's KL direction,
E_{p(x)} KL(pi || p), depends on p's covariance C through C^-1, which is not a quadratic cost.
For the trajectory step we use the reverse direction, E_{p(x)} KL(p(u|x) || pi(u|x)) =
E_p[-log pi(u|x)] - H(p(u|x)): a quadratic cost term -lambda_t log pi~(u|x) plus an entropy
bonus lambda_t, which ``kl_update`` takes as its cost and its per-step ``nu``; so the same LQR
backward pass solves it. Both directions vanish exactly when pi and p agree, so the constraint
is the same. pi~ is pi linearised about p's state distribution: at each step a least-squares fit
of mu_theta over states drawn from p_i(x_t) (the synthetic samples), which captures the policy's
slope where the trajectory actually goes rather than at one point.

The policy may see less than the controllers' state: ``GaussianPolicy.observe`` maps x to the
policy's input o(x) (e.g. x without the target's coordinates, as the Discussion proposes), and
pi(u|x) = N(mu_theta(o(x)), Sigma_pi); the controllers, the linearisation and the KL still work in x.

The interface is ``minigps.trajopt``'s: ``train(env, cost, controllers, policy, settings, rng)``
returns a ``trajopt.Result`` whose ``policy`` is the trained ``GaussianPolicy``; one iteration is
``iteration(env, cost, states, policy, rng, settings)``, built from ``trajopt.fit_condition``,
``training_states``, ``policy_step``, ``trajectory_step``, ``policy_kl`` and ``trajopt.finish_condition``.
"""
from dataclasses import dataclass, replace

import numpy as np

from . import validate, mlp
from .kl_update import kl_update, neg_log_prob
from .linear_gaussian import LinearGaussianController
from .marginals import forward, state_factors
from .trajopt import _check_step, _loop, _start, finish_condition, fit_condition, kept


@dataclass(frozen=True, eq=False)
class LinearPolicy:
    """mu(o) = A o + b, fitted by weighted least squares (exact; for tests and small problems). A: (dU, dO), b: (dU,)."""

    A: np.ndarray
    b: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "A", validate.array("A", self.A, ndim=2))
        object.__setattr__(self, "b", validate.array("b", self.b, (self.A.shape[0],)))

    def __call__(self, X):
        return validate.array("X", X, (None, self.A.shape[1])) @ self.A.T + self.b

    def fit(self, X, U, W, rng=None, reg=1e-9):
        """argmin sum_n (A x_n + b - u_n)^T W_n (A x_n + b - u_n); X (M,dO), U (M,dU), W (M,dU,dU)."""
        X = validate.array("X", X, (None, self.A.shape[1]))
        U = validate.array("U", U, (len(X), self.A.shape[0]))
        W = validate.array("W", W, (len(X), U.shape[1], U.shape[1]))
        Z = np.concatenate([X, np.ones((len(X), 1))], axis=1)  # theta = [A b] (dU, dO+1), vec row-major
        dU, dZ = U.shape[1], Z.shape[1]
        H = np.einsum("nij,nk,nl->ikjl", W, Z, Z).reshape(dU * dZ, dU * dZ)
        g = np.einsum("nij,nj,nk->ik", W, U, Z).reshape(-1)
        theta = np.linalg.solve(H + reg * np.trace(H) / len(H) * np.eye(len(H)), g).reshape(dU, dZ)
        return LinearPolicy(theta[:, :-1], theta[:, -1])


@dataclass(frozen=True, eq=False)
class NetworkPolicy:
    """mu_theta(o) by an ``mlp.Network``, retrained (warm-started) at every policy step."""

    net: mlp.Network
    iterations: int = 2000
    batch_size: int = 25
    lr: float = 1e-3

    def __post_init__(self):
        if not isinstance(self.net, mlp.Network):
            raise TypeError(f"net must be an mlp.Network (mlp.init(dO, dU, rng)), got {type(self.net).__name__}")
        validate.count("iterations", self.iterations, 1), validate.count("batch_size", self.batch_size, 1)
        validate.positive("lr", self.lr)

    def __call__(self, X):
        return mlp.forward(self.net, X)

    def fit(self, X, U, W, rng):
        net, _ = mlp.train(mlp.rewhiten(self.net, X), X, U, W / np.mean(np.trace(W, axis1=1, axis2=2)),
                           iterations=self.iterations, batch_size=self.batch_size, rng=rng, lr=self.lr)
        return NetworkPolicy(net, self.iterations, self.batch_size, self.lr)


@dataclass(frozen=True, eq=False)
class GaussianPolicy:
    """pi(u|x) = N(mean(o(x)), Sigma_pi): what guided policy search trains and returns.

    mean: a ``LinearPolicy``, ``NetworkPolicy`` or anything with ``__call__(O) -> (n, dU)`` and
    ``fit(O, U, W, rng)``; Sigma_pi: (dU, dU) (None before the first policy step); observe: the
    policy's input o = observe(X) for states X (n, dX) -> (n, dO) (None: o = x).
    ``policy(X)`` is the mean action (n, dU); ``act(t, x, rng)`` samples u, as a controller does.
    """

    mean: object
    Sigma_pi: np.ndarray = None
    observe: object = None

    def __post_init__(self):
        if not (callable(self.mean) and hasattr(self.mean, "fit")):
            raise TypeError(f"policy must have __call__(X) and fit(X, U, W, rng), got {type(self.mean).__name__}")
        if self.observe is not None and not callable(self.observe):
            raise TypeError(f"observe must be a function of the states X (n, dX), got {type(self.observe).__name__}")
        if self.Sigma_pi is not None:
            object.__setattr__(self, "Sigma_pi", validate.array("Sigma_pi", self.Sigma_pi, ndim=2))
            object.__setattr__(self, "chol", validate.cholesky("Sigma_pi", self.Sigma_pi))

    def inputs(self, X):
        """The policy's input o(x) for states X (n, dX): (n, dO)."""
        X = validate.array("X", X, ndim=2)
        O = X if self.observe is None else np.asarray(self.observe(X), dtype=float)
        if O.ndim != 2 or len(O) != len(X):
            raise ValueError(f"observe must map states (n, dX) to inputs (n, dO); it mapped {X.shape} to {O.shape}")
        return O

    def __call__(self, X):
        return self.mean(self.inputs(X))

    def act(self, t, x, rng):
        if self.Sigma_pi is None:
            raise ValueError("Sigma_pi is None: the policy has not had a policy step yet")
        u = self(np.asarray(x, dtype=float)[None])[0]
        return u + self.chol @ validate.rng("rng", rng).standard_normal(len(u))


class DivergingMarginalError(ValueError):
    """The state marginal p(x_t) of a controller under fitted dynamics has stopped being a Gaussian
    one can sample: from step ``t`` on its covariance is not finite or not positive definite (the
    fitted F_t make the closed loop unstable and the covariance explodes until round-off breaks it).
    ``t``: the first such step; the steps before it are usable."""

    def __init__(self, t, message):
        super().__init__(message)
        self.t = t


def _draw(mu, L, noise):
    """mu_t + L_t z for every step and draw: mu (T, dX), L (T, dX, dX), noise z (T, n, dX) -> (T, n, dX)."""
    return mu[:, None] + np.einsum("tij,tnj->tni", L, noise)


def synthetic_states(controller, dynamics, n, rng):
    """States drawn from the marginals p(x_t) of ``controller`` under ``dynamics``: (T, n, dX).

    Raises ``DivergingMarginalError`` (a ValueError, the first bad step in ``.t``) when p(x_t)
    cannot be sampled; ``synthetic_or_real`` is what guided policy search uses then."""
    validate.rng("rng", rng)
    n = validate.count("n", n, 1)
    mu, L, t0, why = state_factors(controller, dynamics)
    if t0 < controller.T:
        raise DivergingMarginalError(t0, why + ": under these dynamics the controller's closed loop is "
                                     "unstable and p(x_t) cannot be sampled from that step on")
    return _draw(mu, L, rng.standard_normal((controller.T, n, controller.dX)))


def synthetic_or_real(controller, dynamics, real, n, rng):
    """n states per step from p(x_t) (as ``synthetic_states``), except that from the first step
    where p(x_t) has diverged on, the n states are drawn with replacement from that step's real states.

    real: (T, N, dX), the real samples' states. Returns (states (T, n, dX), the number of steps
    filled from the real states: 0 when p(x_t) is sound throughout). A diverging marginal comes
    from fitted dynamics whose closed loop is unstable (a poor local fit, e.g. at a contact); its
    draws, states of size 10^3 and more, would be fitted by the policy as if the trajectory went
    there. The real states are where it went."""
    validate.rng("rng", rng)
    n = validate.count("n", n, 1)
    real = _states("real", real, controller)
    mu, L, t0, _ = state_factors(controller, dynamics)
    noise = rng.standard_normal((controller.T, n, controller.dX))
    if t0 == controller.T:
        return _draw(mu, L, noise), 0
    head = _draw(mu[:t0], L, noise[:t0])
    pick = rng.integers(real.shape[1], size=(controller.T - t0, n))
    tail = real[np.arange(t0, controller.T)[:, None], pick]
    return np.concatenate([head, tail], axis=0), controller.T - t0


def _lam(lam, controllers):
    """Check lam: (I, T) >= 0 with a positive sum, for a non-empty list of controllers."""
    if not controllers:
        raise ValueError("controllers must hold at least one controller")
    lam = validate.array("lam", lam, (len(controllers), controllers[0].T))
    if np.any(lam < 0) or not lam.sum() > 0:
        raise ValueError("lam must be >= 0 with a positive sum (the multipliers lambda_it)")
    return lam


def policy_covariance(controllers, lam):
    """Sigma_pi = (sum_{i,t} lambda_it C_it^-1 / sum lambda)^-1: (dU, dU). lam: (I, T)."""
    lam = _lam(lam, list(controllers))
    P = sum(np.einsum("t,tij->ij", l, c.inv_C) for c, l in zip(controllers, lam))
    return np.linalg.inv(P / np.sum(lam))


def _states(name, states, controller):
    if not isinstance(controller, LinearGaussianController):
        raise TypeError(f"controller must be a LinearGaussianController, got {type(controller).__name__}")
    return validate.array(name, states, (controller.T, None, controller.dX))


def policy_kl(policy, Sigma_pi, controller, states):
    """E_{p(x_t)} KL(pi(u|x) || p(u|x)) per step, by averaging over states (T, M, dX): (T,).

    policy: the mean action as a function of the states, (n, dX) -> (n, dU); Sigma_pi: (dU, dU)
    positive definite.
    """
    states = _states("states", states, controller)
    Sigma_pi = validate.array("Sigma_pi", Sigma_pi, (controller.dU, controller.dU))
    validate.cholesky("Sigma_pi", Sigma_pi)
    diff = policy(states.reshape(-1, states.shape[-1])).reshape(*states.shape[:2], -1) \
        - (np.einsum("tux,tmx->tmu", controller.K, states) + controller.k[:, None])
    P = controller.inv_C
    _, logdet_pi = np.linalg.slogdet(Sigma_pi)
    return 0.5 * (np.einsum("tij,ji->t", P, Sigma_pi) - controller.dU + controller.logdet_C - logdet_pi
                  + np.einsum("tmi,tij,tmj->t", diff, P, diff) / states.shape[1])


def linearize(policy, states, reg=1e-6):
    """pi's mean fitted as K~_t x + k~_t over states (T, M, dX) of each step: (K~ (T,dU,dX), k~ (T,dU))."""
    states = validate.array("states", states, ndim=3)
    T, M, dX = states.shape
    U = policy(states.reshape(-1, dX)).reshape(T, M, -1)
    Z = np.concatenate([states, np.ones((T, M, 1))], axis=2)
    ZZ = np.einsum("tmi,tmj->tij", Z, Z)
    ridge = validate.positive("reg", reg) * np.einsum("tii->t", ZZ)[:, None, None] / (dX + 1) * np.eye(dX + 1)
    theta = np.linalg.solve(ZZ + ridge, np.einsum("tmi,tmu->tiu", Z, U))  # (T, dX+1, dU)
    return np.swapaxes(theta[:, :dX], 1, 2), theta[:, dX]


def policy_step(policy, controllers, states, lam, rng, observe=None):
    """Line 3 of Algorithm 1: the weighted regression on states[i] (T, M, dX) of each controller.

    policy: the mean model (``LinearPolicy``, ``NetworkPolicy``), fitted on the inputs
    ``observe(x)`` (None: x). Returns (new policy, Sigma_pi). Targets: each controller's mean
    action K x + k; weights lambda_it C_it^-1 (a sample's share of the KL objective).
    """
    controllers = list(controllers)
    lam = _lam(lam, controllers)
    if len(states) != len(controllers):
        raise ValueError(f"states ({len(states)}) and controllers ({len(controllers)}) must have the same length")
    pi = GaussianPolicy(policy, None, observe)
    X, U, W = [], [], []
    for i, (c, S, l) in enumerate(zip(controllers, states, lam)):
        S = _states(f"states[{i}]", S, c)
        X.append(S.reshape(-1, c.dX))
        U.append((np.einsum("tux,tmx->tmu", c.K, S) + c.k[:, None]).reshape(-1, c.dU))
        W.append(np.repeat(l[:, None, None] * c.inv_C, S.shape[1], axis=0))
    return policy.fit(pi.inputs(np.concatenate(X)), np.concatenate(U), np.concatenate(W), rng), \
        policy_covariance(controllers, lam)


def _training_states(controller, state, n_synthetic, rng):
    if state.fit is None:
        raise ValueError("state.fit is None: call trajopt.fit_condition first")
    real = np.swapaxes(state.fit.X, 0, 1)
    if n_synthetic <= 0:
        return real, 0
    synthetic, diverged = synthetic_or_real(controller, state.fit.dynamics, real, n_synthetic, rng)
    return np.concatenate([real, synthetic], axis=1), diverged


def training_states(controller, state, n_synthetic, rng):
    """The real samples' states (``state.fit.X``) and n_synthetic draws from p(x_t) of ``controller``
    under ``state.fit.dynamics``, per step: (T, N + n_synthetic, dX). From a step where p(x_t)
    diverges on, the draws are the real states resampled (``synthetic_or_real``)."""
    return _training_states(controller, state, n_synthetic, rng)[0]


def trajectory_step(policy, lam, state, states):
    """Line 4: the KL-constrained update of p_i (bound state.epsilon around the sampled controller
    state.controller, under state.fit) with the cost l - lambda_t log pi~(u|x) and entropy weight
    lambda_t (see the module docstring). policy: a ``GaussianPolicy``; lam: (T,); states: (T, M, dX)
    where pi is linearised. Returns ``kl_update``'s (controller, UpdateInfo)."""
    if not isinstance(policy, GaussianPolicy) or policy.Sigma_pi is None:
        raise TypeError("policy must be a GaussianPolicy with Sigma_pi (the result of a policy step)")
    if state.fit is None:
        raise ValueError("state.fit is None: call trajopt.fit_condition first")
    lam = validate.array("lam", lam, (state.controller.T,))
    K, k = linearize(policy, _states("states", states, state.controller))
    pi = LinearGaussianController(K, k, np.broadcast_to(policy.Sigma_pi, (len(k),) + policy.Sigma_pi.shape))
    return kl_update(state.controller, state.fit.dynamics, state.fit.cost + neg_log_prob(pi) * lam, state.epsilon,
                     eta=state.eta, nu=lam)


def iteration(env, cost, states, policy, rng, settings, it=0, conditions=None):
    """One iteration of Algorithm 1 for all conditions. Returns (new states, rows, new policy).

    states: one ``trajopt.ConditionState`` per condition (their ``lam`` None: ``settings.lam0``);
    policy: a ``GaussianPolicy``. Sample and fit each condition; ``settings.inner`` times a policy
    step and a trajectory step from the sampled controllers; then the dual step
    lambda_it += alpha KL_it, with the KL on fresh synthetic states of the updated controllers.
    Rows are ``trajopt.Row`` with ``policy_kl``, ``lam`` (the lambda the step used) and
    ``diverged_steps`` (how many steps' synthetic states were real ones: ``synthetic_or_real``).
    """
    if not isinstance(policy, GaussianPolicy):
        raise TypeError(f"policy must be a GaussianPolicy, got {type(policy).__name__}")
    _check_step(states, settings)
    conditions = range(len(states)) if conditions is None else conditions
    states = [fit_condition(env, cost, cond, s, rng, settings) for cond, s in zip(conditions, states)]
    lam = np.array([np.full(s.controller.T, settings.lam0) if s.lam is None else s.lam for s in states])
    current = [s.controller for s in states]
    diverged = np.zeros(len(states), dtype=int)
    for _ in range(settings.inner):
        X, d = zip(*[_training_states(c, s, settings.n_synthetic, rng) for c, s in zip(current, states)])
        diverged = np.maximum(diverged, d)
        mean, Sigma_pi = policy_step(policy.mean, current, X, lam, rng, policy.observe)
        policy = GaussianPolicy(mean, Sigma_pi, policy.observe)
        updates = [kept(s) if s.fit.diverged else trajectory_step(policy, l, s, x) for l, s, x in zip(lam, states, X)]
        current = [new for new, _ in updates]
    new_states, rows = [], []
    for cond, s, l, (new, info), d in zip(conditions, states, lam, updates, diverged):
        S, d_kl = synthetic_or_real(new, s.fit.dynamics, np.swapaxes(s.fit.X, 0, 1), max(settings.n_synthetic, 10), rng)
        kl = policy_kl(policy, policy.Sigma_pi, new, S)
        s, row = finish_condition(env, cond, s, new, info, it, settings)
        rows.append(replace(row, policy_kl=float(kl.sum()), lam=float(l.mean()),
                            diverged_steps=int(max(d, d_kl, row.diverged_steps))))
        new_states.append(replace(s, lam=l + settings.alpha * np.maximum(kl, 0.0)))
    return tuple(new_states), tuple(rows), policy


def train(env, cost, controllers, policy, settings, rng, conditions=None, observe=None, callback=None):
    """Algorithm 1; returns a ``trajopt.Result`` whose ``policy`` is the trained ``GaussianPolicy``.

    policy: the mean model to train (a ``LinearPolicy`` or ``NetworkPolicy``: ``__call__(O)`` and
    ``fit(O, U, W, rng)``), on the inputs ``observe(X)`` (states (n, dX) -> (n, dO); None: the
    state itself). The other arguments are those of ``minigps.trajopt.train``, with
    ``Settings.inner``, ``alpha``, ``lam0`` and ``n_synthetic`` in use; ``callback(iteration,
    result)`` likewise. History rows carry ``policy_kl`` and ``lam`` as well.
    """
    states, conditions = _start(env, cost, controllers, settings, rng, conditions, callback)
    pi = GaussianPolicy(policy, None, observe)
    try:
        u = np.asarray(pi(np.zeros((1, env.dX))))
    except ValueError as e:
        raise ValueError(f"policy cannot take the (observed) state: {e}") from None
    if u.shape != (1, env.dU):
        raise ValueError(f"policy maps one state to an action of shape {u.shape[1:]}, expected ({env.dU},)")
    return _loop(lambda it, states, pi: iteration(env, cost, states, pi, rng, settings, it, conditions),
                 states, pi, settings, callback)
