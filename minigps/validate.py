"""Input checks shared by the algorithm modules and the worlds (public: `minigps.validate`).

Every public function checks what it is given and raises a ``ValueError`` that names the
offending argument, so that bad input fails where it enters instead of surfacing as a NaN
three functions later.
"""
import numpy as np


def array(name, value, shape=None, ndim=None):
    """Return ``value`` as a finite float array, checking its shape.

    ``shape`` is a tuple whose entries are ints or ``None`` (any size). Raises ``ValueError``
    naming ``name`` when the shape is wrong or an entry is NaN or infinite.
    """
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers, got {value!r}") from None
    if ndim is not None and a.ndim != ndim:
        raise ValueError(f"{name} must have {ndim} dimensions, got shape {a.shape}")
    if shape is not None:
        if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
            want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
            raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return a


def positive(name, value, allow_zero=False):
    """Return ``value`` as a float, checking it is finite and > 0 (or >= 0)."""
    bound = ">= 0" if allow_zero else "> 0"
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number {bound} (a scalar), got {value!r}") from None
    if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")
    return v


def symmetric(name, S):
    """The symmetric part of a stack of square matrices ``S: (..., n, n)``.

    Asymmetry at rounding level (1e-8 of each matrix's largest entry) is averaged away; more is
    refused with a ``ValueError`` naming ``name`` and the first failing index of the stack.
    """
    S = array(name, S)
    if S.ndim < 2 or S.shape[-1] != S.shape[-2]:
        raise ValueError(f"{name} must be a square matrix or a stack of them, got shape {S.shape}")
    St = np.swapaxes(S, -1, -2)
    D = S - St  # one temporary, reused for the result: this runs on every cost model and controller
    scale = np.maximum(S.max(axis=(-2, -1), initial=0.0), -S.min(axis=(-2, -1), initial=0.0))[..., None, None]
    bad = np.any(np.abs(D, out=D) > 1e-8 * scale, axis=(-2, -1))
    if np.any(bad):
        raise ValueError(f"{name} must be symmetric{_where(bad)}")
    D = np.add(S, St, out=D)
    D *= 0.5
    return D


def _where(bad):
    """' at index (i, j)' of the first True entry of a boolean stack, or '' for a single matrix."""
    return f" at index {tuple(int(i) for i in np.argwhere(bad)[0])}" if np.ndim(bad) else ""


def _chol_or_raise(name, S, what):
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        pass
    bad = np.zeros(S.shape[:-2], dtype=bool)
    for i in np.ndindex(S.shape[:-2]):
        try:
            np.linalg.cholesky(S[i])
        except np.linalg.LinAlgError:
            bad[i] = True
            break
    raise ValueError(f"{name} must be {what}{_where(bad)}")


def cholesky(name, S):
    """Cholesky factors of a stack of symmetric matrices ``S: (..., n, n)``.

    Raises ``ValueError`` naming ``name`` (and the first failing index of the stack) when a
    matrix is not symmetric (see ``symmetric``) positive definite.
    """
    return _chol_or_raise(name, symmetric(name, S), "positive definite")


def psd(name, S, scale=0.0, tol=1e-8):
    """The symmetric part of ``S: (..., n, n)``, checked positive semi-definite up to rounding.

    Rounding is judged per dimension: with d_i = max(sqrt|S_ii|, scale_i) (``scale``: (..., n), the
    typical magnitude of the variable, e.g. its mean; floored at 1e-5 of the largest d), the matrix
    S_ij / (d_i d_j) + tol I must have a Cholesky factor. So a covariance in millimetres passes or
    fails exactly as the same one in metres, and one that is all rounding (a fit that interpolates
    its samples) passes. Raises ``ValueError`` naming ``name``.
    """
    S = symmetric(name, S)
    d = np.maximum(np.sqrt(np.abs(np.diagonal(S, axis1=-2, axis2=-1))), np.abs(scale))
    d = np.maximum(d, 1e-5 * d.max(axis=-1, keepdims=True, initial=0.0))
    d = 1.0 / np.where(d > 0, d, 1.0)
    R = S * d[..., :, None]
    R *= d[..., None, :]
    np.einsum("...ii->...i", R)[...] += tol
    _chol_or_raise(name, R, "positive semi-definite")
    return S


def rng(name, value):
    """Check that ``value`` is an explicit ``np.random.Generator``."""
    if not isinstance(value, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator (np.random.default_rng(seed)), got {type(value).__name__}")
    return value


def count(name, value, minimum=0):
    """Return ``value`` as an int >= ``minimum``; bools, non-numbers and non-integral floats are refused."""
    try:
        ok = not isinstance(value, (bool, np.bool_, str, bytes)) and float(value).is_integer() and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def index(name, value, n):
    """Return ``value`` as an int index in [0, n); bools, floats and other types are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an int in [0, {n}), got {value!r}")
    if not 0 <= value < n:
        raise ValueError(f"{name} must be in [0, {n}), got {value}")
    return int(value)
