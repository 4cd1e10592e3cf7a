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


def cholesky(name, S):
    """Cholesky factors of a stack of symmetric matrices ``S: (..., n, n)``.

    Raises ``ValueError`` naming ``name`` (and the first failing index of the stack) when a
    matrix is not symmetric positive definite.
    """
    S = np.asarray(S, dtype=float)
    if not np.allclose(S, np.swapaxes(S, -1, -2), rtol=1e-8, atol=1e-10 * (1 + np.abs(S).max(initial=0))):
        raise ValueError(f"{name} must be symmetric")
    try:
        return np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        pass
    flat = S.reshape(-1, *S.shape[-2:])
    for i, Si in enumerate(flat):
        try:
            np.linalg.cholesky(Si)
        except np.linalg.LinAlgError:
            where = "" if S.ndim == 2 else f" at index {tuple(int(j) for j in np.unravel_index(i, S.shape[:-2]))}"
            raise ValueError(f"{name} must be positive definite{where}") from None
    raise ValueError(f"{name} must be positive definite")  # pragma: no cover


def rng(name, value):
    """Check that ``value`` is an explicit ``np.random.Generator``."""
    if not isinstance(value, np.random.Generator):
        raise TypeError(f"{name} must be a numpy.random.Generator (np.random.default_rng(seed)), got {type(value).__name__}")
    return value


def count(name, value, minimum=0):
    """Return ``value`` as an int >= ``minimum``; bools, non-numbers and non-integral floats are refused."""
    try:
        ok = not isinstance(value, bool) and float(value).is_integer() and int(value) >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)
