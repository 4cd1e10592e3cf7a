"""Helpers for the minigps book's notebooks (not part of the algorithm library).

``minigps`` never imports this package. The notebooks use :func:`check` in their exercise
check cells and :func:`choose` to carry on with the reference implementation when an exercise
is not solved yet; :func:`stored` loads a study stored in ``results/`` (see ``book/study.py``),
:func:`live` runs its reduced version and :func:`assert_within` compares the two;
:func:`wilson` and :func:`rate` give a success rate's 95 % interval, :func:`over_seeds` and
:func:`seeds_rate` a mean rate's over training seeds (the seed, not the trial, as the unit).

MuJoCo prints its C-level warnings straight to the process's output (for instance "EPA: out of
memory for faces on expanding polytope": a penetration-depth search that ran out of its face
budget and kept its best estimate, on some contacts of some CPU types). In a notebook the kernel
forwards such output to whichever cell runs when it flushes, so it lands in a cell that did not
cause it and breaks nbval on one machine but not on another. Importing this package routes them
to :data:`mujoco_warnings` (a ``collections.Counter`` of the messages) instead: inspect it after a
run to see what MuJoCo said.
"""
from collections import Counter
from .studies import assert_within, live, stored
from .intervals import distinguishable, over_seeds, rate, seeds_rate, wilson
from .checks import CHECK_LABEL, Args, Case, Verdict, check, choose, describe, evaluate, seeded, strict_mode

mujoco_warnings = Counter()


def _route_mujoco_warnings():
    try:
        import minigps_worlds.arm7  # noqa: F401  (first: on a headless machine it picks EGL before MuJoCo loads)
        import mujoco
    except ImportError:  # the 2D chapters need no MuJoCo
        return
    mujoco.set_mju_user_warning(lambda message: mujoco_warnings.update([str(message).strip()]))


_route_mujoco_warnings()

__all__ = ["CHECK_LABEL", "Args", "Case", "Verdict", "assert_within", "check", "choose", "describe",
           "distinguishable", "evaluate", "live", "over_seeds", "rate", "seeded", "seeds_rate", "stored",
           "strict_mode", "wilson", "mujoco_warnings"]
