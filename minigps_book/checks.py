"""Exercise check cells for the book's notebooks.

An exercise asks the reader to write a function; its check cell compares that function with the
reference implementation in ``minigps`` on a few seeded random cases and prints one line:

    lqr_backward: all 5 cases passed
    lqr_backward: not implemented yet
    lqr_backward: case 2 of 5 failed: max abs error 0.031 in output.K
    lqr_backward: case 1 of 5 raised ValueError: shapes (3,2) and (3,) not aligned

Only verdicts are printed, never raw numbers of a passing run, so every correct solution prints
exactly what the stored solution printed. That is what makes ``pytest --nbval`` on a chapter fail
until its exercises are solved and pass once they are. No exception escapes a check, so "Run All"
on an unsolved chapter carries on; :func:`choose` then lets the narrative use the reference
implementation in place of an unsolved (or failing) exercise.

In a check cell::

    from minigps_book import check, choose
    check(lqr_backward, minigps.lqr.backward, random_lqr_problem, n=5)   # random_lqr_problem(rng)
    backward = choose(lqr_backward, minigps.lqr.backward)
"""
import copy
import dataclasses
import os
from typing import NamedTuple

import numpy as np

__all__ = ["Args", "Verdict", "check", "choose", "evaluate", "seeded", "strict_mode"]


class Args:
    """Positional and keyword arguments of one case: ``Args(x, u, rng=rng)``.

    A case may also be a plain tuple (positional arguments), a dict (keyword arguments), or any
    other value (a single positional argument).
    """

    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs

    def __repr__(self):
        parts = [repr(a) for a in self.args] + [f"{k}={v!r}" for k, v in self.kwargs.items()]
        return f"Args({', '.join(parts)})"


def _as_args(case):
    if isinstance(case, Args):
        return case.args, case.kwargs
    if isinstance(case, tuple):
        return case, {}
    if isinstance(case, dict):
        return (), case
    return (case,), {}


def seeded(make_case, n=5, seed=0):
    """Return ``n`` cases ``make_case(rng)``, case k drawn with ``np.random.default_rng([seed, k])``.

    The cases are the same on every run and every machine, and independent of each other.
    """
    if not callable(make_case):
        raise TypeError("make_case must be a callable taking an np.random.Generator")
    n = int(n)
    if n < 1:
        raise ValueError(f"n must be at least 1, got {n}")
    return [make_case(np.random.default_rng([int(seed), k])) for k in range(n)]


class Verdict(NamedTuple):
    """Outcome of :func:`evaluate`.

    ``status`` is ``"passed"``, ``"not implemented"``, ``"failed"`` or ``"raised"``;
    ``message`` is the line :func:`check` prints.
    """

    status: str
    message: str

    @property
    def passed(self):
        return self.status == "passed"


# Latest verdict per checked function, keyed by id(); the function is stored with it so that its
# id cannot be reused by another object while the entry exists.
_verdicts: dict = {}


def _type_name(value):
    if value is None:
        return "None"
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape}"
    return f"a {type(value).__name__}"


def _shape(a):
    return "(" + ", ".join(str(n) for n in a.shape) + ("," if a.ndim == 1 else "") + ")"


def _compare(got, want, path, rtol, atol):
    """Return None if ``got`` matches ``want`` (recursively), else a short description."""
    if want is None:
        return None if got is None else f"{path} is {_type_name(got)}, expected None"
    if dataclasses.is_dataclass(want) and not isinstance(want, type):
        for field in dataclasses.fields(want):
            if not hasattr(got, field.name):
                return f"{path} is {_type_name(got)}, expected a {type(want).__name__}"
            problem = _compare(getattr(got, field.name), getattr(want, field.name),
                               f"{path}.{field.name}", rtol, atol)
            if problem:
                return problem
        return None
    if isinstance(want, dict):
        if not isinstance(got, dict):
            return f"{path} is {_type_name(got)}, expected a dict"
        missing = [k for k in want if k not in got]
        if missing:
            return f"{path} has no key {missing[0]!r}"
        extra = [k for k in got if k not in want]
        if extra:
            return f"{path} has an unexpected key {extra[0]!r}"
        for key in want:
            problem = _compare(got[key], want[key], f"{path}[{key!r}]", rtol, atol)
            if problem:
                return problem
        return None
    if isinstance(want, (tuple, list)):
        if not isinstance(got, (tuple, list)):
            return f"{path} is {_type_name(got)}, expected a {type(want).__name__} of {len(want)}"
        if len(got) != len(want):
            return f"{path} has {len(got)} entries, expected {len(want)}"
        for i, (g, w) in enumerate(zip(got, want)):
            problem = _compare(g, w, f"{path}[{i}]", rtol, atol)
            if problem:
                return problem
        return None
    if isinstance(want, (bool, np.bool_)):
        if isinstance(got, (bool, np.bool_)) and bool(got) == bool(want):
            return None
        return f"{path} is {got!r}, expected {bool(want)!r}"
    if isinstance(want, (str, bytes)):
        if isinstance(got, type(want)) and got == want:
            return None
        return f"{path} is {got!r}, expected {want!r}"
    if isinstance(want, (int, float, complex, np.number, np.ndarray)):
        want_a = np.asarray(want)
        if want_a.dtype.kind not in "biufc":
            return None if _equal(got, want) else f"{path} differs from the reference"
        if isinstance(got, (str, bytes, dict)) or got is None:
            return f"{path} is {_type_name(got)}, expected a number or an array"
        try:
            got_a = np.asarray(got, dtype=complex if want_a.dtype.kind == "c" else float)
        except (TypeError, ValueError):
            return f"{path} is {_type_name(got)}, expected a number or an array"
        if got_a.shape != want_a.shape:
            if want_a.ndim == 0:
                return f"{path} has shape {_shape(got_a)}, expected a scalar"
            return f"{path} has shape {_shape(got_a)}, expected {_shape(want_a)}"
        got_nan, want_nan = np.isnan(got_a), np.isnan(want_a)
        if np.any(got_nan & ~want_nan):
            return f"{path} contains NaN"
        if np.any(want_nan & ~got_nan):
            return f"{path} has numbers where NaN was expected"
        ok = np.isclose(got_a, want_a, rtol=rtol, atol=atol, equal_nan=True)
        if np.all(ok):
            return None
        with np.errstate(invalid="ignore"):
            err = np.abs(got_a - want_a)[~ok]
        finite = err[np.isfinite(err)]
        size = f"{float(np.max(finite)):.2g}" if finite.size else "inf"
        return f"max abs error {size} in {path}"
    return None if _equal(got, want) else f"{path} differs from the reference"


def _equal(a, b):
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - any failure to compare means "not equal"
        return False


def _first_line(exc):
    text = str(exc).strip().splitlines()
    return text[0] if text else ""


def evaluate(student_fn, reference_fn, cases, *, name=None, rtol=1e-6, atol=1e-8, n=5,
             compare=None):
    """Run ``student_fn`` against ``reference_fn`` on ``cases``; return a :class:`Verdict`.

    Nothing is printed and the student's exceptions do not propagate (those of the reference
    do: they are the author's bug). See :func:`check` for the arguments.
    """
    if not callable(student_fn) or not callable(reference_fn):
        raise TypeError("student_fn and reference_fn must be callable")
    if name is None:
        name = getattr(student_fn, "__name__", "your function")
    if callable(cases):
        cases = seeded(cases, n=n)
    cases = list(cases)
    if not cases:
        raise ValueError("cases must contain at least one case")
    total = len(cases)
    verdict = None
    for k, case in enumerate(cases, start=1):
        ref_args, ref_kwargs = copy.deepcopy(_as_args(case))
        want = reference_fn(*ref_args, **ref_kwargs)
        args, kwargs = copy.deepcopy(_as_args(case))
        try:
            got = student_fn(*args, **kwargs)
        except NotImplementedError:
            verdict = Verdict("not implemented", f"{name}: not implemented yet")
            break
        except Exception as exc:  # noqa: BLE001 - reported, so that "Run All" carries on
            message = _first_line(exc)
            message = f"{type(exc).__name__}: {message}" if message else type(exc).__name__
            verdict = Verdict("raised", f"{name}: case {k} of {total} raised {message}")
            break
        problem = compare(got, want) if compare is not None else \
            _compare(got, want, "output", rtol, atol)
        if problem:
            verdict = Verdict("failed", f"{name}: case {k} of {total} failed: {problem}")
            break
    if verdict is None:
        which = "the 1 case" if total == 1 else f"all {total} cases"
        verdict = Verdict("passed", f"{name}: {which} passed")
    _verdicts[id(student_fn)] = (student_fn, verdict)
    return verdict


def check(student_fn, reference_fn, cases, *, name=None, rtol=1e-6, atol=1e-8, n=5,
          compare=None):
    """Compare the reader's function with the reference on several cases and print a verdict.

    student_fn, reference_fn: callables with the same signature.
    cases: a list of cases (each an :class:`Args`, a tuple of positional arguments, a dict of
        keyword arguments, or a single argument), or a callable ``make_case(rng)`` from which
        ``n`` seeded cases are drawn (see :func:`seeded`). Every call gets its own deep copy of
        the case, so in-place changes and random generators do not leak between calls.
    name: shown in the verdict; defaults to ``student_fn.__name__``.
    rtol, atol: tolerances of ``np.isclose`` for every number in the output. Outputs may be
        arrays, numbers, and tuples, lists, dicts and dataclasses of those (compared field by
        field, e.g. a ``LinearGaussianController``).
    compare: optional ``compare(got, want) -> None or str`` replacing the comparison; return a
        short description of the mismatch, or None when the output is right.

    Prints exactly one line and returns None (so a check as the last line of a cell adds no
    ``Out[]``). The student's exceptions never propagate, except in strict mode: with the
    environment variable ``MINIGPS_STRICT_CHECKS=1`` a verdict other than "passed" raises
    ``AssertionError`` after printing, so ``MINIGPS_STRICT_CHECKS=1 pytest --nbval-lax chapter``
    fails until every exercise is solved, whatever outputs the notebook file has stored.
    """
    verdict = evaluate(student_fn, reference_fn, cases, name=name, rtol=rtol, atol=atol, n=n,
                       compare=compare)
    print(verdict.message)
    if not verdict.passed and strict_mode():
        raise AssertionError(verdict.message)


STRICT_ENV = "MINIGPS_STRICT_CHECKS"


def strict_mode():
    """True when the environment variable MINIGPS_STRICT_CHECKS is set to 1 (or true/yes)."""
    return os.environ.get(STRICT_ENV, "").strip().lower() in {"1", "true", "yes"}


def _reference_name(fn):
    module = getattr(fn, "__module__", None)
    qualname = getattr(fn, "__qualname__", None) or getattr(fn, "__name__", None)
    if module and qualname and module != "__main__":
        return f"{module}.{qualname}"
    return qualname or repr(fn)


def choose(student_fn, reference_fn, *, name=None, quiet=False):
    """Return the function the rest of the notebook should use, and say which it is.

    The reader's ``student_fn`` if its latest :func:`check` passed, otherwise ``reference_fn``.
    Prints one line (unless ``quiet``); in a solved notebook this line is the same as in the
    stored solution, so ``--nbval`` still passes, and an unsolved chapter still runs to the end.
    """
    if name is None:
        name = getattr(student_fn, "__name__", "your function")
    entry = _verdicts.get(id(student_fn))
    verdict = entry[1] if entry is not None and entry[0] is student_fn else None
    if verdict is not None and verdict.passed:
        chosen, message = student_fn, f"{name}: your implementation passed its check; " \
                                       "the rest of this notebook uses it"
    else:
        if verdict is None:
            reason = "not checked (run its check cell first)"
        elif verdict.status == "not implemented":
            reason = "not implemented yet"
        else:
            reason = "did not pass its check"
        chosen, message = reference_fn, f"{name}: {reason}; the rest of this notebook uses " \
                                        f"the reference {_reference_name(reference_fn)}"
    if not quiet:
        print(message)
    return chosen
