"""Studies too slow for a chapter: defined here, run by ``python book/study.py NAME``, stored in
``results/NAME.json``, loaded by a chapter with :func:`stored`.

A study is a module in this package (or any ``.py`` file given to ``book/study.py``) with

- ``DESCRIPTION``: one line; ``CHAPTER``: the chapter that quotes it (e.g. ``"07_adaptive"``);
- ``specs(reduced=False) -> list of dicts``: one JSON-able dict per run (its seed under ``"seed"``);
  the reduced list is small enough to run live in the chapter and should be a subset of the full;
- ``run(spec) -> dict``: one run, JSON-able numbers, using only public APIs of minigps and
  minigps_worlds;
- optionally ``table(result) -> str`` and ``plot(result, ax)`` for the chapter.

The stored file records the command, the seeds, the date, the seconds per run and the SHA-256 of
the source it ran (every file of ``minigps/`` and ``minigps_worlds/`` and the study's own file):
``tests/test_studies.py`` fails when that hash no longer matches, and says which command
regenerates the file. A chapter runs the reduced study live and asserts it against the stored
intervals with :func:`assert_within`.
"""
import datetime
import hashlib
import importlib
import importlib.util
import json
import os
import re
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent.parent
RESULTS = REPO / "results"
SOURCE_DIRS = ("minigps", "minigps_worlds")
# What a study of the 2D worlds runs: the algorithm and the pymunk worlds, not the MuJoCo arm, so
# that work on the arm does not make the 2D studies stale. A study names its sources in SOURCES.
SOURCES_2D = ("minigps", "minigps_worlds/__init__.py", "minigps_worlds/arm.py", "minigps_worlds/control.py",
              "minigps_worlds/draw.py", "minigps_worlds/learning.py", "minigps_worlds/planar.py")

__all__ = ["Stored", "assert_within", "live", "load", "names", "run_study", "source_hash", "stored"]


def names():
    """The studies defined in this package."""
    here = Path(__file__).resolve().parent
    return sorted(p.stem for p in here.glob("*.py") if not p.stem.startswith("_"))


def load(name_or_path):
    """The study module: a name from :func:`names` or the path of a ``.py`` file."""
    path = Path(str(name_or_path))
    if path.suffix == ".py":
        spec = importlib.util.spec_from_file_location(f"minigps_study_{path.stem}", path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    else:
        if str(name_or_path) not in names():
            raise ValueError(f"no study named {name_or_path!r}; the studies are: {', '.join(names())}")
        module = importlib.import_module(f"{__name__}.{name_or_path}")
    for attribute in ("DESCRIPTION", "specs", "run"):
        if not hasattr(module, attribute):
            raise TypeError(f"study {module.__file__} has no {attribute}")
    module.NAME = Path(module.__file__).stem
    return module


def source_files(study):
    """The files whose content the stored hash covers: the study's ``SOURCES`` (files or folders of
    the repository; default minigps/ and minigps_worlds/), and the study's own file (for a study of
    this package also the package's ``__init__`` and the ``_helper.py`` modules it names)."""
    files = []
    for entry in getattr(study, "SOURCES", SOURCE_DIRS):
        path = REPO / entry
        if not path.exists():
            raise FileNotFoundError(f"study {study.__name__}: SOURCES names {entry}, which does not exist")
        files += [path] if path.is_file() else sorted(
            p for p in path.rglob("*") if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")
    own = Path(study.__file__).resolve()
    package = Path(__file__).resolve().parent
    if own.parent == package:  # a study of this package: this module, the package's __init__, and
        # the shared helpers (``_name.py``) the study names, not the other studies: a change to one
        # study leaves the others' stored results current
        text = own.read_text()
        helpers = [p for p in sorted(package.glob("_*.py"))
                   if p.name != "__init__.py" and re.search(rf"\b{p.stem}\b", text)]
        return files + [package / "__init__.py", own] + helpers
    return files + [own]


def source_hash(study):
    """SHA-256 over the names and contents of :func:`source_files`."""
    digest = hashlib.sha256()
    for path in source_files(study):
        name = path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else path.name
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _clock(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


def run_study(study, reduced=False, progress=None, command=None):
    """Run every spec of ``study``; return the record :func:`write` stores.

    progress: None, or a text stream that gets "run i of n, elapsed, left" lines (an updating line
    when it is a terminal). Raises whatever a run raises: nothing is returned half done."""
    specs = list(study.specs(reduced=reduced))
    n, start, runs = len(specs), time.perf_counter(), []
    tty = progress is not None and getattr(progress, "isatty", lambda: False)()
    for i, spec in enumerate(specs, start=1):
        t0 = time.perf_counter()
        result = study.run(dict(spec))
        runs.append({"spec": spec, "result": result, "seconds": round(time.perf_counter() - t0, 2)})
        if progress is not None:
            elapsed = time.perf_counter() - start
            left = elapsed / i * (n - i)
            text = (f"{study.NAME}: run {i} of {n} ({json.dumps(spec)}), elapsed {_clock(elapsed)}, "
                    f"left about {_clock(left)}")
            progress.write(("\r" + text[:110].ljust(110)) if tty else text + "\n")
            progress.flush()
    if tty:
        progress.write("\n")
    seeds = sorted({s["seed"] for s in specs if "seed" in s})
    return {
        "study": study.NAME,
        "description": study.DESCRIPTION,
        "chapter": getattr(study, "CHAPTER", None),
        "reduced": bool(reduced),
        "command": command or f"python book/study.py {study.NAME}" + (" --reduced" if reduced else ""),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "seeds": seeds,
        "source_sha256": source_hash(study),
        "definition": _definition(study),
        "python": sys.version.split()[0],
        "seconds": round(time.perf_counter() - start, 1),
        "runs": runs,
    }


def live(name, **spec):
    """Run the reduced study ``name`` now (in a chapter); return its runs, optionally only those
    whose spec has the given values. Prints nothing."""
    study = load(name)
    runs = [s for s in study.specs(reduced=True) if all(s.get(k) == v for k, v in spec.items())]
    return [{"spec": s, "result": study.run(dict(s))} for s in runs]


def _definition(study):
    path = Path(study.__file__).resolve()
    return path.relative_to(REPO).as_posix() if path.is_relative_to(REPO) else str(path)


def result_path(name, reduced=False, results=None):
    return Path(results or RESULTS) / f"{name}{'.reduced' if reduced else ''}.json"


def write(record, path):
    """Write the record (JSON, sorted keys) through a temporary file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    os.replace(tmp, path)


class Stored:
    """A stored study: ``stored("adaptive_ablation")``.

    ``record`` is the file's content; ``runs`` its list of {"spec", "result", "seconds"}."""

    def __init__(self, record, path):
        self.record, self.path = record, Path(path)
        self.runs = record["runs"]
        self.name = record["study"]

    def select(self, **spec):
        """The runs whose spec has these values (e.g. ``task="peg"``)."""
        return [r for r in self.runs if all(r["spec"].get(k) == v for k, v in spec.items())]

    def values(self, key, **spec):
        """``result[key]`` of the selected runs, in the stored order."""
        return [r["result"][key] for r in self.select(**spec)]

    def interval(self, key, **spec):
        """(min, max) of ``result[key]`` over the selected runs."""
        values = [v for v in self.values(key, **spec) if v is not None]
        if not values:
            raise KeyError(f"no stored run of {self.name} matches {spec} with a value of {key!r}")
        return min(values), max(values)

    def study(self):
        """The study's definition (module)."""
        definition = self.record.get("definition", self.name)
        path = REPO / definition if not Path(definition).is_absolute() else Path(definition)
        return load(path if path.suffix == ".py" else self.name)

    def is_current(self):
        """Whether the source it ran is the current source."""
        return self.record["source_sha256"] == source_hash(self.study())

    def caption(self):
        """Which numbers come from where: one line to print above a stored figure or table."""
        r = self.record
        seeds = r["seeds"]
        seeds = f"seeds {seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) \
            and len(seeds) > 1 else f"seeds {seeds}"
        return (f"stored study {self.name!r} (results/{self.path.name}): {len(self.runs)} runs, "
                f"{seeds}, made on {r['date'][:10]} by `{r['command']}` from source "
                f"{r['source_sha256'][:12]}")

    def table(self):
        study = self.study()
        if not hasattr(study, "table"):
            raise AttributeError(f"study {self.name} defines no table()")
        return study.table(self)

    def plot(self, ax=None):
        study = self.study()
        if ax is None:
            import matplotlib.pyplot as plt
            ax = plt.subplots(figsize=(8, 4))[1]
        study.plot(self, ax)
        return ax


def stored(name, reduced=False, results=None):
    """Load ``results/NAME.json`` (``NAME.reduced.json`` with ``reduced``)."""
    path = result_path(name, reduced, results)
    if not path.exists():
        raise FileNotFoundError(f"{path} does not exist: run `python book/study.py {name}`"
                                + (" --reduced" if reduced else ""))
    return Stored(json.loads(path.read_text(encoding="utf-8")), path)


def assert_within(live, reference, key, by, slack=0.0):
    """Assert that each live run's ``result[key]`` lies in the stored interval of its kind.

    live: runs as :func:`run_study` records them (``record["runs"]``) or (spec, result) pairs;
    reference: a :class:`Stored`; by: the spec fields that define a kind (e.g. ``("task",
    "config")``): the interval is the min and max over the stored runs of the same kind, widened by
    ``slack`` on both sides. Returns the list of (kind, value, interval) it checked."""
    checked = []
    for run in live:
        spec, result = (run["spec"], run["result"]) if isinstance(run, dict) else run
        kind = {k: spec[k] for k in by}
        lo, hi = reference.interval(key, **kind)
        value = result[key]
        if value is None or not (lo - slack <= value <= hi + slack):
            raise AssertionError(
                f"{key} = {value} for {kind} (seed {spec.get('seed')}) lies outside the stored "
                f"interval [{lo}, {hi}] (slack {slack}) of {reference.path}; if the library "
                f"changed, regenerate it: {reference.record['command']}")
        checked.append((kind, value, (lo, hi)))
    return checked
