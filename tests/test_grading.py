"""Grading with points (book/grading.py, book/points.yml) and the whole nbgrader cycle.

The cycle runs on a small synthetic assignment, not on the real chapters (time budget): mark a
two-exercise solution notebook, make an nbgrader course folder, ``nbgrader generate_assignment``
(its release notebook must be the chapter book/make_chapters.py makes), then ``nbgrader
autograde`` four submissions and compare the gradebook's points per exercise with what each
deserves. The second exercise builds on the function the first check cell chose, so a wrong first
answer must cost only its own points.
"""
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "book"))
import bookutils  # noqa: E402
import grading  # noqa: E402

KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
POINTS = {"double": 1, "quadruple": 2, "explain": 3}
ANSWER = ("<!-- graded by hand: explain -->\n**Why may quadruple use twice?** (graded by hand)\n\n"
          "### BEGIN SOLUTION\nBecause the check cell chose it.\n### END SOLUTION\n\nThe end.")
ASSIGNMENT = "01_synthetic"


def out(text):
    return [new_output("stream", name="stdout", text=text)]


def synthetic_solution():
    """Two exercises; the second uses ``twice``, which the first check cell chooses."""
    nb = new_notebook()
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = {"name": "python"}
    nb.cells = [
        new_markdown_cell("# 01 A synthetic assignment\n\nDouble, then quadruple."),
        new_code_cell("import numpy as np\nfrom minigps_book import check, choose\n\n\n"
                      "def reference_double(x):\n    return 2 * x\n\n\n"
                      "def reference_quadruple(x):\n    return 4 * x", execution_count=1),
        new_code_cell("def double(x):\n    \"\"\"2 x, for a number or an array.\"\"\"\n"
                      "    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION",
                      execution_count=2),
        new_code_cell("check(double, reference_double, [1.0, np.arange(3.0)])\n"
                      "twice = choose(double, reference_double)", execution_count=3,
                      outputs=out("double: all 2 cases passed\ndouble: your implementation "
                                  "passed its check; the rest of this notebook uses it\n")),
        new_code_cell("def quadruple(x):\n    \"\"\"4 x, with twice.\"\"\"\n"
                      "    ### BEGIN SOLUTION\n    return twice(twice(x))\n    ### END SOLUTION",
                      execution_count=4),
        new_code_cell("check(quadruple, reference_quadruple, [1.0, np.arange(3.0)])\n"
                      "quadruple = choose(quadruple, reference_quadruple)", execution_count=5,
                      outputs=out("quadruple: all 2 cases passed\nquadruple: your implementation "
                                  "passed its check; the rest of this notebook uses it\n")),
        new_code_cell("print(quadruple(2.0))", execution_count=6, outputs=out("8.0\n")),
        new_markdown_cell(ANSWER),
    ]
    return nb


def write_points(path, table):
    path.write_text("".join(f"{stem}:\n" + "".join(f"  {k}: {v}\n" for k, v in ex.items())
                            for stem, ex in table.items()))
    return path


# ---------------------------------------------------------------------------------------------
# marking

def test_mark_writes_the_metadata_once(tmp_path):
    sol = tmp_path / "solutions"
    sol.mkdir()
    bookutils.write(synthetic_solution(), sol / "01_synthetic.ipynb")
    points = write_points(tmp_path / "points.yml", {"01_synthetic": POINTS})
    before = (sol / "01_synthetic.ipynb").read_text()
    assert grading.mark(sol, points, check=True, out=lambda s: None) == [sol / "01_synthetic.ipynb"]
    assert (sol / "01_synthetic.ipynb").read_text() == before  # --check writes nothing
    assert grading.mark(sol, points, out=lambda s: None) == [sol / "01_synthetic.ipynb"]
    marked_text = (sol / "01_synthetic.ipynb").read_text()
    assert grading.mark(sol, points, out=lambda s: None) == []  # idempotent
    assert (sol / "01_synthetic.ipynb").read_text() == marked_text
    nb = json.loads(marked_text)
    meta = [cell["metadata"].get("nbgrader") for cell in nb["cells"]]
    assert meta[2] == {"grade": False, "grade_id": "double", "locked": False,
                       "schema_version": 3, "solution": True, "task": False}
    assert meta[3] == {"grade": True, "grade_id": "check_double", "locked": True, "points": 1,
                       "schema_version": 3, "solution": False, "task": False}
    assert meta[5]["grade_id"] == "check_quadruple" and meta[5]["points"] == 2
    assert meta[7] == {"grade": True, "grade_id": "explain", "locked": False, "points": 3,
                       "schema_version": 3, "solution": True, "task": False}
    assert [i for i, m in enumerate(meta) if m] == [2, 3, 4, 5, 7]
    # only metadata changed: sources, outputs and ids are the solution's
    original = json.loads(before)
    for a, b in zip(original["cells"], nb["cells"]):
        assert (a["source"], a.get("outputs"), a["id"]) == (b["source"], b.get("outputs"), b["id"])
    # new points replace old ones; metadata on a cell that is no longer graded goes
    nb2 = bookutils.read(sol / "01_synthetic.ipynb")
    nb2.cells[6].metadata["nbgrader"] = dict(nb2.cells[3].metadata["nbgrader"], grade_id="stale")
    bookutils.write(nb2, sol / "01_synthetic.ipynb")
    write_points(points, {"01_synthetic": {"double": 1, "quadruple": 5, "explain": 3}})
    grading.mark(sol, points, out=lambda s: None)
    meta = [c.metadata.get("nbgrader") for c in bookutils.read(sol / "01_synthetic.ipynb").cells]
    assert meta[5]["points"] == 5 and meta[6] is None


@pytest.mark.parametrize("table, message", [
    ({"double": 1, "explain": 3}, "quadruple have no points"),
    ({"double": 1, "quadruple": 2}, "explain have no points"),
    ({"double": 1, "quadruple": 2, "explain": 3, "triple": 1}, "names triple, not an exercise"),
    ({"double": 1, "quadruple": 0, "explain": 3}, "positive number"),
])
def test_mark_refuses_points_that_do_not_fit(tmp_path, table, message):
    sol = tmp_path / "solutions"
    sol.mkdir()
    bookutils.write(synthetic_solution(), sol / "01_synthetic.ipynb")
    points = write_points(tmp_path / "points.yml", {"01_synthetic": table})
    with pytest.raises(grading.GradingError, match=message):
        grading.mark(sol, points, out=lambda s: None)


def test_an_exercise_needs_a_check_cell():
    nb = synthetic_solution()
    del nb.cells[3]
    with pytest.raises(grading.GradingError, match=r"\(double\): no check cell"):
        grading.exercises(nb)


def test_an_answer_graded_by_hand_needs_its_name_and_becomes_the_text_stub():
    nb = synthetic_solution()
    assert grading.answers(nb) == [("explain", 7)]
    chapter = bookutils.make_chapter(nb)
    assert chapter.cells[7].source == ("<!-- graded by hand: explain -->\n**Why may quadruple use twice?** "
                                       "(graded by hand)\n\nYOUR ANSWER HERE\n\nThe end.")
    assert not any("written answer" in p for p in bookutils.hygiene_problems(chapter, "chapter"))
    leaked = bookutils.make_chapter(nb)
    leaked.cells[7].source = ANSWER
    assert any("written answer" in p for p in bookutils.hygiene_problems(leaked, "chapter"))
    unmarked = ANSWER.replace("<!-- graded by hand: explain -->\n", "")
    nb.cells[7].source = unmarked                 # a markdown region without the line: not an answer
    assert grading.answers(nb) == [] and bookutils.make_chapter(nb).cells[7].source == unmarked
    nb.cells[7].source = "<!-- graded by hand: explain -->\nno model answer"
    with pytest.raises(grading.GradingError, match="graded by hand: NAME"):
        grading.answers(nb)
    code = synthetic_solution()
    code.cells[7] = new_code_cell("# GRADED BY HAND\ndef my_task():\n    ### BEGIN SOLUTION\n    return 1\n"
                                  "    ### END SOLUTION", execution_count=7)
    assert grading.answers(code) == [("my_task", 7)]
    assert [name for name, _, _ in grading.exercises(code)] == ["double", "quadruple"]  # no check cell needed


def test_strict_source_asserts_each_checked_function_after_the_cell():
    src = "check(double, ref, cases)\ntwice = choose(double, ref)\n"
    new = grading.strict_source(src)
    assert new.startswith(src.rstrip("\n") + "\n\n" + grading.STRICT_MARK)
    assert new.endswith('assert _minigps_book.choose(double, None, quiet=True) is double, '
                        '"double did not pass its check"')
    assert grading.strict_source(new) == new
    assert grading.strict_source("print(1)") == "print(1)"


def test_every_exercise_of_the_book_has_points():
    table = grading.load_points()
    paths = bookutils.list_notebooks(bookutils.SOLUTIONS)
    assert sorted(table) == [p.stem for p in paths]
    for path in paths:
        nb = bookutils.read(path)
        names = [name for name, _, _ in grading.exercises(nb)] + [name for name, _ in grading.answers(nb)]
        assert sorted(names) == sorted(table[path.stem]), path.name


def test_solution_notebooks_are_marked():
    """Fails after a notebook or book/points.yml changed: run python book/grading.py mark."""
    assert grading.mark(check=True, out=lambda s: None) == []


# ---------------------------------------------------------------------------------------------
# the nbgrader cycle

def nbgrader(course, *args):
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    exe = Path(sys.executable).with_name("nbgrader")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "nbgrader"]
    result = subprocess.run(cmd + list(args), cwd=course, env=env, capture_output=True,
                            text=True, timeout=600)
    assert result.returncode == 0, (result.stdout + result.stderr)[-4000:]
    return result


def submit(course, student, nb):
    folder = course / "submitted" / student / ASSIGNMENT
    folder.mkdir(parents=True)
    bookutils.write(nb, folder / f"{ASSIGNMENT}.ipynb")


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    root = tmp_path_factory.mktemp("grading")
    sol = root / "solutions"
    sol.mkdir()
    bookutils.write(synthetic_solution(), sol / f"{ASSIGNMENT}.ipynb")
    grading.mark(sol, write_points(root / "points.yml", {ASSIGNMENT: POINTS}), out=lambda s: None)
    solution = bookutils.read(sol / f"{ASSIGNMENT}.ipynb")
    course = root / "course"
    assert grading.course(course, solutions=sol, out=lambda s: None) == [ASSIGNMENT]
    times = {}
    start = time.perf_counter()
    nbgrader(course, "generate_assignment", ASSIGNMENT)
    times["generate"] = time.perf_counter() - start
    release = bookutils.read(course / "release" / ASSIGNMENT / f"{ASSIGNMENT}.ipynb")

    submit(course, "unsolved", release)
    submit(course, "solved", solution)
    half = bookutils.read(course / "release" / ASSIGNMENT / f"{ASSIGNMENT}.ipynb")
    half.cells[2].source = solution.cells[2].source.replace("return 2 * x", "return 3 * x")
    half.cells[4].source = solution.cells[4].source   # right, on top of the wrong double
    submit(course, "half", half)
    first = bookutils.read(course / "release" / ASSIGNMENT / f"{ASSIGNMENT}.ipynb")
    first.cells[2].source = solution.cells[2].source  # right; quadruple left unsolved
    submit(course, "first", first)
    start = time.perf_counter()
    nbgrader(course, "autograde", ASSIGNMENT)
    times["autograde 4 submissions"] = time.perf_counter() - start
    print("nbgrader cycle: " + ", ".join(f"{k} {v:.1f} s" for k, v in times.items()))
    return course, solution, release


def test_release_is_the_chapter(cycle):
    """nbgrader's student version and make_chapters.py's agree: same cells, sources, outputs,
    ids and execution counts; metadata differs only by nbgrader's own keys (and the chapter's record
    of the sources it was generated from, make_chapters' guard against overwriting edits)."""
    _, solution, release = cycle
    chapter = bookutils.make_chapter(solution)
    assert len(release.cells) == len(chapter.cells)
    for r, c in zip(release.cells, chapter.cells):
        assert (r.cell_type, r.id, r.source) == (c.cell_type, c.id, c.source)
        assert r.get("outputs") == c.get("outputs")
        assert r.get("execution_count") == c.get("execution_count")
        extra = {"nbgrader", "deletable", "editable"}
        assert {k: v for k, v in r.metadata.items() if k not in extra} == \
            {k: v for k, v in c.metadata.items() if k not in extra}
    assert release.metadata == {k: v for k, v in chapter.metadata.items() if k != "minigps"}
    assert set(chapter.metadata["minigps"]) == {"sources_sha256"}
    assert release.cells[2].source.endswith("    # YOUR CODE HERE\n    raise NotImplementedError()")


def test_autograde_scores_each_exercise(cycle):
    course, _, _ = cycle
    got = {(student, grade_id): (score, max_score)
           for _, student, grade_id, score, max_score in grading.scores(course)}
    assert got == {
        ("unsolved", "check_double"): (0, 1), ("unsolved", "check_quadruple"): (0, 2),
        ("solved", "check_double"): (1, 1), ("solved", "check_quadruple"): (2, 2),
        # a wrong double costs its own point only: quadruple runs on the chosen reference
        ("half", "check_double"): (0, 1), ("half", "check_quadruple"): (2, 2),
        ("first", "check_double"): (1, 1), ("first", "check_quadruple"): (0, 2),
        # the written answer: 0 where left as released, to grade by hand where answered
        ("unsolved", "explain"): (0, 3), ("half", "explain"): (0, 3), ("first", "explain"): (0, 3),
        ("solved", "explain"): (None, 3),
    }


def test_a_score_given_by_hand_is_read_back(cycle):
    course, _, _ = cycle
    from nbgrader.api import Gradebook
    with Gradebook(f"sqlite:///{course / 'gradebook.db'}") as gb:
        grade = gb.find_grade("explain", ASSIGNMENT, ASSIGNMENT, "solved")
        grade.manual_score = 2.5
        gb.db.commit()
    got = {(s, g): v for _, s, g, v, _ in grading.scores(course)}
    assert got[("solved", "explain")] == 2.5 and got[("solved", "check_double")] == 1


def test_autograded_notebook_says_why(cycle):
    course, _, _ = cycle
    graded = bookutils.read(course / "autograded" / "half" / ASSIGNMENT / f"{ASSIGNMENT}.ipynb")
    texts = ["".join(o.get("text", "")) + o.get("evalue", "") for o in graded.cells[3].outputs]
    assert any("double: 2 of 2 cases failed" in t and "output is 3, expected 2" in t for t in texts), texts
    assert any("double did not pass its check" in t for t in texts), texts
    assert [o.output_type for o in graded.cells[5].outputs] == ["stream"]  # quadruple: no error
