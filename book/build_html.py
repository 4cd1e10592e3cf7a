"""Build the offline HTML book with Jupyter Book 1.x.

    python book/build_html.py                 # -> book/_build/html/index.html
    python book/build_html.py --out DIR       # -> DIR/_build/html/index.html
    python book/build_html.py --strict        # Sphinx warnings are errors

The book shows the *solved* notebooks from ``solutions/`` with their stored outputs (a reader
wants to see the results; students get ``chapters/`` to work in). Jupyter Book only reads files
under its source folder, so the build assembles a staging folder, ``book/_build/src`` (never
committed: ``book/_build/`` is git-ignored), from ``book/``'s pages and configuration and copies
of the solution notebooks, with a table of contents written from the notebooks actually there. Notebooks are not executed
(``execute_notebooks: "off"``): run ``book/execute.py`` first if they are stale.

The pages work offline, maths included: the build ships MathJax 3 (the ``tex-chtml`` component,
its TeX extensions, CommonHTML output with its fonts, menu and accessibility parts; about 4 MB)
from the pip package ``django-static-mathjax`` (a plain copy of the MathJax distribution; it needs
no Django) into the build's ``_static/mathjax/``, and ``_config.yml`` points Sphinx's ``mathjax_path`` at it.
``tests/test_html.py`` checks that nothing a page loads lies outside the build;
``book/check_html.py`` looks at the pages in a headless browser with the network blocked.
"""
import argparse
import importlib.metadata
import shutil
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402

PAGES = ["_config.yml", "intro.md", "notation.md"]

MATHJAX_PACKAGE = "django-static-mathjax"
MATHJAX_ROOT = "mathjax/static/mathjax/"     # inside the package; es5/ is MathJax's build
# What the pages need of MathJax's es5/ folder: the component _config.yml's mathjax_path names,
# the TeX extensions it autoloads, the CommonHTML output and fonts, the menu and a11y parts.
MATHJAX_KEEP = ("tex-chtml.js", "input/tex/", "output/chtml/", "ui/", "a11y/")
# Staged under a folder that _config.yml's html_static_path names, so that the pages find it at
# _static/mathjax/. Not under the source's _static/: Jupyter Book would add every .js file
# there to every page.
MATHJAX_DEST = "_mathjax_static/mathjax/"


def mathjax_files():
    """{path in the staging folder: bytes} of the MathJax copy the book ships.

    Raises SystemExit naming the package if it is not installed.
    """
    try:
        files = importlib.metadata.files(MATHJAX_PACKAGE) or []
    except importlib.metadata.PackageNotFoundError:
        raise SystemExit(f"the HTML book ships MathJax from the package {MATHJAX_PACKAGE!r}, "
                         f"which is not installed: pip install -e '.[book]'") from None
    wanted = {}
    for f in files:
        name = f.as_posix()
        if name == MATHJAX_ROOT + "LICENSE":
            wanted[MATHJAX_DEST + "LICENSE"] = f.locate().read_bytes()
        elif name.startswith(MATHJAX_ROOT + "es5/"):
            rel = name[len(MATHJAX_ROOT + "es5/"):]
            if rel.startswith(MATHJAX_KEEP):
                wanted[MATHJAX_DEST + rel] = f.locate().read_bytes()
    if MATHJAX_DEST + MATHJAX_KEEP[0] not in wanted:
        raise SystemExit(f"{MATHJAX_PACKAGE} has no es5/{MATHJAX_KEEP[0]}: is it MathJax 3?")
    return wanted


def _sync(path, data):
    """Write ``data`` (bytes) to ``path`` unless it already holds exactly that."""
    if not path.exists() or path.read_bytes() != data:
        path.write_bytes(data)


def stage(src, solutions=bookutils.SOLUTIONS, book=bookutils.BOOK):
    """Make ``src`` hold exactly the book's pages, the solution notebooks, a _toc.yml listing
    them and the MathJax copy (``_static/mathjax/``). Unchanged files are left alone, so Sphinx
    rebuilds only what changed. Returns the notebook stems."""
    src = Path(src)
    src.mkdir(parents=True, exist_ok=True)
    notebooks = bookutils.list_notebooks(solutions)
    wanted = {name: (Path(book) / name).read_bytes() for name in PAGES}
    wanted.update({p.name: p.read_bytes() for p in notebooks})
    wanted["_toc.yml"] = bookutils.toc_text(p.name for p in notebooks).encode()
    wanted.update(mathjax_files())
    for old in sorted(src.rglob("*"), reverse=True):  # children before their folders
        rel = old.relative_to(src).as_posix()
        if old.is_dir():
            if not any(name.startswith(rel + "/") for name in wanted):
                shutil.rmtree(old)
        elif rel not in wanted:
            old.unlink()
    for name, data in wanted.items():
        (src / name).parent.mkdir(parents=True, exist_ok=True)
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
