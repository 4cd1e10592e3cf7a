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
"""
from dataclasses import dataclass, field

import numpy as np

from . import validate, mlp
from .kl_update import kl_update, neg_log_prob
from .linear_gaussian import LinearGaussianController
from .marginals import forward
from .trajopt import History, finish_condition, fit_condition, setup


@dataclass(frozen=True, eq=False)
class LinearPolicy:
    """mu(x) = A x + b, fitted by weighted least squares (exact; for tests and small problems)."""

    A: np.ndarray
    b: np.ndarray

    def __call__(self, X):
        return np.asarray(X, dtype=float) @ self.A.T + self.b

    def fit(self, X, U, W, rng=None, reg=1e-9):
        """argmin sum_n (A x_n + b - u_n)^T W_n (A x_n + b - u_n); X (M,dX), U (M,dU), W (M,dU,dU)."""
        Z = np.concatenate([X, np.ones((len(X), 1))], axis=1)  # theta = [A b] (dU, dX+1), vec row-major
        dU, dZ = U.shape[1], Z.shape[1]
        H = np.einsum("nij,nk,nl->ikjl", W, Z, Z).reshape(dU * dZ, dU * dZ)
        g = np.einsum("nij,nj,nk->ik", W, U, Z).reshape(-1)
        theta = np.linalg.solve(H + reg * np.trace(H) / len(H) * np.eye(len(H)), g).reshape(dU, dZ)
        return LinearPolicy(theta[:, :-1], theta[:, -1])


@dataclass(frozen=True, eq=False)
class NetworkPolicy:
    """mu_theta(x) by an ``mlp.Network``, retrained (warm-started) at every policy step."""

    net: mlp.Network
    iterations: int = 2000
    batch_size: int = 25
    lr: float = 1e-3

    def __call__(self, X):
        return mlp.forward(self.net, X)

    def fit(self, X, U, W, rng):
        net, _ = mlp.train(mlp.rewhiten(self.net, X), X, U, W / np.mean(np.trace(W, axis1=1, axis2=2)),
                           iterations=self.iterations, batch_size=self.batch_size, rng=rng, lr=self.lr)
        return NetworkPolicy(net, self.iterations, self.batch_size, self.lr)


def synthetic_states(controller, dynamics, n, rng):
    """States drawn from the marginals p(x_t) of ``controller`` under ``dynamics``: (T, n, dX)."""
    validate.rng("rng", rng)
    mu, Sigma = forward(controller, dynamics)
    dX = controller.dX
    L = np.linalg.cholesky(Sigma[:, :dX, :dX] + 1e-10 * np.eye(dX))
    return mu[:, None, :dX] + np.einsum("tij,tnj->tni", L, rng.standard_normal((controller.T, n, dX)))


def policy_covariance(controllers, lam):
    """Sigma_pi = (sum_{i,t} lambda_it C_it^-1 / sum lambda)^-1: (dU, dU). lam: (I, T)."""
    P = sum(np.einsum("t,tij->ij", l, c.inv_C) for c, l in zip(controllers, lam))
    return np.linalg.inv(P / np.sum(lam))


def policy_kl(policy, Sigma_pi, controller, states):
    """E_{p(x_t)} KL(pi(u|x) || p(u|x)) per step, by averaging over states (T, M, dX): (T,)."""
    diff = policy(states.reshape(-1, states.shape[-1])).reshape(*states.shape[:2], -1) \
        - (np.einsum("tux,tmx->tmu", controller.K, states) + controller.k[:, None])
    P = controller.inv_C
    _, logdet_pi = np.linalg.slogdet(Sigma_pi)
    return 0.5 * (np.einsum("tij,ji->t", P, Sigma_pi) - controller.dU + controller.logdet_C - logdet_pi
                  + np.einsum("tmi,tij,tmj->t", diff, P, diff) / states.shape[1])


def linearize(policy, states, reg=1e-6):
    """pi's mean fitted as K~_t x + k~_t over states (T, M, dX) of each step: (K~ (T,dU,dX), k~ (T,dU))."""
    T, M, dX = states.shape
    U = policy(states.reshape(-1, dX)).reshape(T, M, -1)
    Z = np.concatenate([states, np.ones((T, M, 1))], axis=2)
    ZZ = np.einsum("tmi,tmj->tij", Z, Z)
    ridge = reg * np.einsum("tii->t", ZZ)[:, None, None] / (dX + 1) * np.eye(dX + 1)
    theta = np.linalg.solve(ZZ + ridge, np.einsum("tmi,tmu->tiu", Z, U))  # (T, dX+1, dU)
    return np.swapaxes(theta[:, :dX], 1, 2), theta[:, dX]


@dataclass
class GPSState:
    """The policy and the dual variables lambda: (I, T)."""

    policy: object
    Sigma_pi: np.ndarray
    lam: np.ndarray
    history: History = field(default_factory=History)


def policy_step(policy, controllers, states, lam, rng):
    """Line 3 of Algorithm 1: the weighted regression on states (I, T, M, dX) of the controllers.

    Returns (new policy, Sigma_pi). Targets: each controller's mean action K x + k; weights
    lambda_it C_it^-1 (a sample's share of the KL objective).
    """
    X, U, W = [], [], []
    for c, S, l in zip(controllers, states, lam):
        M = S.shape[1]
        X.append(S.reshape(-1, c.dX))
        U.append((np.einsum("tux,tmx->tmu", c.K, S) + c.k[:, None]).reshape(-1, c.dU))
        W.append(np.repeat(l[:, None, None] * c.inv_C, M, axis=0))
    return policy.fit(np.concatenate(X), np.concatenate(U), np.concatenate(W), rng), policy_covariance(controllers, lam)


def train(env, cost, controllers, policy, iterations, rng, conditions=None, inner=2, alpha=1.0, lam0=1e-2,
          n_synthetic=50, epsilon=1.0, n_samples=5, adaptive_epsilon=True, adaptive_samples=True, eps_min=None,
          eps_max=None, n_min=2, n_max=20, prior_trajectories=20, prior_options=None, callback=None):
    """Algorithm 1. Returns (GPSState with the trained policy, controllers).

    policy: a ``LinearPolicy`` or ``NetworkPolicy`` (anything with ``__call__(X)`` and
    ``fit(X, U, W, rng)``); inner: policy/trajectory alternations per dual step; alpha: the dual
    step size (cost units per nat); lam0: the initial lambda; n_synthetic: synthetic states per
    controller and time step (Section V-B: 50), added to the real samples' states (0 = real
    samples only). The other arguments are those of ``minigps.trajopt.train``. History rows carry
    ``policy_kl`` (sum over t of the paper's KL) and ``lambda`` (mean over t) as well.
    ``callback(iteration, gps_state, controllers)`` runs after each iteration; returning True stops
    the run there.
    """
    settings, states, conditions = setup(controllers, rng, conditions, epsilon, n_samples, adaptive_epsilon,
                                         adaptive_samples, eps_min, eps_max, n_min, n_max, prior_trajectories,
                                         prior_options)
    alpha, lam0 = validate.positive("alpha", alpha, allow_zero=True), validate.positive("lam0", lam0)
    T = states[0].controller.T
    gps = GPSState(policy, None, np.full((len(states), T), lam0))
    for it in range(int(iterations)):
        for cond, s in zip(conditions, states):
            fit_condition(env, cost, cond, s, rng, settings)
        current = [s.controller for s in states]
        for _ in range(max(1, int(inner))):
            X = [_training_states(c, s, n_synthetic, rng) for c, s in zip(current, states)]
            gps.policy, gps.Sigma_pi = policy_step(gps.policy, current, X, gps.lam, rng)
            updates = [_trajectory_step(gps, i, s, x) for i, (s, x) in enumerate(zip(states, X))]
            current = [new for new, _ in updates]
        for i, (cond, s, (new, info)) in enumerate(zip(conditions, states, updates)):
            kl = policy_kl(gps.policy, gps.Sigma_pi, new, synthetic_states(new, s.fit["dynamics"], max(n_synthetic, 10), rng))
            row = finish_condition(env, cond, s, new, info, it, settings)
            row.update(policy_kl=float(kl.sum()), **{"lambda": float(gps.lam[i].mean())})
            gps.history.rows.append(row)
            gps.lam[i] += alpha * np.maximum(kl, 0.0)
        if callback is not None and callback(it, gps, [s.controller for s in states]) is True:
            break
    return gps, [s.controller for s in states]


def _training_states(controller, s, n_synthetic, rng):
    """The real samples' states and n_synthetic draws from p(x_t) per step: (T, N + n_synthetic, dX)."""
    real = np.swapaxes(s.fit["X"], 0, 1)
    if n_synthetic <= 0:
        return real
    return np.concatenate([real, synthetic_states(controller, s.fit["dynamics"], n_synthetic, rng)], axis=1)


def _trajectory_step(gps, i, s, states):
    """Line 4: the KL-constrained update of p_i (bound epsilon around the sampled controller) with
    the cost l - lambda_t log pi~(u|x) and entropy weight lambda_t (see the module docstring)."""
    K, k = linearize(gps.policy, states)
    pi = LinearGaussianController(K, k, np.broadcast_to(gps.Sigma_pi, (len(k),) + gps.Sigma_pi.shape))
    lam = gps.lam[i]
    return kl_update(s.controller, s.fit["dynamics"], s.fit["cost"] + neg_log_prob(pi) * lam, s.epsilon,
                     eta=s.eta, nu=lam)
