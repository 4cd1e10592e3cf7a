"""Label every check cell of the solution notebooks, then regenerate their chapters.

    python book/label_checks.py            # label solutions/, regenerate the changed chapters
    python book/label_checks.py --check    # exit 1, listing the cells without the label

A check cell (a code cell that calls ``check(...)`` from minigps_book) stores, in the solution and
so in the chapter, the verdict of a correct solution ("all 5 cases passed") even above an unsolved
stub. Its first line must say so: ``minigps_book.CHECK_LABEL``,

    # CHECK: the output stored below is what a correct solution prints; run this cell to check yours.

This script puts that line first in every check cell that lacks it (replacing an older ``# CHECK:``
line), changes nothing else (cell ids, outputs and execution counts are kept: a comment changes no
output) and is idempotent: a second run changes nothing. The chapters are regenerated with
``make_chapters.py`` before (to record the hash of chapters written before hashes existed) and
after labelling; an edited chapter stops it, as make_chapters.py would (``--force`` keeps backups).
"""
import argparse
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402
import make_chapters  # noqa: E402


# Cases built from a list of kinds, ``[make(rng, kind) for i, kind in enumerate(KINDS)]``, become
# named cases, ``[Case(kind, make(rng, kind)) ...]``, so that a failing check names the kind.
KIND_LIST = re.compile(r"\[(?!Case\()(\w+)\((np\.random\.default_rng\([^()]*\)), kind\) "
                       r"for i, kind in enumerate\((\w+)\)\]")
IMPORT = re.compile(r"^from minigps_book import (.+)$", re.MULTILINE)


def name_kinds(nb):
    """Wrap cases made from a list of kinds in ``Case(kind, ...)`` and import Case; return the
    number of cells changed."""
    changed = 0
    for cell in nb.cells:
        if cell.cell_type == "code" and KIND_LIST.search(cell.source):
            cell.source = KIND_LIST.sub(r"[Case(kind, \1(\2, kind)) for i, kind in enumerate(\3)]",
                                        cell.source)
            changed += 1
    if changed:
        for cell in nb.cells:
            m = IMPORT.search(cell.source) if cell.cell_type == "code" else None
            if m:
                names = [n.strip() for n in m.group(1).split(",")]
                if "Case" not in names:
                    names = sorted(names + ["Case"], key=lambda n: (n[0].islower(), n))
                    cell.source = IMPORT.sub(f"from minigps_book import {', '.join(names)}",
                                             cell.source, count=1)
                    changed += 1
                break
    return changed


def label_notebook(nb):
    """Put the label first in every check cell of ``nb`` (and name the kinds of cases built
    from a list of kinds); return the number of cells changed."""
    changed = name_kinds(nb)
    for cell in nb.cells:
        if not bookutils.is_check_cell(cell):
            continue
        lines = cell.source.split("\n")
        if lines[0] == bookutils.CHECK_LABEL:
            continue
        if lines[0].startswith("# CHECK:"):
            lines = lines[1:]
        cell.source = "\n".join([bookutils.CHECK_LABEL] + lines)
        changed += 1
    return changed


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 if unlabelled")
    parser.add_argument("--force", action="store_true",
                        help="regenerate edited chapters too, keeping a backup of each")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    parser.add_argument("--chapters", type=Path, default=bookutils.CHAPTERS)
    parser.add_argument("--toc", type=Path, default=bookutils.BOOK / "_toc.yml")
    args = parser.parse_args(argv)
    paths = bookutils.list_notebooks(args.solutions)
    if not args.check and make_chapters.run(args.solutions, args.chapters, args.toc,
                                            force=args.force, out=print):
        return 1
    missing = 0
    for path in paths:
        nb = bookutils.read(path)
        changed = label_notebook(nb)
        missing += changed
        if changed and args.check:
            print(f"{path}: {changed} cell(s) to label (or cases to name)")
        elif changed:
            bookutils.write(nb, path)
            print(f"labelled {changed} check cell(s) in {path}")
    if args.check:
        return 1 if missing else 0
    if not missing:
        print("every check cell is labelled")
    return 1 if make_chapters.run(args.solutions, args.chapters, args.toc, force=args.force,
                                  out=print) else 0


if __name__ == "__main__":
    sys.exit(main())
