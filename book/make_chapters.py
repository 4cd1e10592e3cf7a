"""Generate the student chapters from the solution notebooks, and the book's table of contents.

    python book/make_chapters.py            # write chapters/NN_*.ipynb and book/_toc.yml
    python book/make_chapters.py --check    # exit 1, listing what differs, if anything is stale

For every ``solutions/NN_name.ipynb`` this writes ``chapters/NN_name.ipynb``: the same notebook
(stored outputs, metadata and cell ids included) except that in code cells each region from a
``### BEGIN SOLUTION`` line to its ``### END SOLUTION`` line becomes

    # YOUR CODE HERE
    raise NotImplementedError()

indented like the BEGIN line. Output is deterministic (nbformat's JSON), so regenerating an
unchanged notebook changes nothing. Chapters without a solution are reported; ``--prune``
deletes them.
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402


def expected(solutions, chapters):
    """{path: text} of every file the generator would write."""
    files = {}
    for path in bookutils.list_notebooks(solutions):
        try:
            chapter = bookutils.make_chapter(bookutils.read(path))
        except bookutils.SolutionMarkerError as exc:
            raise SystemExit(f"{path}: {exc}") from None
        files[bookutils.chapter_path(path, chapters)] = bookutils.dumps(chapter)
    return files


def orphans(solutions, chapters):
    names = {p.name for p in bookutils.list_notebooks(solutions)}
    return [p for p in bookutils.list_notebooks(chapters) if p.name not in names]


def toc_file(solutions):
    return bookutils.toc_text(p.name for p in bookutils.list_notebooks(solutions))


def run(solutions=bookutils.SOLUTIONS, chapters=bookutils.CHAPTERS, toc=bookutils.BOOK / "_toc.yml",
        check=False, prune=False, out=print):
    """Generate (or with ``check`` compare); return the list of stale or orphaned paths."""
    solutions, chapters = Path(solutions), Path(chapters)
    files = expected(solutions, chapters)
    if toc is not None:
        files[Path(toc)] = toc_file(solutions)
    stale = [p for p, text in files.items()
             if not p.exists() or p.read_text(encoding="utf-8") != text]
    extra = orphans(solutions, chapters)
    if check:
        for p in stale:
            out(f"stale: {p} differs from what make_chapters.py generates" if p.exists()
                else f"missing: {p}")
        for p in extra:
            out(f"orphan: {p} has no solution notebook")
        return stale + extra
    for p in stale:
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(files[p], encoding="utf-8")
        out(f"wrote {p}")
    for p in extra:
        if prune:
            p.unlink()
            out(f"deleted {p} (no solution notebook)")
        else:
            out(f"warning: {p} has no solution notebook (--prune deletes it)")
    if not stale:
        out(f"{len(files)} file(s) already up to date")
    return []


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a chapter or the toc is stale or orphaned")
    parser.add_argument("--prune", action="store_true",
                        help="delete chapters whose solution notebook is gone")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    parser.add_argument("--chapters", type=Path, default=bookutils.CHAPTERS)
    parser.add_argument("--toc", type=Path, default=bookutils.BOOK / "_toc.yml",
                        help="where to write the table of contents")
    parser.add_argument("--no-toc", action="store_true", help="do not write the table of contents")
    args = parser.parse_args(argv)
    problems = run(args.solutions, args.chapters, None if args.no_toc else args.toc,
                   check=args.check, prune=args.prune)
    if args.check:
        if problems:
            print("run: python book/make_chapters.py", file=sys.stderr)
            return 1
        print("chapters and table of contents are up to date")
    return 0


if __name__ == "__main__":
    sys.exit(main())
