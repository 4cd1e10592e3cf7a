"""Build the offline HTML book with Jupyter Book 1.x.

    python book/build_html.py                 # -> book/_build/html/index.html
    python book/build_html.py --out DIR       # -> DIR/_build/html/index.html
    python book/build_html.py --strict        # Sphinx warnings are errors

The book shows the *solved* notebooks from ``solutions/`` with their stored outputs (a reader
wants to see the results; students get ``chapters/`` to work in). Jupyter Book only reads files
under its source folder, so the build assembles a staging folder, ``book/_build/src`` (never
committed: ``book/_build/`` is git-ignored), from ``book/``'s pages and configuration and copies
of the solution notebooks, with a table of contents written from the notebooks actually there. Notebooks are not executed
(``execute_notebooks: "off"``): run ``book/execute.py`` first if they are stale. The pages work
offline; only the maths needs a network connection (MathJax is loaded from a CDN).
"""
import argparse
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402

PAGES = ["_config.yml", "intro.md", "notation.md"]


def _sync(path, data):
    """Write ``data`` (bytes) to ``path`` unless it already holds exactly that."""
    if not path.exists() or path.read_bytes() != data:
        path.write_bytes(data)


def stage(src, solutions=bookutils.SOLUTIONS, book=bookutils.BOOK):
    """Make ``src`` hold exactly the book's pages, the solution notebooks and a _toc.yml listing
    them. Unchanged files are left alone, so Sphinx rebuilds only what changed. Returns the
    notebook stems."""
    src = Path(src)
    src.mkdir(parents=True, exist_ok=True)
    notebooks = bookutils.list_notebooks(solutions)
    wanted = {name: (Path(book) / name).read_bytes() for name in PAGES}
    wanted.update({p.name: p.read_bytes() for p in notebooks})
    wanted["_toc.yml"] = bookutils.toc_text(p.name for p in notebooks).encode()
    for old in src.iterdir():
        if old.name not in wanted:
            shutil.rmtree(old) if old.is_dir() else old.unlink()
    for name, data in wanted.items():
        _sync(src / name, data)
    return [p.stem for p in notebooks]


def jupyter_book():
    exe = Path(sys.executable).with_name("jupyter-book")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "jupyter_book"]


def build(out=bookutils.BOOK, solutions=bookutils.SOLUTIONS, strict=False, quiet=False):
    """Build the HTML book into ``out/_build/html`` (staging in ``out/_build/src``); returns
    (path of index.html, notebook stems)."""
    out = Path(out).resolve()
    stems = stage(out / "_build" / "src", solutions)
    cmd = jupyter_book() + ["build", str(out / "_build" / "src"), "--builder", "html",
                            "--path-output", str(out)]
    if strict:
        cmd.append("--warningiserror")
    if quiet:
        cmd.append("--quiet")
    subprocess.run(cmd, check=True)
    return out / "_build" / "html" / "index.html", stems


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=bookutils.BOOK,
                        help="the book goes to OUT/_build/html (default: book/)")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    parser.add_argument("--strict", action="store_true", help="fail on any Sphinx warning")
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        index, stems = build(args.out, args.solutions, strict=args.strict, quiet=args.quiet)
    except subprocess.CalledProcessError as exc:
        print(f"jupyter-book failed (exit {exc.returncode})", file=sys.stderr)
        return 1
    print(f"built {len(stems)} notebook(s) in {time.perf_counter() - start:.1f} s: {index}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
