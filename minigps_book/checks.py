"""Exercise check cells for the book's notebooks.

An exercise asks the reader to write a function; its check cell compares that function with the
reference implementation on a few cases, each with a name that says what kind of case it is, and
prints a verdict:

    lqr_backward: all 5 cases passed
    lqr_backward: not implemented yet
    next_sample_count: 2 of 10 cases failed
      kind "at n_max", 1 of 1: case 5, with n=12, analytic=-512, mc=array (12,), n_min=2, n_max=12
        output is 13, expected 12
      kind "one rollout", 1 of 1: ...
    lqr_backward: 1 of 5 cases failed
      kind "random case", 1 of 5: case 1, with dynamics=LinearGaussianDynamics T=3 dX=2 dU=1, ...
        raised ValueError: shapes (3,2) and (3,) not aligned
        in lqr_backward, line 7: K = Quu @ Qux

A verdict that passed is one line and contains no number of the run, so every correct solution
prints exactly what the stored solution printed: that is what makes ``pytest --nbval`` on a chapter
fail until its exercises are solved and pass once they are. A failing verdict lists every kind of
case that failed, the arguments' shapes, and for the first case of each kind the first wrong field
with the expected and the received value, or the exception with the line of the reader's code.

The reader's function cannot fool or hang a check: complex numbers where real ones are expected
fail, a call that does not return within ``time_limit`` seconds is abandoned (it runs in a daemon
thread, so this works on every platform; no signal is used), and ``sys.exit`` inside it is reported
instead of ending the kernel. No exception of the reader's escapes, so "Run All" on an unsolved
chapter carries on; :func:`choose` then lets the narrative use the reference in place of an
unsolved (or failing) exercise.

In a check cell (its first line says what the stored output is; see book/AUTHORING.md)::

    # CHECK: the output stored below is what a correct solution prints; run this cell to check yours.
    from minigps_book import check, choose, Case
    check(lqr_backward, minigps.lqr.backward, random_lqr_problem, n=5)   # random_lqr_problem(rng)
    backward = choose(lqr_backward, minigps.lqr.backward)
"""
import copy
import dataclasses
import inspect
import linecache
import os
import threading
from typing import NamedTuple

import numpy as np

__all__ = ["Args", "Case", "Verdict", "check", "choose", "describe", "evaluate", "seeded",
           "strict_mode", "CHECK_LABEL"]

# The first line of every check cell (book/AUTHORING.md; book/label_checks.py writes it).
CHECK_LABEL = ("# CHECK: the output stored below is what a correct solution prints; "
               "run this cell to check yours.")

TIME_LIMIT = 60.0  # seconds per call of the reader's function, unless check(time_limit=...) says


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


class Case(NamedTuple):
    """A case with a name that says, in words, what kind of case it is: ``Case("P < 0", Args(...))``.

    Several cases may share a kind; a failing check reports each failing kind once."""

    kind: str
    case: object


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


def _named_cases(cases, n):
    """[(kind, case)] from a list (of cases or Case), a dict {kind: case} or make_case(rng)."""
    if callable(cases):
        cases = seeded(cases, n=n)
    if isinstance(cases, dict):
        cases = [Case(str(k), v) for k, v in cases.items()]
    cases = list(cases)
    if not cases:
        raise ValueError("cases must contain at least one case")
    return [(c.kind, c.case) if isinstance(c, Case) else ("random case", c) for c in cases]


class Verdict(NamedTuple):
    """Outcome of :func:`evaluate`.

    ``status`` is ``"passed"``, ``"not implemented"``, ``"failed"`` (a wrong output, an
    exception, a ``sys.exit``) or ``"timed out"``; ``message`` is what :func:`check` prints.
    """

    status: str
    message: str

    @property
    def passed(self):
        return self.status == "passed"


# Latest verdict per checked function, keyed by id(); the function is stored with it so that its
# id cannot be reused by another object while the entry exists.
_verdicts: dict = {}


# ---------------------------------------------------------------------------------------------
# describing values: shapes of the arguments, expected against got

def _type_name(value):
    if value is None:
        return "None"
    if isinstance(value, np.ndarray):
        return f"an array of shape {_shape(value)}"
    return f"a {type(value).__name__}"


def _shape(a):
    return "(" + ", ".join(str(n) for n in a.shape) + ("," if a.ndim == 1 else "") + ")"


def _number(x):
    if isinstance(x, (bool, np.bool_)):
        return str(bool(x))
    if isinstance(x, (complex, np.complexfloating)):
        return f"{complex(x):.4g}"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    try:
        return f"{float(x):.4g}"
    except (TypeError, ValueError):
        return repr(x)


def _precise(x):
    """A compared number with 10 significant digits, so that a near miss (expected 13571.2, got
    13570.9) is visible; argument descriptions keep the short form of :func:`_number`."""
    if isinstance(x, (bool, np.bool_, int, np.integer)):
        return _number(x)
    if isinstance(x, (complex, np.complexfloating)):
        return f"{complex(x):.10g}"
    try:
        return f"{float(x):.10g}"
    except (TypeError, ValueError):
        return repr(x)


def describe(value):
    """A short description of an argument: an array's shape, a model's sizes, a number."""
    if value is None or isinstance(value, (bool, np.bool_, int, float, complex, np.number)):
        return _number(value) if value is not None else "None"
    if isinstance(value, str):
        return repr(value) if len(value) < 30 else f"a string of {len(value)} characters"
    if isinstance(value, np.ndarray):
        return f"array {_shape(value)}" if value.ndim else _number(value[()])
    if isinstance(value, np.random.Generator):
        return "a random generator"
    if isinstance(value, (list, tuple)):
        kind = type(value).__name__
        if not value:
            return f"an empty {kind}"
        return f"{kind} of {len(value)} ({describe(value[0])}{', ...' if len(value) > 1 else ''})"
    sizes = [f"{k}={getattr(value, k)}" for k in ("T", "dX", "dU", "dZ", "K", "D")
             if isinstance(getattr(value, k, None), (int, np.integer))]
    name = type(value).__name__
    if sizes:
        return f"{name} {' '.join(sizes)}"
    if hasattr(value, "shape"):
        return f"{name} {tuple(value.shape)}"
    return name


def _describe_args(fn, args, kwargs):
    """``x=array (3,), gain=0.5``: the arguments by parameter name when the signature says."""
    names = []
    try:
        params = [p for p in inspect.signature(fn).parameters.values()
                  if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        names = [p.name for p in params]
    except (TypeError, ValueError):
        pass
    parts = [f"{names[i]}={describe(a)}" if i < len(names) else describe(a)
             for i, a in enumerate(args)]
    parts += [f"{k}={describe(v)}" for k, v in kwargs.items()]
    text = ", ".join(parts)
    return text if len(text) <= 200 else text[:197] + "..."


def _at(index):
    return "[" + ", ".join(str(int(i)) for i in index) + "]"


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
        return _compare_arrays(got, want, path, rtol, atol)
    return None if _equal(got, want) else f"{path} differs from the expected value"


def _compare_arrays(got, want, path, rtol, atol):
    want_a = np.asarray(want)
    if isinstance(got, (str, bytes, dict)) or got is None:
        return f"{path} is {_type_name(got)}, expected a number or an array"
    if want_a.dtype.kind not in "biufc":            # strings, objects: element by element
        got_a = np.asarray(got)
        if got_a.shape != want_a.shape:
            return f"{path} has shape {_shape(got_a)}, expected {_shape(want_a)}"
        for index in np.ndindex(want_a.shape):
            g, w = got_a[index], want_a[index]
            where = f"{path}{_at(index)}" if want_a.ndim else path
            problem = _compare(g.item() if isinstance(g, np.generic) else g,
                               w.item() if isinstance(w, np.generic) else w, where, rtol, atol)
            if problem:
                return problem
        return None
    try:
        raw = np.asarray(got)
    except Exception:  # noqa: BLE001 - e.g. ragged nested lists
        return f"{path} is {_type_name(got)}, expected a number or an array"
    if raw.dtype.kind == "c" and want_a.dtype.kind != "c":
        imag = float(np.max(np.abs(raw.imag))) if raw.size else 0.0
        return (f"{path} holds complex numbers (largest imaginary part {imag:.2g}), expected "
                "real ones")
    try:
        got_a = np.asarray(raw, dtype=complex if want_a.dtype.kind == "c" else float)
    except (TypeError, ValueError):
        return f"{path} is {_type_name(got)}, expected a number or an array"
    if got_a.shape != want_a.shape:
        if want_a.ndim == 0:
            return f"{path} has shape {_shape(got_a)}, expected a scalar"
        return f"{path} has shape {_shape(got_a)}, expected {_shape(want_a)}"
    got_nan, want_nan = np.isnan(got_a), np.isnan(want_a)
    ok = np.isclose(got_a, want_a, rtol=rtol, atol=atol, equal_nan=True)
    if np.all(ok):
        return None
    first = tuple(np.argwhere(~ok)[0]) if want_a.ndim else ()
    where = f"{path}{_at(first)}" if want_a.ndim else path
    got_v, want_v = got_a[first], want_a[first]
    if np.any(got_nan & ~want_nan):
        bad = tuple(np.argwhere(got_nan & ~want_nan)[0]) if want_a.ndim else ()
        return f"{path} contains NaN (first at {path}{_at(bad)})" if want_a.ndim else \
            f"{path} is NaN, expected {_precise(want_v)}"
    if np.any(want_nan & ~got_nan):
        return f"{path} has numbers where NaN was expected"
    with np.errstate(invalid="ignore"):
        err = np.abs(got_a - want_a)[~ok]
    finite = err[np.isfinite(err)]
    size = f"{float(np.max(finite)):.2g}" if finite.size else "inf"
    wrong = int(np.sum(~ok))
    if want_a.ndim == 0:
        return f"{path} is {_precise(got_v)}, expected {_precise(want_v)}"
    return (f"{path}: {wrong} of {want_a.size} entries wrong, max abs error {size}; first "
            f"{where}: expected {_precise(want_v)}, got {_precise(got_v)}")


def _equal(a, b):
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - any failure to compare means "not equal"
        return False


# ---------------------------------------------------------------------------------------------
# calling the reader's function: time limit, sys.exit, where an exception came from

class _TimedOut(NamedTuple):
    seconds: float


def _call(fn, args, kwargs, time_limit):
    """Call ``fn`` in a daemon thread; return ("value", v), ("error", exc) or ("timeout", s)."""
    box = {}

    def target():
        try:
            box["value"] = fn(*args, **kwargs)
        except BaseException as exc:  # noqa: BLE001 - SystemExit included: reported, not obeyed
            box["error"] = exc

    worker = threading.Thread(target=target, name="minigps-check", daemon=True)
    worker.start()
    worker.join(time_limit)
    if worker.is_alive():
        _interrupt(worker)
        return "timeout", time_limit
    if "error" in box:
        return "error", box["error"]
    return "value", box.get("value")


class _Abandoned(BaseException):
    """Raised inside a call that overran its time limit, to stop it (best effort)."""


def _interrupt(worker):
    """Ask CPython to raise _Abandoned in ``worker`` at its next bytecode: this stops a Python
    loop on every platform (not a call stuck inside C code, which then runs on in the
    background; the thread is a daemon, so it never keeps the kernel from exiting)."""
    try:
        import ctypes
        ctypes.pythonapi.PyThreadState_SetAsyncExc(ctypes.c_ulong(worker.ident),
                                                   ctypes.py_object(_Abandoned))
    except Exception:  # noqa: BLE001 - not CPython: the thread runs on, as documented
        pass


def _frames(exc):
    tb, frames = exc.__traceback__, []
    while tb is not None:
        frames.append((tb.tb_frame, tb.tb_lineno))
        tb = tb.tb_next
    return frames


def _line(frame, lineno):
    code = frame.f_code
    text = linecache.getline(code.co_filename, lineno, frame.f_globals).strip()
    return f"in {code.co_name}, line {lineno}" + (f": {text}" if text else "")


def _own_frames(exc, student_fn):
    """The traceback frames that run the reader's code (the notebook's namespace)."""
    own = getattr(student_fn, "__globals__", None)
    return [(f, n) for f, n in _frames(exc) if own is not None and f.f_globals is own]


def _not_implemented(exc, student_fn):
    """For a NotImplementedError: None if a library raised it, else the helper that did (or "")."""
    frames = _frames(exc)
    if not frames:
        return ""
    frame = frames[-1][0]
    if frame.f_code is getattr(student_fn, "__code__", None):
        return ""
    if frame.f_globals is getattr(student_fn, "__globals__", None):
        return frame.f_code.co_name
    return None


def _raised(exc, student_fn):
    """``raised ValueError: ...`` and the line of the reader's code it came from."""
    if isinstance(exc, SystemExit):
        code = "" if exc.code is None else repr(exc.code)
        text = (f"called sys.exit({code}) (a function under test must return its result; the "
                "check caught it, the kernel goes on)")
    else:
        first = str(exc).strip().splitlines()
        text = f"raised {type(exc).__name__}" + (f": {first[0]}" if first and first[0] else "")
    own = _own_frames(exc, student_fn)
    if own:
        text += "\n" + _line(*own[-1])
        frames = _frames(exc)
        if frames[-1][0] is not own[-1][0]:
            frame, lineno = frames[-1]
            module = frame.f_globals.get("__name__", "?")
            text += f" (raised inside {module}.{frame.f_code.co_name})"
    return text


# ---------------------------------------------------------------------------------------------
# evaluate, check, choose

def evaluate(student_fn, reference_fn, cases, *, name=None, rtol=1e-6, atol=1e-8, n=5,
             compare=None, time_limit=None):
    """Run ``student_fn`` against ``reference_fn`` on ``cases``; return a :class:`Verdict`.

    Nothing is printed and the student's exceptions do not propagate (those of the reference
    do: they are the author's bug). See :func:`check` for the arguments.
    """
    if not callable(student_fn) or not callable(reference_fn):
        raise TypeError("student_fn and reference_fn must be callable")
    if name is None:
        name = getattr(student_fn, "__name__", "your function")
    limit = TIME_LIMIT if time_limit is None else float(time_limit)
    if not limit > 0:
        raise ValueError(f"time_limit must be positive, got {time_limit}")
    named = _named_cases(cases, n)
    total = len(named)
    failures = {}        # (kind, how) -> (number of failures, first failing case's report)
    failed_cases = set()
    counts = {}
    verdict = None
    for k, (kind, case) in enumerate(named, start=1):
        counts[kind] = counts.get(kind, 0) + 1
        ref_args, ref_kwargs = copy.deepcopy(_as_args(case))
        want = reference_fn(*ref_args, **ref_kwargs)
        args, kwargs = copy.deepcopy(_as_args(case))
        used = _describe_args(reference_fn, *_as_args(case))
        outcome, got = _call(student_fn, args, kwargs, limit)
        if outcome == "timeout":
            verdict = Verdict("timed out", (
                f"{name}: did not return within {limit:g} s (kind \"{kind}\", case {k} of "
                f"{total}, with {used}); stopped it. An endless loop? (If it is stuck inside a "
                "library call it may still run in the background; restarting the kernel stops it.)"))
            break
        if outcome == "error" and isinstance(got, NotImplementedError):
            helper = _not_implemented(got, student_fn)
            if helper is not None:
                why = "" if helper in ("", name) else \
                    f" ({helper}, which it calls, raises NotImplementedError)"
                verdict = Verdict("not implemented", f"{name}: not implemented yet{why}")
                break
        if outcome == "error":
            problem = _raised(got, student_fn)
        else:
            try:
                problem = compare(got, want) if compare is not None else \
                    _compare(got, want, "output", rtol, atol)
            except Exception as exc:  # noqa: BLE001 - a compare() choking on a wrong output
                problem = f"the comparison failed on the output: {type(exc).__name__}: {exc}"
        if problem:
            # one report per kind of case and way of failing (an exception, a wrong field)
            how = problem.split("\n")[0].split(":")[0].split(" (")[0]
            how = how if how.startswith("raised") or how.startswith("called") else how.split(" ")[0]
            seen, first = failures.get((kind, how), (0, None))
            failed_cases.add(k)
            report = f"case {k}, with {used}\n    " + problem.replace("\n", "\n    ")
            failures[(kind, how)] = (seen + 1, first or report)
    if verdict is None and failures:
        lines = [f"{name}: {len(failed_cases)} of {total} case{'s' if total > 1 else ''} failed"]
        for (kind, _), (count, report) in failures.items():
            lines.append(f"  kind \"{kind}\", {count} of {counts_total(named, kind)}: "
                         + report.replace("\n", "\n  "))
        verdict = Verdict("failed", "\n".join(lines))
    if verdict is None:
        which = "the 1 case" if total == 1 else f"all {total} cases"
        verdict = Verdict("passed", f"{name}: {which} passed")
    _verdicts[id(student_fn)] = (student_fn, verdict)
    return verdict


def counts_total(named, kind):
    return sum(1 for k, _ in named if k == kind)


def check(student_fn, reference_fn, cases, *, name=None, rtol=1e-6, atol=1e-8, n=5,
          compare=None, time_limit=None):
    """Compare the reader's function with the reference on several cases and print a verdict.

    student_fn, reference_fn: callables with the same signature.
    cases: a list of cases, a dict ``{kind: case}``, or a callable ``make_case(rng)`` from which
        ``n`` seeded cases of kind "random case" are drawn (see :func:`seeded`). A case is an
        :class:`Args`, a tuple of positional arguments, a dict of keyword arguments, or a single
        argument; wrap it as ``Case("kind in words", case)`` to name its kind. Every call gets
        its own deep copy of the case, so in-place changes and random generators do not leak.
    name: shown in the verdict; defaults to ``student_fn.__name__``.
    rtol, atol: tolerances of ``np.isclose`` for every number in the output. Outputs may be
        arrays (of numbers or strings), numbers, strings, and tuples, lists, dicts and
        dataclasses of those (compared field by field, e.g. a ``LinearGaussianController``).
    compare: optional ``compare(got, want) -> None or str`` replacing the comparison; return a
        short description of the mismatch, or None when the output is right.
    time_limit: seconds one call of ``student_fn`` may take (default ``TIME_LIMIT``, 60 s).

    Prints the verdict (one line when passed) and returns None (so a check as the last line of a
    cell adds no ``Out[]``). The student's exceptions never propagate, except in strict mode: with
    the environment variable ``MINIGPS_STRICT_CHECKS=1`` a verdict other than "passed" raises
    ``AssertionError`` after printing, so ``MINIGPS_STRICT_CHECKS=1 pytest --nbval-lax chapter``
    fails until every exercise is solved, whatever outputs the notebook file has stored.
    """
    verdict = evaluate(student_fn, reference_fn, cases, name=name, rtol=rtol, atol=atol, n=n,
                       compare=compare, time_limit=time_limit)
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
                                        f"{_reference_name(reference_fn)} instead"
    if not quiet:
        print(message)
    return chosen
