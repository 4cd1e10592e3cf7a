"""Trajectory distributions of a linear-Gaussian controller under linear-Gaussian dynamics.

Under linear dynamics the state-action marginals p(x_t, u_t) are Gaussian (Section IV-C), which
gives the expected cost in closed form under a quadratic cost model, and the KL divergence
between two controllers' trajectory distributions that share the dynamics.
"""
import numpy as np

from . import validate
from .linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from .quadratic import QuadraticCost


def _check_pair(controller, dynamics, name="controller"):
    if not isinstance(controller, LinearGaussianController):
        raise TypeError(f"{name} must be a LinearGaussianController, got {type(controller).__name__}")
    if not isinstance(dynamics, LinearGaussianDynamics):
        raise TypeError(f"dynamics must be a LinearGaussianDynamics, got {type(dynamics).__name__}")
    if (controller.T, controller.dX, controller.dU) != (dynamics.T, dynamics.dX, dynamics.dU):
        raise ValueError(
            f"{name} (T, dX, dU) = {(controller.T, controller.dX, controller.dU)} does not match "
            f"dynamics {(dynamics.T, dynamics.dX, dynamics.dU)}")


def forward(controller, dynamics):
    """The forward pass: Gaussian marginals p(x_t, u_t) = N(mu_t, Sigma_t).

    Returns mu: (T, dX+dU) and Sigma: (T, dX+dU, dX+dU), from
    u_t | x_t ~ N(K_t x_t + k_t, C_t) and x_{t+1} ~ N(F_t z_t + f_t, noise_t), x_0 ~ N(mu0, Sigma0).
    """
    _check_pair(controller, dynamics)
    T, dX, dU = controller.T, controller.dX, controller.dU
    mu, Sigma = np.empty((T, dX + dU)), np.empty((T, dX + dU, dX + dU))
    mx, Sx = dynamics.mu0, dynamics.Sigma0
    for t in range(T):
        K = controller.K[t]
        SxK = Sx @ K.T
        mu[t] = np.concatenate([mx, K @ mx + controller.k[t]])
        Sigma[t] = np.block([[Sx, SxK], [SxK.T, K @ SxK + controller.C[t]]])
        if t < T - 1:
            F = dynamics.F[t]
            mx = F @ mu[t] + dynamics.f[t]
            Sx = F @ Sigma[t] @ F.T + dynamics.noise[t]
            Sx = 0.5 * (Sx + Sx.T)
    return mu, Sigma


def expected_cost(mu, Sigma, cost):
    """E[l_t(z_t)] under z_t ~ N(mu_t, Sigma_t) for a quadratic cost: (T,).

    E[1/2 z^T C z + c^T z + c0] = 1/2 tr(C Sigma) + l(mu). Sum it for the trajectory's cost.
    mu: (T, dZ), Sigma: (T, dZ, dZ) (only its symmetric part matters; negative variances raise),
    cost: QuadraticCost.
    """
    if not isinstance(cost, QuadraticCost):
        raise TypeError(f"cost must be a QuadraticCost, got {type(cost).__name__}")
    mu, Sigma = validate.array("mu", mu, cost.c.shape), validate.array("Sigma", Sigma, cost.C.shape)
    var = np.diagonal(Sigma, axis1=1, axis2=2)
    if np.any(var < -1e-8 * (var.max(axis=1, keepdims=True) + mu**2)):  # cheap: Sigma is usually forward's
        raise ValueError("Sigma must be a covariance: its diagonal (the variances) has negative entries")
    return 0.5 * np.einsum("tij,tji->t", cost.C, Sigma) + cost(mu)


def kl_divergence(new, old, dynamics):
    """KL(p(tau) || p_old(tau)) for two controllers that share ``dynamics``, per step: (T,).

    With shared dynamics the trajectory KL is sum_t E_{p(x_t)} KL(p(u_t|x_t) || p_old(u_t|x_t)),
    and each term is, with P = C_old^-1, dK = K - K_old, dk = k - k_old, x_t ~ N(m, S):
    1/2 [tr(P C) - dU + log|C_old| - log|C| + (dK m + dk)^T P (dK m + dk) + tr(dK^T P dK S)].
    Negative values at rounding level (1e-6 of the terms' magnitudes) become 0; a clearly
    negative one (a sign error, an inconsistent controller) raises ``ValueError``.
    """
    _check_pair(new, dynamics, "new")
    _check_pair(old, dynamics, "old")
    mu, Sigma = forward(new, dynamics)
    dX = new.dX
    m, S = mu[:, :dX], Sigma[:, :dX, :dX]
    P = old.inv_C
    dK, dk = new.K - old.K, new.k - old.k
    dm = np.einsum("tij,tj->ti", dK, m) + dk
    terms = (np.einsum("tij,tji->t", P, new.C), -new.dU, old.logdet_C, -new.logdet_C,
             np.einsum("ti,tij,tj->t", dm, P, dm), np.einsum("tji,tjk,tki->t", dK, P, dK @ S))
    kl = 0.5 * sum(terms)
    rounding = 1e-6 * sum(np.abs(a) for a in terms)  # relative to the terms that cancel
    if np.any(kl < -rounding):
        t = int(np.argmax(kl < -rounding))
        raise ValueError(f"KL(new || old) = {kl[t]:.3g} < 0 at t={t}, beyond rounding: new or old is inconsistent "
                         "(a covariance and its cached inverse or log-determinant disagree)")
    return np.maximum(kl, 0.0)


def state_factors(controller, dynamics, marginals=None):
    """The state marginals p(x_t) as ``forward`` gives them, ready to sample: mean mu (T, dX) and the Cholesky factors L (t0, dX, dX) of its covariance (plus
    1e-10 I) for the steps before t0, the first step where the covariance is not finite or not
    positive definite (t0 = T when there is none), and a description of that step ('' if none).
    marginals: ``forward(controller, dynamics)`` if already computed (it is not recomputed).

    Under fitted dynamics whose closed loop is unstable the covariance grows geometrically until its
    round-off has negative eigenvalues: t0 < T says p(x_t) has diverged there."""
    dX, T = controller.dX, controller.T
    if marginals is None:
        mu, Sigma = forward(controller, dynamics)
    else:  # not finite-checked: a diverged marginal is what this function reports
        mu, Sigma = (np.asarray(a, dtype=float) for a in marginals)
        D = dX + controller.dU
        if mu.shape != (T, D) or Sigma.shape != (T, D, D):
            raise ValueError(f"marginals must be forward's (mu (T, dX+dU), Sigma (T, dX+dU, dX+dU)) = "
                             f"(({T}, {D}), ({T}, {D}, {D})), got {mu.shape} and {Sigma.shape}")
    S = Sigma[:, :dX, :dX] + 1e-10 * np.eye(dX)
    mu = mu[:, :dX]
    if np.all(np.isfinite(S)):
        try:
            return mu, np.linalg.cholesky(S), T, ""
        except np.linalg.LinAlgError:
            pass
    L = np.zeros_like(S)
    for t in range(T):  # the first step that cannot be factored
        try:
            if not np.all(np.isfinite(S[t])):
                raise np.linalg.LinAlgError("non-finite covariance")
            L[t] = np.linalg.cholesky(S[t])
        except np.linalg.LinAlgError:
            size = (f"largest covariance eigenvalue {np.max(np.linalg.eigvalsh(S[t])):.2g}, |mu_t| "
                    f"{np.linalg.norm(mu[t]):.2g}") if np.isfinite(S[t]).all() and np.isfinite(mu[t]).all() \
                else "non-finite mean or covariance"
            return mu, L[:t], t, f"the state marginal p(x_t) diverges at t={t} ({size})"
    raise AssertionError("the batched Cholesky factorization failed but no single step did")
