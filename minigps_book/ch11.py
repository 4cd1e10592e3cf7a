"""Harnesses of chapter 11 (the paper's tasks on the arm), kept out of its cells.

``reference_action_kl`` is exercise 2's reference: the KL divergence between two linear-Gaussian
controllers' action distributions at given states (chapter 04's per-step term, with the state
marginal replaced by the states of one rollout).
"""
import numpy as np


def reference_action_kl(new, old, X):
    """KL(new(u | x_t) || old(u | x_t)) per step at the states X (T, dX): (T,).

    new, old: LinearGaussianController (T, dU, dX) with means K_t x + k_t and covariances C_t.
    Each term is 1/2 [tr(C_old^-1 C_new) - dU + log|C_old| - log|C_new| + dm^T C_old^-1 dm] with
    dm = (K_new - K_old) x_t + k_new - k_old; solved through Cholesky factors rather than the
    controllers' cached inverses.
    """
    X = np.asarray(X, dtype=float)
    out = np.empty(len(X))
    for t, x in enumerate(X):
        L_old, L_new = np.linalg.cholesky(old.C[t]), np.linalg.cholesky(new.C[t])
        A = np.linalg.solve(L_old, L_new)  # tr(C_old^-1 C_new) = |L_old^-1 L_new|_F^2
        dm = np.linalg.solve(L_old, (new.K[t] - old.K[t]) @ x + new.k[t] - old.k[t])
        logdet = 2 * (np.log(np.diag(L_old)).sum() - np.log(np.diag(L_new)).sum())
        out[t] = 0.5 * (np.sum(A**2) - len(dm) + logdet + dm @ dm)
    return out
