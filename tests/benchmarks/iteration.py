"""Time one learning iteration at the 7-DoF arm's sizes and print the figures.

dX = 39 (7 q, 7 qdot, 3 points x 3 velocities, 3 points x 3 errors, 7 previous torques),
dU = 7, T = 100, N = 5 samples per condition, 4 conditions, GMM prior over the last 20
trajectories. The samples come from a random time-varying linear system with two modes (a
stand-in for free space and contact), so the numbers measure computation only.

Run: python tests/benchmarks/iteration.py     (last line: iteration_s=<s> eta_passes_median=<n>)
"""
import os
import time

# One BLAS thread, as in the tests and notebooks (set OMP_NUM_THREADS to override): on 2 cores
# OpenBLAS's threads made this iteration several times slower (small matrices, many calls).
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from minigps import cost as costs  # noqa: E402 (after the thread setting)
from minigps import dynamics
from minigps.kl_update import kl_update
from minigps.linear_gaussian import LinearGaussianController
from minigps.marginals import expected_cost, forward

dX, dU, T, N, CONDITIONS, HISTORY = 39, 7, 100, 5, 4, 20


class Env:
    dX, dU, T, dt = dX, dU, T, 0.05
    index = {"q": slice(0, 7), "qdot": slice(7, 14), "point_vel": slice(14, 23), "point_err": slice(23, 32),
             "prev_u": slice(32, 39)}


def make_data(rng, n):
    """n rollouts of a random two-mode linear system under a random linear-Gaussian controller."""
    A = [np.eye(dX) + 0.02 * rng.standard_normal((dX, dX)) for _ in range(2)]
    B = [0.05 * rng.standard_normal((dX, dU)) for _ in range(2)]
    K = 0.01 * rng.standard_normal((dU, dX))
    X, U = np.empty((n, T, dX)), np.empty((n, T, dU))
    x = 0.1 * rng.standard_normal((n, dX))
    for t in range(T):
        u = x @ K.T + rng.standard_normal((n, dU))
        X[:, t], U[:, t] = x, u
        mode = (t > T // 2)
        x = x @ A[mode].T + u @ B[mode].T + 0.01 * rng.standard_normal((n, dX))
    return X, U


def iteration(cost, X_hist, U_hist, prev, rng, gmm=None, eta=1.0):
    """One condition's computation: GMM prior, dynamics fit, cost expansion, KL update. Returns timings."""
    X, U = X_hist[-N:], U_hist[-N:]
    t0 = time.perf_counter()
    prior = dynamics.fit_prior(X_hist, U_hist, rng, init=gmm)
    t1 = time.perf_counter()
    dyn = dynamics.fit_dynamics(X, U, prior)
    t2 = time.perf_counter()
    q = costs.expand(cost, X, U)
    t3 = time.perf_counter()
    new, info = kl_update(prev, dyn, q, epsilon=0.2 * T, eta=eta)
    expected_cost(*forward(new, dyn), q)
    t4 = time.perf_counter()
    info.em_iterations = prior.info["iterations"]
    return dict(gmm_prior=t1 - t0, dynamics_fit=t2 - t1, cost_expand=t3 - t2, kl_update=t4 - t3), prior, new, info


def main():
    rng = np.random.default_rng(0)
    cost = costs.manipulation_cost(Env())
    prev = LinearGaussianController.constant(T, np.zeros((dU, dX)), np.zeros(dU), np.eye(dU))
    cold, warm, passes = [], [], []
    for cond in range(CONDITIONS):
        X_all, U_all = make_data(rng, HISTORY + N)
        # the first iteration of a run: cold GMM (k-means++ seeding), eta starting at 1
        t_cold, prior, new, info = iteration(cost, X_all[:HISTORY], U_all[:HISTORY], prev, rng)
        # a later iteration: N new samples enter the window, GMM and eta warm-started (what train() does)
        t_warm, _, _, info2 = iteration(cost, X_all[N:], U_all[N:], new, rng, gmm=prior.gmm, eta=info.eta)
        cold.append(t_cold)
        warm.append(t_warm)
        passes += [info.passes, info2.passes]
        print(f"condition {cond}: cold " + ", ".join(f"{k} {v:.3f}" for k, v in t_cold.items())
              + f" ({info.passes} passes, {info.em_iterations} EM steps) | warm " + ", ".join(f"{k} {v:.3f}" for k, v in t_warm.items())
              + f" ({info2.passes} passes, {info2.em_iterations} EM steps, KL {info2.kl:.2f} for epsilon {info2.epsilon:.1f})")
    for name, rows in (("cold (first iteration)", cold), ("warm (later iterations)", warm)):
        total = sum(sum(r.values()) for r in rows)
        parts = ", ".join(f"{k} {np.mean([r[k] for r in rows]):.3f} s" for k in rows[0])
        print(f"{name}: per condition {parts}; one condition {total / CONDITIONS:.3f} s, all four {total:.3f} s")
    total = sum(sum(r.values()) for r in warm)
    print("targets: one condition < 0.5 s, all four < 2 s")
    print(f"iteration_s={total:.3f} eta_passes_median={np.median(passes):g}")


if __name__ == "__main__":
    main()
