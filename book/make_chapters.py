"""Generate the student chapters from the solution notebooks, and the book's table of contents.

    python book/make_chapters.py            # write chapters/NN_*.ipynb and book/_toc.yml
    python book/make_chapters.py 03 lqr     # only these chapters (number, name or part of it)
    python book/make_chapters.py --check    # exit 1, listing what differs, if anything is stale
    python book/make_chapters.py --force    # overwrite edited chapters, keeping a backup of each

For every ``solutions/NN_name.ipynb`` this writes ``chapters/NN_name.ipynb``: the same notebook
(stored outputs, notebook and cell metadata, cell ids included) except that in code cells each
region from a ``### BEGIN SOLUTION`` line to its ``### END SOLUTION`` line becomes

    # YOUR CODE HERE
    raise NotImplementedError()

indented like the BEGIN line, and that its metadata records the hash of the generated sources
(``minigps.sources_sha256``). Output is deterministic (nbformat's JSON), so regenerating an
unchanged notebook changes nothing.

**No work is lost.** A chapter whose code or text (the cells' sources, added, deleted or moved
cells) differs both from what it was generated with (the stored hash) and from what would be
written now counts as *edited*: then nothing at all is written, the edited chapters are listed,
and the exit status is 1. Outputs, execution counts and metadata that Jupyter changes on a run or
a save are not edits. ``--force`` overwrites edited chapters after copying each to
``chapters/NN_name.backup-YYYYmmdd-HHMMSS.ipynb`` next to it. Chapters without a solution are
reported; ``--prune`` deletes them (an edited one only with ``--force``, after a backup).
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402

FORCE_HINT = "python book/make_chapters.py --force"


def select(paths, wanted):
    """The notebooks among ``paths`` matching any of ``wanted`` (a number like 2 or 02, a stem,
    or part of a name); all of them if ``wanted`` is empty (None or [])."""
    if not wanted:
        return list(paths)
    chosen = []
    for w in wanted:
        w = Path(str(w)).name.removesuffix(".ipynb")
        hits = [p for p in paths
                if (w.isdigit() and int(p.name[:2]) == int(w)) or w in p.stem]
        if not hits:
            raise SystemExit(f"no solution notebook matches {w!r}")
        chosen += [p for p in hits if p not in chosen]
    return sorted(chosen)


def expected(solutions, chapters, only=None):
    """{chapter path: chapter notebook} of every chapter the generator would write."""
    notebooks = {}
    for path in select(bookutils.list_notebooks(solutions), only):
        try:
            chapter = bookutils.make_chapter(bookutils.read(path))
        except bookutils.SolutionMarkerError as exc:
            raise SystemExit(f"{path}: {exc}") from None
        notebooks[bookutils.chapter_path(path, chapters)] = chapter
    return notebooks


def orphans(solutions, chapters):
    names = {p.name for p in bookutils.list_notebooks(solutions)}
    return [p for p in bookutils.list_notebooks(chapters) if p.name not in names]


def toc_file(solutions):
    return bookutils.toc_text(p.name for p in bookutils.list_notebooks(solutions))


def edited(chapters_to_write):
    """The chapter paths (among ``{path: new notebook}``) that hold somebody's edits."""
    return [p for p, nb in chapters_to_write.items() if bookutils.edited_since_generated(p, nb)]


def refusal(paths, what="overwrite"):
    lines = [f"refused: {p} was edited since make_chapters.py generated it (its code or text "
             f"differ); nothing was written" for p in paths]
    lines.append(f"to {what} it anyway, keeping the edited file as a backup next to it "
                 f"(NN_name.backup-<date>-<time>.ipynb): {FORCE_HINT}")
    return lines


def run(solutions=bookutils.SOLUTIONS, chapters=bookutils.CHAPTERS, toc=bookutils.BOOK / "_toc.yml",
        check=False, prune=False, force=False, only=None, out=print):
    """Generate (or with ``check`` compare) the chapters of ``only`` (all if None) and the toc.

    Returns the list of paths that are stale, orphaned or (when writing) edited and so refused;
    empty when everything was written or was already up to date."""
    solutions, chapters = Path(solutions), Path(chapters)
    notebooks = expected(solutions, chapters, only)
    files = {p: bookutils.dumps(nb) for p, nb in notebooks.items()}
    if toc is not None:
        files[Path(toc)] = toc_file(solutions)
    stale = [p for p, text in files.items()
             if not p.exists() or p.read_text(encoding="utf-8") != text]
    conflicts = edited({p: notebooks[p] for p in stale if p in notebooks})
    extra = orphans(solutions, chapters) if not only else []
    if check:
        for p in stale:
            if p in conflicts:
                out(f"edited: {p} differs from what make_chapters.py generates and was edited "
                    "since it was generated (make_chapters.py refuses to overwrite it without "
                    "--force)")
            else:
                out(f"stale: {p} differs from what make_chapters.py generates" if p.exists()
                    else f"missing: {p}")
        for p in extra:
            out(f"orphan: {p} has no solution notebook")
        return stale + extra
    edited_orphans = [p for p in extra if prune and bookutils.edited_since_generated(p)]
    if (conflicts or edited_orphans) and not force:
        for line in refusal(conflicts + edited_orphans,
                            "overwrite" if conflicts else "delete"):
            out(line)
        return conflicts + edited_orphans
    for p in stale:
        p.parent.mkdir(parents=True, exist_ok=True)
        if p in conflicts:
            out(f"kept the edited {p.name} as {bookutils.keep_backup(p)}")
        bookutils.write_text(p, files[p])
        out(f"wrote {p}")
    for p in extra:
        if prune:
            if p in edited_orphans:
                out(f"kept the edited {p.name} as {bookutils.keep_backup(p)}")
            p.unlink()
            out(f"deleted {p} (no solution notebook)")
        else:
            out(f"warning: {p} has no solution notebook (--prune deletes it)")
    if not stale:
        out(f"{len(files)} file(s) already up to date")
    return []


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("notebooks", nargs="*",
                        help="only these chapters (number, name or part of it; default all)")
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 if a chapter or the toc is stale or orphaned")
    parser.add_argument("--force", action="store_true",
                        help="overwrite (or with --prune delete) edited chapters, after copying "
                             "each to NN_name.backup-<date>-<time>.ipynb next to it")
    parser.add_argument("--prune", action="store_true",
                        help="delete chapters whose solution notebook is gone")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    parser.add_argument("--chapters", type=Path, default=bookutils.CHAPTERS)
    parser.add_argument("--toc", type=Path, default=bookutils.BOOK / "_toc.yml",
                        help="where to write the table of contents")
    parser.add_argument("--no-toc", action="store_true", help="do not write the table of contents")
    args = parser.parse_args(argv)
    problems = run(args.solutions, args.chapters, None if args.no_toc else args.toc,
                   check=args.check, prune=args.prune, force=args.force,
                   only=args.notebooks or None)
    if args.check:
        if problems:
            print("run: python book/make_chapters.py", file=sys.stderr)
            return 1
        print("chapters and table of contents are up to date")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
