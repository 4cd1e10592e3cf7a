"""Record the 2D peg rollouts the prior-quality benchmark uses: tests/benchmarks/peg_rollouts.npz.

A learning run on PegInSlot (minigps_worlds.learn, seed 0) keeps the controller of every
iteration; the rollouts of the later ones touch the slot's chamfer and walls (contact). Stored:
- prior_X, prior_U: 20 rollouts, 5 from each of the controllers of iterations 1..4 (the
  prior's window: the current iteration and the three before it);
- X, U: 5 rollouts of the controller of iteration 4, mid-learning: free motion, then contact
  with the chamfer and the slot (the samples the dynamics are fitted to);
- held_X, held_U: 20 more rollouts of that controller (held out, for the prediction error);
- contact: (45, T) whether the peg touches the fixture (prior, then fit, then held-out rollouts).
Run: python tests/benchmarks/record_peg.py   (about half a minute; the file is ~1 MB)
"""
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from minigps_worlds import PegInSlot, learn, rollout  # noqa: E402


def main():
    env = PegInSlot()
    kept = []
    learn(env, np.random.default_rng(0), iterations=8, n_samples=3, callback=lambda it, result: kept.append(result.controllers[0]))
    rng = np.random.default_rng(1)
    runs, contact = [], []

    def record(controller, n):
        for _ in range(n):
            X, U = [], []
            x = env.reset(0, rng)
            touch = []
            for t in range(env.T):
                u = controller.act(t, x, rng)
                X.append(x)
                U.append(u)
                touch.append(len(env.contacts()) > 0)
                if t < env.T - 1:
                    x = env.step(u)
            runs.append((np.array(X), np.array(U)))
            contact.append(touch)

    for controller in kept[1:5]:
        record(controller, 5)
    record(kept[4], 25)
    X, U = (np.array(a) for a in zip(*runs))
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "peg_rollouts.npz")
    np.savez_compressed(path, prior_X=X[:20], prior_U=U[:20], X=X[20:25], U=U[20:25], held_X=X[25:],
                        held_U=U[25:], contact=np.array(contact))
    print(f"{path}: dX {env.dX}, dU {env.dU}, T {env.T}, {len(X)} rollouts, "
          f"{np.mean(contact):.0%} of the states in contact, {os.path.getsize(path) / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
