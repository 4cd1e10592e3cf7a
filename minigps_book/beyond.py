"""The settings chapter 15's stored studies share, for the chapter to show and use.

The studies keep them in ``minigps_book.studies._beyond`` and ``_gps2d`` (private: the studies'
source hash covers those files, so nothing else should import them); this module is their public
face: the model-free baseline's (CEM) population, elite, knots and budget, and the 2D region's
peg world with one start per target (``environment``).
"""
from minigps_book.studies._beyond import BUDGET, ELITE, KNOTS_2D, KNOTS_ARM, POPULATION
from minigps_book.studies._gps2d import environment

__all__ = ["BUDGET", "ELITE", "KNOTS_2D", "KNOTS_ARM", "POPULATION", "environment"]
