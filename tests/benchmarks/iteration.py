"""Time one learning iteration at the 7-DoF arm's sizes, score the GMM prior, and print the figures.

dX = 39 (7 q, 7 qdot, 3 points x 3 velocities, 3 points x 3 errors, 7 previous torques),
dU = 7, T = 100, N = 5 samples per condition, 4 conditions, GMM prior over the last 20
trajectories, epsilon = 0.2 T. Each condition has its own system with 6 modes: piecewise-linear
dynamics that switch by region of the state (a stand-in for free space and contacts), which every
trajectory crosses in turn. "cold" is a run's first iteration (no previous GMM, eta from 1), "warm"
a later one: 5 of the 20 prior trajectories are new, GMM and eta start from the previous
iteration's, as ``trajopt.train`` does. ``baseline_prior.py`` (a frozen copy of the prior before
issue 8) runs the same iterations on the same samples in the same process.

Prior quality: the held-out one-step prediction error of the dynamics fitted to the newest 5
samples with the prior, as the mean squared error over 20 held-out rollouts relative to that of the
true model (the true noise, dX sigma^2): 1 is perfect. The same on recorded 2D peg rollouts with
contact (``peg_rollouts.npz``, made by ``record_peg.py``), where no true model exists, as the
fraction of each step's variance left unexplained (as in chapter 05).

Times are CPU times of this process (time.process_time): with one BLAS thread that is the
computation's own time, which other jobs on a shared machine inflate less than the wall clock.

Run: python tests/benchmarks/iteration.py     (the last line holds the figures)
"""
import os
import sys
import time

# One BLAS thread, as in the tests and notebooks (set OMP_NUM_THREADS to override): on 2 cores
# OpenBLAS's threads made this iteration several times slower (small matrices, many calls).
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import baseline_prior  # noqa: E402
from minigps import cost as costs  # noqa: E402 (after the thread setting)
from minigps import dynamics, gmm  # noqa: E402
from minigps.kl_update import kl_update  # noqa: E402
from minigps.linear_gaussian import LinearGaussianController  # noqa: E402
from minigps.marginals import expected_cost, forward  # noqa: E402

dX, dU, T, N, CONDITIONS, HISTORY, MODES, SIGMA = 39, 7, 100, 5, 4, 20, 6, 0.05
QUALITY_SYSTEMS = 8  # the prediction error is averaged over the 4 timed conditions' systems and 4 more
CODES = {"new": dynamics, "baseline": baseline_prior}


class Env:
    dX, dU, T, dt = dX, dU, T, 0.05
    index = {"q": slice(0, 7), "qdot": slice(7, 14), "point_vel": slice(14, 23), "point_err": slice(23, 32),
             "prev_u": slice(32, 39)}


def make_system(rng):
    """6 modes x' = A_m x + B_m u + c_m + N(0, SIGMA^2 I), the mode m set by x[0] in unit bins.

    x[0] (a position) advances by ~0.06 a step from -3, so a trajectory crosses the five
    boundaries -2, -1, 0, 1, 2 in turn, at times that differ between rollouts. The modes differ in
    everything: damping, coupling (a rotation), actuation gain (as a contact blocks some motion)."""
    A, B, c = [], [], []
    for m in range(MODES):
        G = rng.standard_normal((dX, dX))
        A.append((0.97 - 0.02 * m) * np.eye(dX) + 0.15 * (G - G.T) / np.sqrt(2 * dX))
        B.append((0.2 + 0.8 * rng.random()) * 0.1 * rng.standard_normal((dX, dU)))
        c.append(0.05 * rng.standard_normal(dX))
        A[m][0] = np.eye(dX)[0]
        B[m][0] = 0.005 * rng.standard_normal(dU)
        c[m][0] = 0.06
    return np.array(A), np.array(B), np.array(c)


def rollouts(rng, system, K, n):
    """n rollouts under the controller u_t = K x_t + N(0, I): X (n, T, dX), U (n, T, dU)."""
    A, B, c = system
    X, U = np.empty((n, T, dX)), np.empty((n, T, dU))
    x = 0.1 * rng.standard_normal((n, dX))
    x[:, 0] -= 3.0
    for t in range(T):
        u = x @ K.T + rng.standard_normal((n, dU))
        X[:, t], U[:, t] = x, u
        m = np.clip(np.floor(x[:, 0] + 3.0), 0, MODES - 1).astype(int)
        x = np.einsum("nij,nj->ni", A[m], x) + np.einsum("nij,nj->ni", B[m], u) + c[m] + SIGMA * rng.standard_normal((n, dX))
    return X, U


def one_step_mse(dyn, X, U):
    """Mean over held-out points of ||F_t z_t + f_t - x_{t+1}||^2."""
    pred = np.einsum("tij,ntj->nti", dyn.F, np.concatenate([X[:, :-1], U[:, :-1]], axis=2)) + dyn.f
    return float(((pred - X[:, 1:]) ** 2).sum(axis=2).mean())


def unexplained(dyn, X, U):
    """Fraction of the variance of x_{t+1} left unexplained, averaged over dimensions (chapter 05)."""
    pred = np.einsum("tij,ntj->nti", dyn.F, np.concatenate([X[:, :-1], U[:, :-1]], axis=2)) + dyn.f
    return float(np.mean(((pred - X[:, 1:]) ** 2).mean(axis=0).sum(axis=0) / X[:, 1:].var(axis=0).sum(axis=0)))


def iteration(code, cost, X_hist, U_hist, prev, rng, gmm=None, eta=1.0):
    """One condition's computation: GMM prior, dynamics fit, cost expansion, KL update."""
    X, U = X_hist[-N:], U_hist[-N:]
    t0 = time.process_time()
    prior = code.fit_prior(X_hist, U_hist, rng, init=gmm)
    t1 = time.process_time()
    dyn = code.fit_dynamics(X, U, prior)
    t2 = time.process_time()
    q = costs.expand(cost, X, U)
    t3 = time.process_time()
    new, info = kl_update(prev, dyn, q, epsilon=0.2 * T, eta=eta)
    expected_cost(*forward(new, dyn), q)
    t4 = time.process_time()
    info.em_iterations = prior.info["iterations"]
    times = dict(gmm_prior=t1 - t0, dynamics_fit=t2 - t1, cost_expand=t3 - t2, kl_update=t4 - t3)
    return times, prior, dyn, new, info


def em_step_cost(repeats=5):
    """One EM step (E and M) at D = 85, 2,000 points, 20 clusters, new and baseline, and a matmul's rate."""
    rng = np.random.default_rng(1)
    Dm, n, K = 85, 2000, 20
    A, B = rng.standard_normal((n, Dm)), rng.standard_normal((Dm, n))
    start = time.process_time()
    for _ in range(repeats):
        A @ B
    gflops = 2 * n * Dm * n * repeats / (time.process_time() - start) / 1e9
    Z = rng.standard_normal((n, Dm)) @ rng.standard_normal((Dm, Dm))
    g0, _ = gmm.fit_gmm(Z, K, rng, max_iter=2)
    b0 = baseline_prior.GMM(g0.weights, g0.means, g0.covariances)
    out = {}
    for name, fit, g in (("new", gmm.fit_gmm, g0), ("baseline", baseline_prior.fit_gmm, b0)):
        # the new fit_gmm(max_iter=k) does k (E, M) pairs, the baseline's k pairs and a last E-step:
        # one EM step is the difference between max_iter 2 and 1
        fit(Z, K, rng, max_iter=1, init=g)  # warm up
        two = min(_timed(lambda: fit(Z, K, rng, max_iter=2, init=g, tol=0.0)) for _ in range(repeats))
        one = min(_timed(lambda: fit(Z, K, rng, max_iter=1, init=g, tol=0.0)) for _ in range(repeats))
        out[name] = (two - one, one)
    R = gmm.responsibilities(g0, Z)
    owned = int((R > 1e-12 * R.max(axis=0)).sum())
    flop = em_flop(n, Dm, K, owned)
    print(f"one EM step at D = {Dm}, {n} points, {K} clusters: new {out['new'][0] * 1e3:.1f} ms, baseline "
          f"{out['baseline'][0] * 1e3:.1f} ms (a whole fit with max_iter=1: new {out['new'][1] * 1e3:.1f} ms, baseline "
          f"{out['baseline'][1] * 1e3:.1f} ms); its floating-point work {flop / 1e9:.2f} GFLOP, i.e. "
          f"{flop / out['new'][0] / 1e9:.1f} GFLOP/s, against {gflops:.1f} GFLOP/s for a one-thread "
          f"{n} x {Dm} x {n} matmul ({owned / n:.2f} clusters own a point, on average)")


def em_flop(n, D, K, owned):
    """Floating-point operations of one EM step of ``minigps.gmm`` (multiply and add counted apart).

    E-step: per cluster the whitened residuals of all points (n x D x D) and their squared norms,
    the K Cholesky factors (D^3 / 3) and triangular inverses (~D^3 as a solve); M-step: per
    cluster the weighted scatter of the points it owns (``owned`` (point, cluster) pairs in all,
    x D x D) and the means (K x n x D)."""
    return 2 * K * n * D * D + K * (D**3 / 3 + D**3) + 2 * owned * D * D + 2 * K * n * D


def _timed(f):
    t = time.process_time()
    f()
    return time.process_time() - t


def peg_quality():
    """Unexplained variance of the one-step prediction on recorded peg rollouts, for both codes."""
    data = np.load(os.path.join(os.path.dirname(os.path.abspath(__file__)), "peg_rollouts.npz"))
    out = {}
    for name, code in CODES.items():
        scores = []
        for seed in range(6):
            prior = code.fit_prior(data["prior_X"], data["prior_U"], np.random.default_rng(seed))
            scores.append(unexplained(code.fit_dynamics(data["X"], data["U"], prior), data["held_X"], data["held_U"]))
        out[name] = float(np.mean(scores))
    reg = unexplained(dynamics.fit_dynamics(data["X"], data["U"]), data["held_X"], data["held_U"])
    print(f"peg rollouts (dX {data['X'].shape[2]}, T {data['X'].shape[1]}, {data['contact'].mean():.0%} of states "
          f"in contact): unexplained variance, mean of 6 prior seeds: new {out['new']:.4f}, baseline "
          f"{out['baseline']:.4f} (regression without prior {reg:.3f})")
    return out


def main():
    cost = costs.manipulation_cost(Env())
    prev = LinearGaussianController.constant(T, np.zeros((dU, dX)), np.zeros(dU), np.eye(dU))
    rows = {name: {"cold": [], "warm": [], "passes": [], "error": []} for name in CODES}
    for cond in range(CONDITIONS):
        rng = np.random.default_rng([cond, 0])
        system = make_system(rng)
        K = 0.01 * rng.standard_normal((dU, dX))
        X_all, U_all = rollouts(rng, system, K, HISTORY + N)
        held = rollouts(rng, system, K, 20)
        truth = dX * SIGMA**2
        for name, code in CODES.items():
            r, line = rows[name], []
            rng = np.random.default_rng([cond, 1])
            # the first iteration of a run: cold GMM (k-means++ seeding), eta starting at 1
            t_cold, prior, dyn_c, new, info = iteration(code, cost, X_all[:HISTORY], U_all[:HISTORY], prev, rng)
            # a later iteration: N new samples enter the window, GMM and eta warm-started
            t_warm, _, dyn_w, _, info2 = iteration(code, cost, X_all[N:], U_all[N:], new, rng, gmm=prior.gmm,
                                                   eta=info.eta)
            r["cold"].append(t_cold)
            r["warm"].append(t_warm)
            r["passes"] += [info.passes, info2.passes]
            r["error"].append(one_step_mse(dyn_w, *held) / truth)
            for label, t, i in (("cold", t_cold, info), ("warm", t_warm, info2)):
                line.append(f"{label} " + ", ".join(f"{k} {v:.3f}" for k, v in t.items())
                            + f" ({i.passes} passes, {i.em_iterations} EM steps)")
            print(f"condition {cond} {name:8s}: " + " | ".join(line)
                  + f"; prediction error cold {one_step_mse(dyn_c, *held) / truth:.3f}, warm {r['error'][-1]:.3f}")
    for name, r in rows.items():
        for label in ("cold", "warm"):
            parts = ", ".join(f"{k} {np.mean([t[k] for t in r[label]]):.3f} s" for k in r[label][0])
            total = sum(sum(t.values()) for t in r[label])
            print(f"{name:8s} {label}: per condition {parts}; one condition {total / CONDITIONS:.3f} s")
    for cond in range(CONDITIONS, QUALITY_SYSTEMS):  # more systems for the prediction error, untimed
        rng = np.random.default_rng([cond, 0])
        system = make_system(rng)
        K = 0.01 * rng.standard_normal((dU, dX))
        X_all, U_all = rollouts(rng, system, K, HISTORY + N)
        held = rollouts(rng, system, K, 20)
        for name, code in CODES.items():
            rng = np.random.default_rng([cond, 1])
            prior = code.fit_prior(X_all[:HISTORY], U_all[:HISTORY], rng)
            prior = code.fit_prior(X_all[N:], U_all[N:], rng, init=prior.gmm)
            rows[name]["error"].append(one_step_mse(code.fit_dynamics(X_all[-N:], U_all[-N:], prior), *held) / (dX * SIGMA**2))
    print("prediction error per system (warm fit, / true noise): " + "; ".join(
        f"{name} " + " ".join(f"{e:.2f}" for e in r["error"]) for name, r in rows.items()))
    em_step_cost()
    peg = peg_quality()
    per = {name: {label: sum(sum(t.values()) for t in r[label]) / CONDITIONS for label in ("cold", "warm")}
           for name, r in rows.items()}
    err = {name: float(np.mean(r["error"])) for name, r in rows.items()}
    print(f"6-mode systems, held-out one-step error / true noise (warm fit, mean of {QUALITY_SYSTEMS}): "
          f"new {err['new']:.4f}, baseline {err['baseline']:.4f}; peg unexplained variance new {peg['new']:.4f}, "
          f"baseline {peg['baseline']:.4f}")
    print("targets: warm <= 0.2 s and cold <= 0.4 s per condition; prediction errors no worse than the baseline's")
    print(f"iteration_s={per['new']['warm'] * CONDITIONS:.3f} eta_passes_median={np.median(rows['new']['passes']):g} "
          f"warm_s={per['new']['warm']:.3f} cold_s={per['new']['cold']:.3f} prediction_error={err['new']:.4f} "
          f"baseline_warm_s={per['baseline']['warm']:.3f}")


if __name__ == "__main__":
    main()
