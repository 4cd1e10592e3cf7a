"""Time one T = 100 rollout per scene of the MuJoCo arm (minigps_worlds.arm7) and print the figures.

Per scene (Table I's and the five tasks of minigps_worlds.arm7.tasks): the rollout of the motion
that succeeds (``tasks.scripted``: the kinematic baseline where a straight descent does, else the
scripted path: approach in free space, then insertion contact) and a start-controller rollout
(free space), each the best of 3 runs, plus the model build (compile and IK) once. Targets:
under 50 ms per rollout (under 150 ms for a scene that needs a smaller timestep). Times are CPU time of this process (what a rollout costs on an idle core); the wall
time beside it grows with the load of a shared machine. The last line's maximum is CPU time.

Run: python tests/benchmarks/arm.py     (last line: scenes=<n> rollout_ms_max=<ms>)
"""
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from minigps_worlds.arm7 import SCENES, ArmEnv, rollout, start_controller  # noqa: E402
from minigps_worlds.arm7.tasks import scripted  # noqa: E402


def best_ms(f, repeats=3):
    """(CPU ms, wall ms) of the fastest of ``repeats`` calls (by CPU time)."""
    times = []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        f()
        times.append((time.process_time() - c0, time.perf_counter() - t0))
    cpu, wall = min(times)
    return 1e3 * cpu, 1e3 * wall


def main():
    worst = 0.0
    for name in SCENES:
        t0 = time.perf_counter()
        env = ArmEnv(name, T=100)
        build = 1e3 * (time.perf_counter() - t0)
        base = scripted(env, 0)
        hold = start_controller(env, beta=0.05)
        cpu_base, wall_base = best_ms(lambda: rollout(env, base, 0, np.random.default_rng(0)))
        cpu_free, wall_free = best_ms(lambda: rollout(env, hold, 0, np.random.default_rng(0)))
        steps = env.substeps * (env.T - 1)
        worst = max(worst, cpu_base, cpu_free)
        print(f"{name:>9}: success-motion rollout {cpu_base:6.1f} ms CPU ({wall_base:6.1f} wall), start-controller rollout "
              f"{cpu_free:6.1f} ms CPU ({wall_free:6.1f} wall); {steps} MuJoCo steps of "
              f"{env.model.opt.timestep * 1e3:.1f} ms; build {build:.0f} ms")
    print(f"scenes={len(SCENES)} rollout_ms_max={worst:.1f}")


if __name__ == "__main__":
    main()
