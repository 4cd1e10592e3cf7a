"""Course assignments with points: the book's notebooks as nbgrader assignments.

    python book/grading.py mark               # write the points of book/points.yml into solutions/
    python book/grading.py mark --check       # exit 1, saying what, if a notebook is not marked
    python book/grading.py course DIR [NN..]  # make/update an nbgrader course from solutions/
    python book/grading.py scores DIR         # every student's points per exercise, after autograde

book/INSTRUCTORS.md is the step-by-step workflow. What this module decides:

- **Points** live in one place, ``book/points.yml`` (notebook stem -> exercise -> points). An
  exercise is the code cell holding ``### BEGIN SOLUTION`` (named after the first function it
  defines); its graded cell is the next code cell with a line starting ``check(``. ``mark`` gives
  the first nbgrader's solution metadata (grade_id = the exercise's name) and the second its
  autograded-test metadata with the points (grade_id ``check_<name>``), removes nbgrader
  metadata from every other cell, and writes a notebook only when that changes it; running it
  twice changes nothing. The student chapters inherit the metadata through make_chapters.py.
- **The student version** is the same whichever way it is made: nbgrader's ``generate_assignment``
  with this course configuration keeps the stored outputs (nbgrader would clear them; the chapters
  keep them) and matches only whole ``### BEGIN SOLUTION`` lines, so its release notebook has the
  cell sources and outputs of ``book/make_chapters.py``'s chapter (tests/test_grading.py checks it).
- **Answers graded by hand** (open exercises): a markdown cell with a ``### BEGIN SOLUTION`` /
  ``### END SOLUTION`` region (the model answer; the chapter shows "YOUR ANSWER HERE" instead)
  and a line ``<!-- graded by hand: NAME -->`` naming it, or a code cell with a solution region
  and a line ``# GRADED BY HAND`` (named after the first function it defines; no check cell).
  ``mark`` gives such a cell nbgrader's manually graded answer metadata (solution and grade,
  with the points of ``NAME`` in points.yml); nbgrader's formgrader then shows it for a score by
  hand, and ``scores`` lists it as "to grade" until it has one (an answer left as released
  scores 0 automatically).
- **Scoring**: a check cell prints a verdict and never raises, so that "Run All" on an unsolved
  chapter runs on, and the cell then picks the reference implementation for the rest of the
  notebook (``choose``). For autograding, :class:`StrictChecks` appends to each graded cell one
  assertion that the function it checked passed, after the cell's ``choose`` line has run, so a
  wrong answer fails its own graded cell (0 points) while a later exercise that builds on it
  still runs on the reference. (The ``MINIGPS_STRICT_CHECKS=1`` switch raises inside ``check``,
  before ``choose``: under it one wrong answer would also fail every later exercise that uses the
  chosen function; the course configuration therefore unsets it.)
"""
import argparse
import copy
import os
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402

POINTS = bookutils.BOOK / "points.yml"
SCHEMA_VERSION = 3
DEFINES = re.compile(r"^def ([A-Za-z_]\w*)\s*\(", re.M)
ANSWER = bookutils.ANSWER_MARK
BY_HAND = re.compile(r"^[ \t]*# GRADED BY HAND[ \t]*$", re.M)
CHECKS = re.compile(r"^check\(\s*([A-Za-z_]\w*)", re.M)
STRICT_MARK = "# Added for autograding (book/grading.py):"


class GradingError(ValueError):
    """The notebooks and book/points.yml disagree."""


def load_points(path=POINTS):
    """{notebook stem: {exercise: points}} from a points file."""
    import yaml

    data = yaml.safe_load(Path(path).read_text(encoding="utf-8")) or {}
    if not isinstance(data, dict):
        raise GradingError(f"{path}: expected notebook -> exercise -> points")
    for stem, exercises in data.items():
        if not isinstance(exercises, dict) or not exercises:
            raise GradingError(f"{path}: {stem} must map exercise names to points")
        for name, points in exercises.items():
            if isinstance(points, bool) or not isinstance(points, (int, float)) or points <= 0:
                raise GradingError(f"{path}: {stem}.{name} has points {points!r}, expected a "
                                   "positive number")
    return data


def answers(nb):
    """[(answer name, cell index)] of the answers graded by hand (module docstring)."""
    found = []
    for i, c in enumerate(nb.cells):
        if c.cell_type == "markdown" and ANSWER.search(c.source):
            names = ANSWER.findall(c.source)
            if len(names) != 1 or not bookutils.solution_regions(c.source):
                raise GradingError(f"cell {i + 1}: a written answer needs exactly one line "
                                   "'<!-- graded by hand: NAME -->' and a solution region (its model answer)")
            found.append((names[0], i))
        elif c.cell_type == "code" and BY_HAND.search(c.source) and bookutils.solution_regions(c.source):
            names = DEFINES.findall(c.source)
            if not names:
                raise GradingError(f"cell {i + 1}: a code answer graded by hand that defines no function")
            found.append((names[0], i))
    return found


def exercises(nb):
    """[(exercise name, solution cell index, graded cell index)] of a solution notebook (the
    autograded exercises; ``answers`` lists those graded by hand)."""
    found = []
    cells = nb.cells
    solutions = [i for i, c in enumerate(cells)
                 if c.cell_type == "code" and bookutils.solution_regions(c.source)
                 and not BY_HAND.search(c.source)]
    for k, i in enumerate(solutions):
        names = DEFINES.findall(cells[i].source)
        if not names:
            raise GradingError(f"cell {i + 1}: a solution cell that defines no function")
        stop = solutions[k + 1] if k + 1 < len(solutions) else len(cells)
        graded = [j for j in range(i + 1, stop)
                  if cells[j].cell_type == "code" and CHECKS.search(cells[j].source)]
        if not graded:
            raise GradingError(f"cell {i + 1} ({names[0]}): no check cell (a line starting "
                               "'check(') after it")
        found.append((names[0], i, graded[0]))
    return found


def solution_metadata(name):
    return {"grade": False, "grade_id": name, "locked": False, "schema_version": SCHEMA_VERSION,
            "solution": True, "task": False}


def graded_metadata(name, points):
    return {"grade": True, "grade_id": f"check_{name}", "locked": True, "points": points,
            "schema_version": SCHEMA_VERSION, "solution": False, "task": False}


def answer_metadata(name, points):
    return {"grade": True, "grade_id": name, "locked": False, "points": points,
            "schema_version": SCHEMA_VERSION, "solution": True, "task": False}


def marked(nb, points):
    """A copy of ``nb`` with the nbgrader metadata for ``points`` ({exercise: points})."""
    nb = copy.deepcopy(nb)
    found = exercises(nb)
    by_hand = answers(nb)
    names = [name for name, _, _ in found] + [name for name, _ in by_hand]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise GradingError(f"two exercises are named {duplicates[0]!r}")
    unpriced = [n for n in names if n not in points]
    if unpriced:
        raise GradingError(f"exercise(s) {', '.join(unpriced)} have no points in points.yml")
    gone = [n for n in points if n not in names]
    if gone:
        raise GradingError(f"points.yml names {', '.join(gone)}, not an exercise here "
                           f"(exercises: {', '.join(names)})")
    wanted = {}
    for name, i, j in found:
        wanted[i] = solution_metadata(name)
        wanted[j] = graded_metadata(name, points[name])
    for name, i in by_hand:
        wanted[i] = answer_metadata(name, points[name])
    for index, cell in enumerate(nb.cells):
        if index in wanted:
            cell.metadata["nbgrader"] = wanted[index]
        else:
            cell.metadata.pop("nbgrader", None)
    return nb


def mark(solutions=bookutils.SOLUTIONS, points=POINTS, check=False, out=print):
    """Mark (or with ``check`` verify) every notebook; return the paths that were (or would be)
    changed. Raises GradingError if points.yml and the notebooks disagree."""
    table = load_points(points)
    paths = bookutils.list_notebooks(solutions)
    missing = sorted(set(table) - {p.stem for p in paths})
    if missing:
        raise GradingError(f"points.yml names notebook(s) not in {solutions}: {', '.join(missing)}")
    changed = []
    for path in paths:
        if path.stem not in table:
            raise GradingError(f"{path.name}: no entry in points.yml")
        nb = bookutils.read(path)
        try:
            new = marked(nb, table[path.stem])
        except (GradingError, bookutils.SolutionMarkerError) as exc:
            raise GradingError(f"{path.name}: {exc}") from None
        if bookutils.dumps(new) == bookutils.dumps(nb):
            continue
        changed.append(path)
        if check:
            out(f"not marked: {path} (run: python book/grading.py mark)")
        else:
            bookutils.write(new, path)
            total = sum(table[path.stem].values())
            out(f"marked {path}: {len(table[path.stem])} exercise(s), {total:g} points")
    if not changed:
        out(f"{len(paths)} notebook(s) already marked")
    return changed


# ---------------------------------------------------------------------------------------------
# nbgrader

def _strict_checks_class():
    """The StrictChecks preprocessor (a function, so that nbgrader is imported only if used)."""
    from nbgrader import utils
    from nbgrader.preprocessors import NbGraderPreprocessor

    class StrictChecks(NbGraderPreprocessor):
        """Autograde step (before Execute): append to each graded code cell an assertion that
        every function it passes to ``check`` passed that check, so a wrong or missing answer
        makes its graded cell fail, after the cell has picked the reference for what follows."""

        def preprocess_cell(self, cell, resources, index):
            if cell.cell_type == "code" and utils.is_grade(cell) and not utils.is_solution(cell):
                cell.source = strict_source(cell.source)
            return cell, resources

    return StrictChecks


def strict_source(source):
    """``source`` with the grading assertions appended (unchanged if it checks nothing)."""
    names = list(dict.fromkeys(CHECKS.findall(source)))
    if not names or STRICT_MARK in source:
        return source
    lines = [f"{STRICT_MARK} this cell scores only if the check above passed.",
             "import minigps_book as _minigps_book"]
    for name in names:
        lines.append(f"assert _minigps_book.choose({name}, None, quiet=True) is {name}, "
                     f"\"{name} did not pass its check\"")
    return source.rstrip("\n") + "\n\n" + "\n".join(lines)


def configure(c, timeout=900):
    """Set the nbgrader configuration ``c`` of a minigps course (called from the course's
    nbgrader_config.py, which ``course`` writes)."""
    from nbgrader.converters import Autograde, GenerateAssignment
    from nbgrader.preprocessors import ClearOutput, Execute

    generate = GenerateAssignment.class_traits()["preprocessors"].default()
    c.GenerateAssignment.preprocessors = [p for p in generate if p is not ClearOutput]
    steps = list(Autograde.class_traits()["autograde_preprocessors"].default())
    steps.insert(steps.index(Execute), _strict_checks_class())
    c.Autograde.autograde_preprocessors = steps
    # whole lines only, as make_chapters.py ("### BEGIN SOLUTION" inside a comment is not one)
    c.ClearSolutions.begin_solution_delimeter = "### BEGIN SOLUTION"
    c.ClearSolutions.end_solution_delimeter = "### END SOLUTION"
    c.Execute.timeout = timeout  # seconds per cell; nbgrader's default of 30 is too short
    # The kernels nbgrader starts inherit this environment: one BLAS thread (as the tests and
    # book/execute.py), figures kept, and no strict checks (see the module docstring).
    os.environ["OMP_NUM_THREADS"] = os.environ.get("OMP_NUM_THREADS", "1")
    os.environ.pop("MPLBACKEND", None)
    os.environ.pop("MINIGPS_STRICT_CHECKS", None)


CONFIG_TEMPLATE = '''\
# nbgrader configuration of a minigps course, written by book/grading.py (see book/INSTRUCTORS.md).
import sys

sys.path.insert(0, {book!r})

c = get_config()  # noqa: F821
c.CourseDirectory.course_id = {course_id!r}
try:
    import grading  # book/grading.py of the minigps repository

    grading.configure(c)
except Exception as exc:  # nbgrader would log it and go on with its defaults: wrong scores
    raise SystemExit(f"{{__file__}}: the minigps grading configuration failed: {{exc!r}}") from exc

# Release and collect through an exchange folder shared with the students (nbgrader's default
# is /srv/nbgrader/exchange); not needed if you collect submissions by hand.
# c.Exchange.root = "/srv/nbgrader/exchange"
'''


def course(folder, numbers=None, solutions=bookutils.SOLUTIONS, course_id="minigps", out=print):
    """Create or update an nbgrader course folder: ``nbgrader_config.py`` (kept if present) and
    ``source/<stem>/<stem>.ipynb`` for the chosen solution notebooks (all by default; ``numbers``
    like ``["03", "05"]``). Each notebook must be marked. Returns the assignment names."""
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    config = folder / "nbgrader_config.py"
    if not config.exists():
        config.write_text(CONFIG_TEMPLATE.format(book=str(bookutils.BOOK), course_id=course_id),
                          encoding="utf-8")
        out(f"wrote {config}")
    paths = bookutils.list_notebooks(solutions)
    if numbers:
        numbers = {f"{int(n):02d}" for n in numbers}
        paths = [p for p in paths if p.name[:2] in numbers]
        if not paths:
            raise GradingError(f"no solution notebook numbered {', '.join(sorted(numbers))}")
    names = []
    for path in paths:
        nb = bookutils.read(path)
        if not any("nbgrader" in c.metadata for c in nb.cells):
            raise GradingError(f"{path.name} has no nbgrader metadata: run "
                               "python book/grading.py mark")
        target = folder / "source" / path.stem / path.name
        target.parent.mkdir(parents=True, exist_ok=True)
        text = bookutils.dumps(nb)
        if not target.exists() or target.read_text(encoding="utf-8") != text:
            target.write_text(text, encoding="utf-8")
            out(f"wrote {target}")
        names.append(path.stem)
    return names


def scores(folder, assignment=None):
    """[(assignment, student, exercise grade_id, score, max score)] from the course's gradebook;
    score is None for an answer graded by hand that has no score yet."""
    from nbgrader.api import Gradebook

    db = Path(folder).resolve() / "gradebook.db"
    if not db.exists():
        raise GradingError(f"no {db}: run nbgrader generate_assignment and autograde first")
    rows = []
    with Gradebook(f"sqlite:///{db}") as gb:
        for a in gb.assignments:
            if assignment and a.name != assignment:
                continue
            for sub in gb.assignment_submissions(a.name):
                for nb in sub.notebooks:
                    for grade in sorted(nb.grades, key=lambda g: g.name):
                        waiting = grade.needs_manual_grade and grade.manual_score is None
                        rows.append((a.name, sub.student.id, grade.name, None if waiting else grade.score,
                                     grade.max_score))
    return sorted(rows)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("mark", help="write the points of points.yml into the solution notebooks")
    p.add_argument("--check", action="store_true", help="write nothing; exit 1 if not marked")
    p.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    p.add_argument("--points", type=Path, default=POINTS)
    p = sub.add_parser("course", help="make or update an nbgrader course folder")
    p.add_argument("folder", type=Path)
    p.add_argument("numbers", nargs="*", help="chapter numbers (default: all)")
    p.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    p.add_argument("--course-id", default="minigps")
    p = sub.add_parser("scores", help="points per student and exercise, after nbgrader autograde")
    p.add_argument("folder", type=Path)
    p.add_argument("--assignment")
    args = parser.parse_args(argv)
    try:
        if args.command == "mark":
            changed = mark(args.solutions, args.points, check=args.check)
            return 1 if args.check and changed else 0
        if args.command == "course":
            names = course(args.folder, args.numbers, args.solutions, args.course_id)
            print(f"{len(names)} assignment(s) in {args.folder}/source: {', '.join(names)}")
            print(f"next, in {args.folder}: nbgrader generate_assignment NAME")
            return 0
        rows = scores(args.folder, args.assignment)
        totals = {}
        for assignment, student, grade_id, score, max_score in rows:
            shown = "to grade" if score is None else f"{score:g}"
            print(f"{assignment:24} {student:16} {grade_id:32} {shown:>8} / {max_score:g}")
            t = totals.setdefault((assignment, student), [0.0, 0.0, 0])
            t[0] += score or 0.0
            t[1] += max_score
            t[2] += score is None
        for (assignment, student), (score, max_score, open_) in sorted(totals.items()):
            note = f" ({open_} answer(s) still to grade by hand)" if open_ else ""
            print(f"{assignment:24} {student:16} {'total':32} {score:8g} / {max_score:g}{note}")
        return 0
    except GradingError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
