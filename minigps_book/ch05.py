"""Harnesses of chapter 05 (dynamics fitting with a GMM prior), kept out of its cells.

``reference_moment_match`` is exercise 3's reference (the mixture's moments), kept here so that
the chapter does not print the answer beside the exercise; the chapter also checks the
reader's function against 200,000 samples and against ``minigps.dynamics.step_prior``.
"""
import numpy as np


def reference_moment_match(weights, means, covariances):
    """Mean (D,) and covariance (D, D) of sum_i w_i N(mu_i, Sigma_i), through the second moment.

    weights: (K,), means: (K, D), covariances: (K, D, D). E[P P^T] = sum_i w_i (Sigma_i + mu_i
    mu_i^T), minus mu mu^T: a different route from the law of total covariance the exercise asks for.
    """
    mu = np.einsum("i,id->d", weights, means)
    second = np.einsum("i,ide->de", weights, covariances + np.einsum("id,ie->ide", means, means))
    return mu, second - np.outer(mu, mu)
