"""minigps: guided policy search for contact-rich manipulation (Levine, Wagener, Abbeel 2015), in NumPy.

Modules follow the paper: ``lqr``, ``marginals`` and ``kl_update`` (Section IV-A), ``gmm`` and
``dynamics`` (IV-B), ``adaptive`` (IV-C), ``cost`` (VI) and ``trajopt`` (the loop of Section IV).
"""
from . import adaptive, cost, dynamics, gmm, kl_update, linear_gaussian, lqr, marginals, quadratic, trajopt
from .linear_gaussian import LinearGaussianController, LinearGaussianDynamics
from .quadratic import QuadraticCost

__all__ = ["adaptive", "cost", "dynamics", "gmm", "kl_update", "linear_gaussian", "lqr", "marginals",
           "quadratic", "trajopt", "LinearGaussianController", "LinearGaussianDynamics", "QuadraticCost"]
__version__ = "0.1.0"
