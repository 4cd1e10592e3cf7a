"""Re-execute the solution notebooks in place, then regenerate their chapters.

    python book/execute.py                    # every solutions/NN_*.ipynb, in order
    python book/execute.py 02 lqr 03_linear   # a subset: by number, name or part of a name
    python book/execute.py 03 --force         # also if chapters/03_* was edited (kept as a backup)

Each notebook runs top to bottom in a fresh python3 kernel (in-process nbclient) whose working
directory is the notebook's folder, so its code cells are numbered 1..N. ``MPLBACKEND`` is
removed from the kernel's environment (with it set, figures are not stored) and figures are
stored as PNG only (SVG embeds a date and would fail nbval). While a notebook runs, the terminal
shows which notebook, which cell and the time elapsed (on one updating line when the output is a
terminal, one line per cell with ``--progress``); nothing of it enters the stored outputs.

Nothing is lost and nothing is written after a failure:

- before running anything, the chapters of the selected notebooks are checked as
  ``make_chapters.py`` does; if one was edited since it was generated, nothing runs and the
  command says which and how to force it (``--force`` keeps a backup of each edited chapter);
- a failing cell, or a notebook that breaks the hygiene rules (see bookutils.hygiene_problems),
  is reported with its traceback; that notebook and its chapter are left unchanged, no later
  notebook runs (``--keep-going`` runs them) and the exit status is 1;
- a solution notebook whose sources changed on disk while it ran (saved from JupyterLab, say) is
  not overwritten: the run is reported as failed;
- only the chapters of the notebooks that ran successfully are regenerated (``execute.py 03``
  regenerates chapter 03 only), and the table of contents only if nothing failed.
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


select = make_chapters.select


class Progress:
    """``on_cell_start`` hook for nbclient: shows notebook, cell and elapsed time on the terminal
    (stderr), never in the notebook. ``mode``: "line" (one updating line), "lines" or None."""

    def __init__(self, name, n_cells, mode, stream=None):
        self.name, self.n, self.mode = name, n_cells, mode
        self.stream = stream or sys.stderr
        self.start = time.perf_counter()

    def __call__(self, cell=None, cell_index=0, **_):
        if self.mode is None:
            return
        elapsed = time.perf_counter() - self.start
        text = f"{self.name}: cell {cell_index + 1} of {self.n}, {elapsed:5.1f} s elapsed"
        if self.mode == "line":
            self.stream.write("\r" + text.ljust(72))
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def done(self):
        if self.mode == "line":
            self.stream.write("\r" + " " * 72 + "\r")
            self.stream.flush()


def kernel_env():
    """The kernel's environment: no MPLBACKEND (figures would not be stored) and one BLAS thread
    unless asked otherwise (on 2 cores, threaded BLAS made the learning loop 3-5x slower)."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env.setdefault("OMP_NUM_THREADS", "1")
    return env


def execute_notebook(path, timeout=600, progress=None):
    """Execute ``path`` in place; return the seconds it took. Raises on a cell error, a hygiene
    problem or a change of the file's sources during the run, leaving the file untouched.
    ``progress``: None, "line" or "lines" (see :class:`Progress`)."""
    from nbclient import NotebookClient

    path = Path(path).resolve()
    nb = bookutils.read(path)
    sources_before = bookutils.sources_hash(nb)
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
    show = Progress(path.name, len(nb.cells), progress)
    client = NotebookClient(
        nb, timeout=timeout, kernel_name="python3", allow_errors=False, record_timing=False,
        extra_arguments=KERNEL_ARGS, resources={"metadata": {"path": str(path.parent)}},
        on_cell_start=show)
    start = time.perf_counter()
    try:
        client.execute(env=kernel_env(), cwd=str(path.parent))
    finally:
        show.done()
    seconds = time.perf_counter() - start
    for cell in nb.cells:
        if cell.cell_type == "code":
            cell.outputs = bookutils.merge_streams(cell.outputs)
    for cell in added:
        cell.metadata["tags"].remove("raises-exception")
        if not cell.metadata["tags"]:
            del cell.metadata["tags"]
    problems = bookutils.hygiene_problems(nb, "solution")
    if problems:
        raise RuntimeError(f"{path.name} breaks the notebook rules:\n  " + "\n  ".join(problems))
    if bookutils.sources_hash(bookutils.read(path)) != sources_before:
        raise RuntimeError(f"{path} was changed on disk while it ran (saved from an editor?); "
                           "not overwritten: run book/execute.py again")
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
    parser.add_argument("--force", action="store_true",
                        help="regenerate edited chapters too, keeping a backup of each")
    parser.add_argument("--keep-going", action="store_true",
                        help="after a failing notebook, run the others anyway")
    parser.add_argument("--progress", action="store_true",
                        help="one progress line per cell (default: one updating line, and only "
                             "on a terminal)")
    args = parser.parse_args(argv)

    os.environ.pop("MPLBACKEND", None)
    paths = select(bookutils.list_notebooks(args.solutions), args.notebooks)
    if not paths:
        print(f"no notebooks in {args.solutions}")
    if not args.no_chapters and not args.force:
        wanted = make_chapters.expected(args.solutions, args.chapters, [p.stem for p in paths])
        conflicts = make_chapters.edited(wanted)
        if conflicts:
            for line in make_chapters.refusal(conflicts):
                print(line.replace("make_chapters.py --force", "execute.py ... --force"),
                      file=sys.stderr)
            print("nothing was executed", file=sys.stderr)
            return 1
    progress = "lines" if args.progress else ("line" if sys.stderr.isatty() else None)
    total, failed, done = 0.0, [], []
    for path in paths:
        print(f"{path.name} ...", end=" " if progress != "lines" else "\n", flush=True)
        try:
            seconds = execute_notebook(path, timeout=args.timeout, progress=progress)
        except Exception as exc:  # noqa: BLE001 - report it, write nothing more, exit 1
            print("FAILED", flush=True)
            print(f"\n{path}: {type(exc).__name__}: {exc}\n", file=sys.stderr, flush=True)
            failed.append(path.name)
            if not args.keep_going:
                break
            continue
        done.append(path)
        total += seconds
        print(f"{seconds:6.1f} s", flush=True)
        if not args.no_chapters:
            make_chapters.run(args.solutions, args.chapters, None, force=args.force,
                              only=[path.stem])
    if len(done) > 1:
        print(f"total {total:.1f} s")
    if not args.no_chapters and not failed and args.toc is not None:
        toc = Path(args.toc)
        text = make_chapters.toc_file(args.solutions)
        if not toc.exists() or toc.read_text(encoding="utf-8") != text:
            bookutils.write_text(toc, text)
            print(f"wrote {toc}")
    if failed:
        skipped = [p.name for p in paths if p not in done and p.name not in failed]
        print(f"FAILED (left unchanged, with their chapters): {', '.join(failed)}"
              + (f"; not run: {', '.join(skipped)}" if skipped else ""), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
