"""Helpers for the minigps book's notebooks (not part of the algorithm library).

``minigps`` never imports this package. The notebooks use :func:`check` in their exercise
check cells and :func:`choose` to carry on with the reference implementation when an exercise
is not solved yet; :func:`stored` loads a study stored in ``results/`` (see ``book/study.py``),
:func:`live` runs its reduced version and :func:`assert_within` compares the two;
:func:`wilson` and :func:`rate` give a success rate's 95 % interval, :func:`over_seeds` and
:func:`seeds_rate` a mean rate's over training seeds (the seed, not the trial, as the unit).
"""
from .studies import assert_within, live, stored
from .intervals import distinguishable, over_seeds, rate, seeds_rate, wilson
from .checks import CHECK_LABEL, Args, Case, Verdict, check, choose, describe, evaluate, seeded, strict_mode

__all__ = ["CHECK_LABEL", "Args", "Case", "Verdict", "assert_within", "check", "choose", "describe",
           "distinguishable", "evaluate", "live", "over_seeds", "rate", "seeded", "seeds_rate", "stored",
           "strict_mode", "wilson"]
