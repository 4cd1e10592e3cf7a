"""minigps: guided policy search for contact-rich manipulation (Levine, Wagener, Abbeel 2015), in NumPy.

Modules follow the paper: ``lqr``, ``marginals`` and ``kl_update`` (Section IV-A), ``gmm`` and
``dynamics`` (IV-B), ``adaptive`` (IV-C), ``cost`` (VI), ``trajopt`` (the loop of Section IV),
``mlp`` (the policy network) and ``gps`` (Section V, Algorithm 1).
"""
from . import (adaptive, cost, dynamics, gmm, gps, kl_update, linear_gaussian, lqr, marginals, mlp, quadratic,
               trajopt, validate)
from .linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from .quadratic import QuadraticCost

__all__ = ["adaptive", "cost", "dynamics", "gmm", "gps", "kl_update", "linear_gaussian", "lqr", "marginals", "mlp",
           "quadratic", "trajopt", "validate", "LinearGaussianController", "LinearGaussianDynamics", "QuadraticCost"]
__version__ = "0.1.0"
