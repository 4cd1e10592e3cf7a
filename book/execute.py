"""Re-execute the solution notebooks in place, then regenerate the chapters.

    python book/execute.py                    # every solutions/NN_*.ipynb, in order
    python book/execute.py 02 lqr 03_linear   # a subset: by number, name or part of a name

Each notebook runs top to bottom in a fresh python3 kernel (in-process nbclient) whose working
directory is the notebook's folder, so its code cells are numbered 1..N. ``MPLBACKEND`` is
removed from the kernel's environment (with it set, figures are not stored) and figures are
stored as PNG only (SVG embeds a date and would fail nbval). A failing cell, or a notebook that
breaks the hygiene rules (see bookutils.hygiene_problems), is reported with its traceback and
left unchanged on disk; the others still run, and the exit status is 1. Per-notebook runtimes
are reported. Finally ``make_chapters.py`` regenerates the chapters and the table of contents.
"""
import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402
import make_chapters  # noqa: E402

KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
# Passed to the kernel's command line: PNG figures only, whatever the user's IPython config says;
# and no start-up chatter from the kernel application (e.g. ipykernel's TCP-encryption notice).
KERNEL_ARGS = ["--InlineBackend.figure_formats=png", "--IPKernelApp.log_level=ERROR"]


def select(paths, wanted):
    """The notebooks among ``paths`` matching any of ``wanted`` (a number like 2 or 02, a stem,
    or part of a name); all of them if ``wanted`` is empty."""
    if not wanted:
        return list(paths)
    chosen = []
    for w in wanted:
        w = Path(w).name.removesuffix(".ipynb")
        hits = [p for p in paths
                if (w.isdigit() and int(p.name[:2]) == int(w)) or w in p.stem]
        if not hits:
            raise SystemExit(f"no solution notebook matches {w!r}")
        chosen += [p for p in hits if p not in chosen]
    return sorted(chosen)


def kernel_env():
    """The kernel's environment: no MPLBACKEND (figures would not be stored) and one BLAS thread
    unless asked otherwise (on 2 cores, threaded BLAS made the learning loop 3-5x slower)."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def execute_notebook(path, timeout=600):
    """Execute ``path`` in place; return the seconds it took. Raises on a cell error or a
    hygiene problem, leaving the file untouched."""
    from nbclient import NotebookClient

    path = Path(path).resolve()
    nb = bookutils.read(path)
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    # Cells meant to raise (nbval's NBVAL_RAISES_EXCEPTION comment) get nbclient's tag for the
    # run; the tag is removed again afterwards unless it was there before.
    added = []
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs, cell.execution_count = [], None
            tags = cell.metadata.get("tags", [])
            if bookutils._cell_marked_raises(cell) and "raises-exception" not in tags:
                cell.metadata["tags"] = tags + ["raises-exception"]
                added.append(cell)
    client = NotebookClient(
        nb, timeout=timeout, kernel_name="python3", allow_errors=False, record_timing=False,
        extra_arguments=KERNEL_ARGS, resources={"metadata": {"path": str(path.parent)}})
    start = time.perf_counter()
    client.execute(env=kernel_env(), cwd=str(path.parent))
    seconds = time.perf_counter() - start
    for cell in added:
        cell.metadata["tags"].remove("raises-exception")
        if not cell.metadata["tags"]:
            del cell.metadata["tags"]
    problems = bookutils.hygiene_problems(nb, "solution")
    if problems:
        raise RuntimeError(f"{path.name} breaks the notebook rules:\n  " + "\n  ".join(problems))
    bookutils.write(nb, path)
    return seconds


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebooks", nargs="*", help="subset to run (number, name or part of it)")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    parser.add_argument("--chapters", type=Path, default=bookutils.CHAPTERS)
    parser.add_argument("--toc", type=Path, default=bookutils.BOOK / "_toc.yml")
    parser.add_argument("--timeout", type=int, default=600, help="seconds per cell (default 600)")
    parser.add_argument("--no-chapters", action="store_true",
                        help="do not regenerate the chapters afterwards")
    args = parser.parse_args(argv)

    os.environ.pop("MPLBACKEND", None)
    paths = select(bookutils.list_notebooks(args.solutions), args.notebooks)
    if not paths:
        print(f"no notebooks in {args.solutions}")
    total, failed = 0.0, []
    for path in paths:
        print(f"{path.name} ...", end=" ", flush=True)
        try:
            seconds = execute_notebook(path, timeout=args.timeout)
        except Exception as exc:  # noqa: BLE001 - report it, go on with the others, exit 1
            print("FAILED")
            print(f"\n{path}: {type(exc).__name__}: {exc}\n", file=sys.stderr, flush=True)
            failed.append(path.name)
            continue
        total += seconds
        print(f"{seconds:6.1f} s")
    if len(paths) > 1:
        print(f"total {total:.1f} s")
    if not args.no_chapters:
        make_chapters.run(args.solutions, args.chapters, args.toc)
    if failed:
        print(f"FAILED (left unchanged): {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
