"""Small linear-quadratic problems shared by the tests (no minigps internals used to build them)."""
import numpy as np

from minigps.linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from minigps.quadratic import QuadraticCost


def point_mass(T=40, dt=0.1, noise=1e-4, x0=(1.0, -0.5, 0.0, 0.0), sigma0=1e-3):
    """A 2D point mass, x = [position (2), velocity (2)], u = force (2)."""
    A = np.eye(4)
    A[0, 2] = A[1, 3] = dt
    B = np.zeros((4, 2))
    B[2, 0] = B[3, 1] = dt
    return LinearGaussianDynamics.time_invariant(
        T, A, B, noise=noise * np.eye(4), mu0=np.asarray(x0, float), Sigma0=sigma0 * np.eye(4))


def random_dynamics(rng, T=20, dX=4, dU=2, noise=1e-3):
    """Random time-varying dynamics close to the identity (so rollouts stay bounded)."""
    A = np.eye(dX) + 0.1 * rng.standard_normal((T - 1, dX, dX))
    B = 0.3 * rng.standard_normal((T - 1, dX, dU))
    F = np.concatenate([A, B], axis=2)
    f = 0.05 * rng.standard_normal((T - 1, dX))
    W = rng.standard_normal((T - 1, dX, dX))
    cov = noise * (W @ np.swapaxes(W, 1, 2) / dX + np.eye(dX))
    S0 = rng.standard_normal((dX, dX))
    return LinearGaussianDynamics(F, f, cov, rng.standard_normal(dX), 0.01 * (S0 @ S0.T / dX + np.eye(dX)))


def random_cost(rng, T=20, dX=4, dU=2, r=0.1):
    """A random convex quadratic cost with a target state per step."""
    dZ = dX + dU
    W = rng.standard_normal((T, dZ, dZ))
    C = W @ np.swapaxes(W, 1, 2) / dZ
    C[:, dX:, dX:] += r * np.eye(dU)
    z_star = rng.standard_normal((T, dZ))
    c = -np.einsum("tij,tj->ti", C, z_star)
    return QuadraticCost(C, c, np.zeros(T))


def random_controller(rng, T=20, dX=4, dU=2, scale=0.1, var=0.5):
    W = rng.standard_normal((T, dU, dU))
    C = var * (W @ np.swapaxes(W, 1, 2) / dU + np.eye(dU))
    return LinearGaussianController(scale * rng.standard_normal((T, dU, dX)), scale * rng.standard_normal((T, dU)), C)


def rollouts(controller, dynamics, n, rng):
    """Monte Carlo rollouts of a controller under linear-Gaussian dynamics: X (n,T,dX), U (n,T,dU)."""
    T, dX, dU = controller.T, controller.dX, controller.dU
    X, U = np.empty((n, T, dX)), np.empty((n, T, dU))
    L0 = np.linalg.cholesky(dynamics.Sigma0 + 1e-300 * np.eye(dX)) if np.any(dynamics.Sigma0) else np.zeros((dX, dX))
    x = dynamics.mu0 + rng.standard_normal((n, dX)) @ L0.T
    for t in range(T):
        u = x @ controller.K[t].T + controller.k[t] + rng.standard_normal((n, dU)) @ controller.chol_C[t].T
        X[:, t], U[:, t] = x, u
        if t < T - 1:
            w = np.linalg.eigh(dynamics.noise[t])
            Lw = w[1] * np.sqrt(np.maximum(w[0], 0))
            x = np.concatenate([x, u], 1) @ dynamics.F[t].T + dynamics.f[t] + rng.standard_normal((n, dX)) @ Lw.T
    return X, U
