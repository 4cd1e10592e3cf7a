"""Helpers for the minigps book's notebooks (not part of the algorithm library).

``minigps`` never imports this package. The notebooks use :func:`check` in their exercise
check cells and :func:`choose` to carry on with the reference implementation when an exercise
is not solved yet.
"""
from .checks import Args, Verdict, check, choose, evaluate, seeded, strict_mode

__all__ = ["Args", "Verdict", "check", "choose", "evaluate", "seeded", "strict_mode"]
