"""The book's machinery and its notebooks.

- the chapter generator (book/make_chapters.py), on synthetic notebooks and on the repository;
- the check-cell helpers (minigps_book.checks);
- the notebook rules for every notebook in solutions/ and chapters/;
- end to end on a synthetic notebook: execute, generate, nbval strict/lax, solved chapter;
- strict nbval on solutions/ and lax nbval on chapters/ (subprocesses, run concurrently);
- the HTML book builds.

Quick run without the notebooks and the HTML build: pytest -k "not nbval and not html".
"""
import copy
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook, new_output

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "book"))
import bookutils  # noqa: E402
import make_chapters  # noqa: E402

from minigps_book import checks  # noqa: E402
from minigps_book.checks import Args, Case, check, choose, evaluate, seeded  # noqa: E402

PY = sys.executable
KERNELSPEC = {"display_name": "Python 3 (ipykernel)", "language": "python", "name": "python3"}
SOLUTION_NBS = bookutils.list_notebooks(bookutils.SOLUTIONS)
CHAPTER_NBS = bookutils.list_notebooks(bookutils.CHAPTERS)


def clean_env(**extra):
    """The environment for notebook subprocesses: no MPLBACKEND (pitfall: figures vanish), no
    strict checks unless asked for."""
    env = dict(os.environ)
    env.pop("MPLBACKEND", None)
    env.pop(checks.STRICT_ENV, None)
    env.setdefault("OMP_NUM_THREADS", "1")  # as book/execute.py: threaded BLAS is slower here
    env.update(extra)
    return env


def nbval_cmd(mode, *paths):
    # minigps_book.nbval_retry: a kernel that dies while starting (a port taken by the other nbval
    # run in between, jupyter_client issue 487) is started again instead of failing its notebook
    return [PY, "-m", "pytest", mode, "--nbval-current-env", "-p", "no:cacheprovider",
            "-p", "minigps_book.nbval_retry", "-q", "-o", "addopts=", "-rfE", *map(str, paths)]


def tail(text, n=60):
    """The last n lines, after every line pytest's summary starts with FAILED or ERROR (which
    notebooks failed is the first thing to know, and a long traceback pushes it out of view)."""
    lines = text.splitlines()
    verdicts = [line for line in lines if line.startswith(("FAILED ", "ERROR "))]
    return "\n".join(verdicts[:40] + ["..."] + lines[-n:]) if verdicts else "\n".join(lines[-n:])


# ---------------------------------------------------------------------------------------------
# the generator

def test_strip_keeps_indentation_and_everything_around():
    src = ("def f(x):\n"
           "    y = 1\n"
           "    ### BEGIN SOLUTION\n"
           "    z = x + y\n"
           "    return z\n"
           "    ### END SOLUTION\n"
           "\n"
           "### BEGIN SOLUTION\n"
           "a = 2\n"
           "### END SOLUTION\n"
           "print(f(1))")
    out, n = bookutils.strip_solutions(src)
    assert n == 2
    assert out == ("def f(x):\n"
                   "    y = 1\n"
                   "    # YOUR CODE HERE\n"
                   "    raise NotImplementedError()\n"
                   "\n"
                   "# YOUR CODE HERE\n"
                   "raise NotImplementedError()\n"
                   "print(f(1))")
    compile(out, "<chapter>", "exec")


def test_strip_region_at_the_end_of_a_cell_and_no_region():
    out, n = bookutils.strip_solutions("def g():\n\t### BEGIN SOLUTION\n\treturn 1\n\t### END SOLUTION")
    assert (out, n) == ("def g():\n\t# YOUR CODE HERE\n\traise NotImplementedError()", 1)
    assert bookutils.strip_solutions("x = 1\n# ### BEGIN SOLUTION is not a marker\n") == \
        ("x = 1\n# ### BEGIN SOLUTION is not a marker\n", 0)


@pytest.mark.parametrize("src", [
    "### BEGIN SOLUTION\nx = 1\n",
    "x = 1\n### END SOLUTION\n",
    "### BEGIN SOLUTION\n### BEGIN SOLUTION\n### END SOLUTION\n### END SOLUTION\n",
])
def test_unbalanced_markers_are_an_error(src):
    with pytest.raises(bookutils.SolutionMarkerError):
        bookutils.strip_solutions(src)


def synthetic_solution():
    """A small solution notebook with outputs, metadata, tags and a markdown marker look-alike."""
    nb = new_notebook()
    nb.metadata["kernelspec"] = dict(KERNELSPEC)
    nb.metadata["language_info"] = {"name": "python"}
    code = new_code_cell(
        "def double(x):\n    \"\"\"2 x.\"\"\"\n    ### BEGIN SOLUTION\n    return 2 * x\n"
        "    ### END SOLUTION", execution_count=2)
    code.metadata["tags"] = ["exercise"]
    nb.cells = [
        new_markdown_cell("# A synthetic chapter\n\n### BEGIN SOLUTION\nnot code"),
        new_code_cell("import numpy as np", execution_count=1),
        code,
        new_code_cell("print(double(2))", execution_count=3,
                      outputs=[new_output("stream", name="stdout", text="4\n")]),
        new_code_cell("double(np.arange(2))", execution_count=4, outputs=[new_output(
            "execute_result", data={"text/plain": "array([0, 2])"}, execution_count=4)]),
    ]
    return nb


def mask_sources(nb_json):
    nb_json = json.loads(json.dumps(nb_json))
    for cell in nb_json["cells"]:
        cell["source"] = None
    return nb_json


def test_generator_on_a_synthetic_notebook(tmp_path):
    sol, chap, toc = tmp_path / "solutions", tmp_path / "chapters", tmp_path / "_toc.yml"
    sol.mkdir()
    bookutils.write(synthetic_solution(), sol / "03_synthetic.ipynb")
    (sol / "notes.ipynb").write_text("{}")  # not NN_name: ignored
    messages = []
    make_chapters.run(sol, chap, toc, out=messages.append)
    assert sorted(p.name for p in chap.iterdir()) == ["03_synthetic.ipynb"]

    s = json.loads((sol / "03_synthetic.ipynb").read_text())
    c = json.loads((chap / "03_synthetic.ipynb").read_text())
    stamp = c["metadata"].pop("minigps")
    assert stamp == {"sources_sha256": bookutils.sources_hash(bookutils.read(chap / "03_synthetic.ipynb"))}
    assert mask_sources(s) == mask_sources(c)  # outputs, metadata, ids, counts: all identical
    sources = ["".join(cell["source"]) for cell in c["cells"]]
    assert sources[2] == ("def double(x):\n    \"\"\"2 x.\"\"\"\n    # YOUR CODE HERE\n"
                          "    raise NotImplementedError()")
    assert sources[0] == "# A synthetic chapter\n\n### BEGIN SOLUTION\nnot code"  # markdown kept
    original = ["".join(cell["source"]) for cell in s["cells"]]
    assert [x for i, x in enumerate(sources) if i != 2] == [x for i, x in enumerate(original) if i != 2]
    assert "".join(c["cells"][3]["outputs"][0]["text"]) == "4\n"
    assert "file: 03_synthetic" in toc.read_text() and "Part I" in toc.read_text()

    # deterministic: a second run writes nothing, and --check agrees
    before = (chap / "03_synthetic.ipynb").read_bytes()
    messages.clear()
    make_chapters.run(sol, chap, toc, out=messages.append)
    assert not any(m.startswith("wrote") for m in messages)
    assert (chap / "03_synthetic.ipynb").read_bytes() == before
    cli = [PY, str(REPO / "book" / "make_chapters.py"), "--solutions", str(sol), "--chapters",
           str(chap), "--toc", str(toc), "--check"]
    assert subprocess.run(cli, capture_output=True, text=True).returncode == 0

    # a hand-edited chapter, a missing one and an orphan are all reported
    (chap / "03_synthetic.ipynb").write_text(before.decode().replace("YOUR CODE HERE", "mine"))
    bookutils.write(synthetic_solution(), sol / "12_more.ipynb")
    shutil.copy(sol / "12_more.ipynb", chap / "13_orphan.ipynb")
    result = subprocess.run(cli, capture_output=True, text=True)
    assert result.returncode == 1
    assert "edited:" in result.stdout and "03_synthetic" in result.stdout
    assert "missing:" in result.stdout and "12_more" in result.stdout
    assert "orphan:" in result.stdout and "13_orphan" in result.stdout
    # --prune deletes an orphan only if it is what the generator made, else only with --force
    assert make_chapters.run(sol, chap, toc, prune=True, out=messages.append) != []
    assert (chap / "13_orphan.ipynb").exists() and not (chap / "12_more.ipynb").exists()
    make_chapters.run(sol, chap, toc, prune=True, force=True, out=messages.append)
    names = sorted(p.name for p in chap.iterdir())
    assert [n for n in names if "backup" not in n] == ["03_synthetic.ipynb", "12_more.ipynb"]
    assert len([n for n in names if n.startswith("13_orphan.backup-")]) == 1
    assert "Part II" in toc.read_text()


# ---------------------------------------------------------------------------------------------
# no command loses work (issue 9, part 1), on throwaway copies of the layout

def layout(tmp_path, *names):
    """solutions/ with synthetic notebooks ``names`` and their generated chapters/."""
    sol, chap, toc = tmp_path / "solutions", tmp_path / "chapters", tmp_path / "_toc.yml"
    sol.mkdir()
    for name in names:
        bookutils.write(synthetic_solution(), sol / name)
    assert make_chapters.run(sol, chap, toc, out=lambda m: None) == []
    return sol, chap, toc


def edit_cell(path, index, new_source):
    nb = bookutils.read(path)
    nb.cells[index].source = new_source
    bookutils.write(nb, path)


def test_an_edited_chapter_is_never_overwritten_silently(tmp_path):
    sol, chap, toc = layout(tmp_path, "03_synthetic.ipynb", "04_other.ipynb")
    edit_cell(chap / "03_synthetic.ipynb", 2, "def double(x):\n    return x * 2  # my answer")
    edited = (chap / "03_synthetic.ipynb").read_bytes()
    edit_cell(sol / "04_other.ipynb", 0, "# Other, changed")  # 04 is stale, would be written
    chapter_04 = (chap / "04_other.ipynb").read_bytes()

    cli = [PY, str(REPO / "book" / "make_chapters.py"), "--solutions", str(sol), "--chapters",
           str(chap), "--toc", str(toc)]
    result = subprocess.run(cli, capture_output=True, text=True)
    assert result.returncode == 1, result.stdout + result.stderr
    assert f"refused: {chap / '03_synthetic.ipynb'} was edited" in result.stdout
    assert "make_chapters.py --force" in result.stdout and "backup" in result.stdout
    assert (chap / "03_synthetic.ipynb").read_bytes() == edited       # the work is kept
    assert (chap / "04_other.ipynb").read_bytes() == chapter_04      # and nothing else written
    assert not list(chap.glob("*backup*"))

    # only what was asked for: 04 alone is regenerated, the edited 03 is not touched
    result = subprocess.run(cli + ["04"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout
    assert "wrote" in result.stdout and "03_synthetic" not in result.stdout
    assert bookutils.read(chap / "04_other.ipynb").cells[0].source == "# Other, changed"
    assert (chap / "03_synthetic.ipynb").read_bytes() == edited

    result = subprocess.run(cli + ["--force"], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
    backups = list(chap.glob("03_synthetic.backup-*.ipynb"))
    assert len(backups) == 1 and backups[0].read_bytes() == edited
    assert f"kept the edited 03_synthetic.ipynb as {backups[0]}" in result.stdout
    assert "raise NotImplementedError()" in bookutils.read(chap / "03_synthetic.ipynb").cells[2].source
    assert [p.name for p in bookutils.list_notebooks(chap)] == ["03_synthetic.ipynb", "04_other.ipynb"]


@pytest.mark.parametrize("change", ["new cell", "deleted cell", "moved cell", "markdown"])
def test_every_kind_of_edit_counts(tmp_path, change):
    sol, chap, toc = layout(tmp_path, "03_synthetic.ipynb")
    path = chap / "03_synthetic.ipynb"
    nb = bookutils.read(path)
    if change == "new cell":
        nb.cells.append(new_code_cell("print('my experiment')"))
    elif change == "deleted cell":
        del nb.cells[3]
    elif change == "moved cell":
        nb.cells[3], nb.cells[4] = nb.cells[4], nb.cells[3]
    else:
        nb.cells[0].source += "\n\nMy notes."
    bookutils.write(nb, path)
    edit_cell(sol / "03_synthetic.ipynb", 0, "# Retitled")
    assert make_chapters.run(sol, chap, toc, out=lambda m: None) == [path]
    assert bookutils.sources_hash(bookutils.read(path)) == bookutils.sources_hash(nb)


def test_what_jupyter_changes_on_save_is_not_an_edit_and_solution_changes_propagate(tmp_path):
    sol, chap, toc = layout(tmp_path, "03_synthetic.ipynb")
    path = chap / "03_synthetic.ipynb"
    nb = bookutils.read(path)
    for cell in nb.cells:  # what running and saving in JupyterLab does
        if cell.cell_type == "code":
            cell.execution_count = 40
            cell.outputs = [new_output("stream", name="stdout", text="double: not implemented yet\n")]
            cell.metadata["scrolled"] = True
    nb.metadata["language_info"]["version"] = "3.99"
    nb.metadata["widgets"] = {}
    bookutils.write(nb, path)
    assert not bookutils.edited_since_generated(path, None)
    # the solution changed since the chapter was generated: the chapter follows it, no complaint
    edit_cell(sol / "03_synthetic.ipynb", 3, "print(double(3))")
    messages = []
    assert make_chapters.run(sol, chap, toc, out=messages.append) == []
    assert f"wrote {path}" in messages and not list(chap.glob("*backup*"))
    assert bookutils.read(path).cells[3].source == "print(double(3))"
    # a chapter without a stored hash (written before hashes existed) is safe to overwrite only
    # when its sources are what the generator makes
    nb = bookutils.read(path)
    del nb.metadata["minigps"]
    bookutils.write(nb, path)
    assert not bookutils.edited_since_generated(path, bookutils.make_chapter(bookutils.read(sol / "03_synthetic.ipynb")))
    edit_cell(sol / "03_synthetic.ipynb", 3, "print(double(4))")
    assert make_chapters.run(sol, chap, toc, out=lambda m: None) == [path]


def test_cell_metadata_such_as_nbgrader_is_kept_in_the_chapter():
    sol = synthetic_solution()
    sol.cells[2].metadata["nbgrader"] = {"grade": False, "solution": True, "locked": False,
                                         "grade_id": "double", "schema_version": 3}
    sol.cells[3].metadata["nbgrader"] = {"grade": True, "points": 2, "solution": False,
                                         "locked": True, "grade_id": "check_double",
                                         "schema_version": 3}
    sol.cells[3].metadata["deletable"] = False
    chapter = bookutils.make_chapter(sol)
    assert [c.metadata for c in chapter.cells] == [c.metadata for c in sol.cells]
    assert [c.get("id") for c in chapter.cells] == [c.get("id") for c in sol.cells]
    assert {k: v for k, v in chapter.metadata.items() if k != "minigps"} == dict(sol.metadata)


def tiny_notebook(title, *codes):
    nb = new_notebook(metadata={"kernelspec": dict(KERNELSPEC)})
    nb.cells = [new_markdown_cell(f"# {title}")] + [new_code_cell(c) for c in codes]
    nb.cells[1].source = "def f(x):\n    ### BEGIN SOLUTION\n    return x\n    ### END SOLUTION\n" \
        + nb.cells[1].source
    return nb


def test_execute_writes_nothing_after_a_failure_and_only_what_was_asked(tmp_path):
    sol, chap, toc = tmp_path / "solutions", tmp_path / "chapters", tmp_path / "_toc.yml"
    sol.mkdir()
    bookutils.write(tiny_notebook("One", "print(f(1))"), sol / "01_one.ipynb")
    bookutils.write(tiny_notebook("Two", "print(f(2))", "1 / 0"), sol / "02_two.ipynb")
    bookutils.write(tiny_notebook("Three", "print(f(3))"), sol / "03_three.ipynb")
    before = {p.name: p.read_bytes() for p in sol.iterdir()}
    cli = [PY, str(REPO / "book" / "execute.py"), "--solutions", str(sol), "--chapters",
           str(chap), "--toc", str(toc), "--progress"]

    run = subprocess.run(cli, capture_output=True, text=True, env=clean_env(), timeout=600)
    assert run.returncode == 1 and "ZeroDivisionError" in run.stderr, run.stdout + run.stderr
    assert "FAILED (left unchanged, with their chapters): 02_two.ipynb; not run: 03_three.ipynb" \
        in run.stderr
    assert "01_one.ipynb: cell 2 of 2" in run.stderr  # progress: notebook, cell, elapsed
    assert (sol / "01_one.ipynb").read_bytes() != before["01_one.ipynb"]  # ran, written
    assert (sol / "02_two.ipynb").read_bytes() == before["02_two.ipynb"]
    assert (sol / "03_three.ipynb").read_bytes() == before["03_three.ipynb"]
    assert [p.name for p in bookutils.list_notebooks(chap)] == ["01_one.ipynb"] and not toc.exists()
    executed = bookutils.read(sol / "01_one.ipynb")
    assert [o.text for o in executed.cells[1].outputs] == ["1\n"]  # no progress in the outputs

    # execute.py 03 runs and regenerates 03 only; chapter 01 (stale now) is left alone
    edit_cell(sol / "01_one.ipynb", 0, "# One, retitled")
    chapter_01 = (chap / "01_one.ipynb").read_bytes()
    run = subprocess.run(cli + ["03"], capture_output=True, text=True, env=clean_env(), timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert [p.name for p in bookutils.list_notebooks(chap)] == ["01_one.ipynb", "03_three.ipynb"]
    assert (chap / "01_one.ipynb").read_bytes() == chapter_01 and toc.exists()

    # an edited chapter: nothing runs, the command says which and how to force it
    edit_cell(chap / "03_three.ipynb", 1, "def f(x):\n    return x  # mine\nprint(f(3))")
    edited, solution = (chap / "03_three.ipynb").read_bytes(), (sol / "03_three.ipynb").read_bytes()
    run = subprocess.run(cli + ["3"], capture_output=True, text=True, env=clean_env(), timeout=600)
    assert run.returncode == 1
    assert f"refused: {chap / '03_three.ipynb'} was edited" in run.stderr, run.stderr
    assert "--force" in run.stderr and "nothing was executed" in run.stderr
    assert (chap / "03_three.ipynb").read_bytes() == edited
    assert (sol / "03_three.ipynb").read_bytes() == solution

    # a solution notebook saved from an editor while it ran is not overwritten
    saver = ("import nbformat\nnb = nbformat.read('04_saved.ipynb', as_version=4)\n"
             "nb.cells[0].source = '# Saved meanwhile'\nnbformat.write(nb, '04_saved.ipynb')")
    bookutils.write(tiny_notebook("Saved", saver), sol / "04_saved.ipynb")
    run = subprocess.run(cli + ["04", "--no-chapters"], capture_output=True, text=True,
                         env=clean_env(), timeout=600)
    assert run.returncode == 1 and "changed on disk while it ran" in run.stderr, run.stderr
    assert bookutils.read(sol / "04_saved.ipynb").cells[0].source == "# Saved meanwhile"


def test_backup_names_are_new_and_not_notebooks(tmp_path):
    path = tmp_path / "03_x.ipynb"
    path.write_text("{}")
    first = bookutils.keep_backup(path)
    second = bookutils.keep_backup(path)
    assert first != second and first.read_text() == second.read_text() == "{}"
    assert bookutils.list_notebooks(tmp_path) == [path]


def test_chapters_and_toc_are_what_the_generator_makes():
    result = subprocess.run([PY, str(REPO / "book" / "make_chapters.py"), "--check"],
                            capture_output=True, text=True, cwd=REPO)
    assert result.returncode == 0, result.stdout + result.stderr


def test_toc_lists_existing_chapters_in_parts():
    text = bookutils.toc_text(["11_tasks.ipynb", "02_lqr.ipynb", "01_problem.ipynb"])
    lines = [line.strip() for line in text.splitlines()]
    assert "format: jb-book" in lines and "root: intro" in lines
    order = [line for line in lines if line.startswith(("- file:", "- caption:"))]
    assert order == ["- caption: Front matter", "- file: notation",
                     '- caption: "Part I: 2D toy problems"', "- file: 01_problem", "- file: 02_lqr",
                     '- caption: "Part II: the 7-DoF arm"', "- file: 11_tasks"]
    assert "Part II" not in bookutils.toc_text(["01_problem.ipynb"])


# ---------------------------------------------------------------------------------------------
# notebook rules, for every notebook there is

@pytest.mark.parametrize("path", SOLUTION_NBS, ids=lambda p: p.name)
def test_solution_notebook_rules(path):
    nb = bookutils.read(path)
    assert bookutils.hygiene_problems(nb, "solution") == []


@pytest.mark.parametrize("path", CHAPTER_NBS, ids=lambda p: p.name)
def test_chapter_notebook_rules(path):
    nb = bookutils.read(path)
    assert bookutils.hygiene_problems(nb, "chapter") == []
    solution = bookutils.SOLUTIONS / path.name
    assert solution.exists(), f"{path.name} has no solution notebook"
    sol = bookutils.read(solution)
    regions = bookutils.count_solution_regions(sol)
    assert regions >= 1
    assert bookutils.count_stubs(nb) - bookutils.count_stubs(sol) == regions


def test_rules_catch_the_usual_mistakes():
    nb = synthetic_solution()
    assert bookutils.hygiene_problems(nb, "solution") == []
    bad = synthetic_solution()
    bad.metadata["kernelspec"]["name"] = "python3.11"
    bad.cells[0].source = "Intro without a title"
    bad.cells[1].execution_count = 7
    bad.cells[1].outputs = [
        new_output("display_data", data={"image/svg+xml": "<svg/>", "text/plain": "<Figure>"}),
        new_output("stream", name="stderr", text="RuntimeWarning: overflow\n"),
        new_output("error", ename="ValueError", evalue="no", traceback=[]),
        new_output("execute_result", data={"text/plain": "<Foo at 0x7f3a2b1c9d60>"},
                   execution_count=7)]
    bad.cells[2].source = bad.cells[2].source.replace("    ###", "###").replace("    return", "return")
    bad.cells.append(new_code_cell(""))
    bad.cells.append(new_code_cell("from minigps_book.studies import _beyond\nq = env._x  # not 'env._y'"))
    problems = "\n".join(bookutils.hygiene_problems(bad, "solution"))
    for phrase in ["kernelspec", "# Title", "order 1..N", "SVG", "stderr", "error output",
                   "memory address", "top level", "empty code cell", "private name (_beyond, _x)"]:
        assert phrase in problems, phrase
    bad.cells[2].source = "x = 1"
    assert "no '### BEGIN SOLUTION'" in "\n".join(bookutils.hygiene_problems(bad, "solution"))
    raising = synthetic_solution()
    raising.cells.append(new_code_cell("# NBVAL_RAISES_EXCEPTION\nraise ValueError('shown')",
                                       execution_count=5, outputs=[new_output(
                                           "error", ename="ValueError", evalue="shown",
                                           traceback=[])]))
    assert bookutils.hygiene_problems(raising, "solution") == []


# ---------------------------------------------------------------------------------------------
# the check-cell helpers

def reference_solve(A, b):
    return np.linalg.solve(A, b), {"norm": float(np.linalg.norm(b))}


def right_solve(A, b):  # a different, correct implementation
    return np.linalg.inv(A) @ b, {"norm": float(np.sqrt(b @ b))}


def wrong_solve(A, b):
    x = np.linalg.solve(A, b)
    x[0] += 0.25
    return x, {"norm": float(np.linalg.norm(b))}


def unsolved_solve(A, b):
    # YOUR CODE HERE
    raise NotImplementedError()


def crashing_solve(A, b):
    return A @ b[:1]


def random_system(rng):
    return rng.normal(size=(3, 3)) + 3 * np.eye(3), rng.normal(size=3)


def verdict_of(capsys, *args, **kwargs):
    assert check(*args, **kwargs) is None
    out, err = capsys.readouterr()
    assert err == ""
    return out.strip()


def test_check_verdicts(capsys):
    assert verdict_of(capsys, right_solve, reference_solve, random_system) == \
        "right_solve: all 5 cases passed"
    assert verdict_of(capsys, unsolved_solve, reference_solve, random_system) == \
        "unsolved_solve: not implemented yet"
    A, b = seeded(random_system, n=1)[0]
    x = np.linalg.solve(A, b)
    assert verdict_of(capsys, wrong_solve, reference_solve, random_system, n=3) == (
        "wrong_solve: 3 of 3 cases failed\n"
        "  kind \"random case\", 3 of 3: case 1, with A=array (3, 3), b=array (3,)\n"
        "      output[0]: 1 of 3 entries wrong, max abs error 0.25; first output[0][0]: "
        f"expected {x[0]:.10g}, got {x[0] + 0.25:.10g}")
    msg = verdict_of(capsys, crashing_solve, reference_solve, random_system, name="solve")
    lines = msg.splitlines()
    assert lines[0] == "solve: 5 of 5 cases failed" and "raised ValueError: " in lines[2]
    line = crashing_solve.__code__.co_firstlineno + 1
    assert lines[3].strip() == f"in crashing_solve, line {line}: return A @ b[:1]"  # the line, shown
    assert verdict_of(capsys, wrong_solve, reference_solve, random_system, atol=0.3) == \
        "wrong_solve: all 5 cases passed"


def test_check_cannot_be_fooled(capsys):
    def complex_solve(A, b):  # the right real part
        x, info = reference_solve(A, b)
        return x + 1e-3j, info

    assert "output[0] holds complex numbers (largest imaginary part 0.001), expected real ones" \
        in verdict_of(capsys, complex_solve, reference_solve, random_system)

    def labels(n):
        return np.array(["peg", "ring", "peg"][:n])

    assert evaluate(lambda n: np.array(["peg", "ring", "peg"][:n]), labels, [3, 2], name="f").passed
    assert "output[1] is 'peg', expected 'ring'" in evaluate(
        lambda n: np.array(["peg"] * n), labels, [3], name="f").message
    assert evaluate(lambda n: ("a", np.arange(n)), lambda n: ("a", np.arange(n)), [2]).passed
    assert not evaluate(lambda x: 1.0000001, lambda x: 1.0, [0], rtol=0, atol=0).passed


def test_check_time_limit_and_sys_exit(capsys):
    import threading

    def endless(A, b):
        while True:
            pass

    start = time.perf_counter()
    msg = verdict_of(capsys, endless, reference_solve, random_system, time_limit=0.5)
    assert time.perf_counter() - start < 5
    assert msg.startswith("endless: did not return within 0.5 s (kind \"random case\", case 1 of 5")
    assert choose(endless, reference_solve, quiet=True) is reference_solve
    time.sleep(0.2)  # the abandoned loop was stopped, not left spinning
    assert not [t for t in threading.enumerate() if t.name == "minigps-check"]

    def exiting(A, b):
        sys.exit("done")

    msg = verdict_of(capsys, exiting, reference_solve, random_system)
    line = exiting.__code__.co_firstlineno + 1
    assert "called sys.exit('done')" in msg and f"in exiting, line {line}: sys.exit(\"done\")" in msg


def helper_stub(A):
    # YOUR CODE HERE
    raise NotImplementedError()


def solve_with_helper(A, b):
    return np.linalg.solve(helper_stub(A), b)


def solve_with_library_stub(A, b):
    import logging
    logging.Handler().emit(None)  # a library's abstract method: raises NotImplementedError


def test_not_implemented_comes_from_the_readers_code(capsys):
    assert verdict_of(capsys, solve_with_helper, reference_solve, random_system) == \
        "solve_with_helper: not implemented yet (helper_stub, which it calls, raises NotImplementedError)"
    assert choose(solve_with_helper, reference_solve, quiet=True) is reference_solve
    lambda_stub = evaluate(lambda A, b: helper_stub(A), reference_solve, random_system, name="f")
    assert lambda_stub.status == "not implemented"
    msg = verdict_of(capsys, solve_with_library_stub, reference_solve, random_system)
    assert "raised NotImplementedError" in msg and "(raised inside logging.emit)" in msg
    assert "not implemented yet" not in msg  # the reader did write it: a library raised


def test_failing_check_names_every_failing_kind(capsys):
    def reference(x, scale=1.0):
        return scale * np.abs(x)

    def sloppy(x, scale=1.0):  # forgets the sign and ignores scale
        return x

    cases = [Case("positive entries", Args(np.array([1.0, 2.0]))),
             Case("negative entries", Args(np.array([-1.0, -2.0, -3.0]))),
             Case("negative entries", Args(np.array([[-4.0]]))),
             Case("scaled", Args(np.array([1.0]), scale=3.0))]
    msg = verdict_of(capsys, sloppy, reference, cases)
    assert msg.splitlines() == [
        "sloppy: 3 of 4 cases failed",
        "  kind \"negative entries\", 2 of 2: case 2, with x=array (3,)",
        "      output: 3 of 3 entries wrong, max abs error 6; first output[0]: expected 1, got -1",
        "  kind \"scaled\", 1 of 1: case 4, with x=array (1,), scale=3",
        "      output: 1 of 1 entries wrong, max abs error 2; first output[0]: expected 3, got 1",
    ]
    assert evaluate(sloppy, reference, {"positive": np.ones(2), "zero": np.zeros(1)}).passed

    def fragile(x, scale=1.0):  # right for vectors, wrong for a matrix, crashes on one entry
        if x.size == 1:
            raise IndexError("no second entry")
        return scale * np.abs(x) + (x.ndim > 1)

    lines = evaluate(fragile, reference, [Args(np.ones(2)), Args(np.ones((2, 2))), Args(np.ones(1)),
                                          Args(-np.ones(3))]).message.splitlines()
    assert lines[0] == "fragile: 2 of 4 cases failed"  # both ways of failing are shown
    assert lines[1].startswith('  kind "random case", 1 of 4: case 2, with x=array (2, 2)')
    assert lines[3].startswith('  kind "random case", 1 of 4: case 3, with x=array (1,)')
    assert lines[4].strip() == "raised IndexError: no second entry"


def test_check_passed_output_is_the_same_for_any_correct_solution(capsys):
    def solve_a(A, b):
        return reference_solve(A, b)

    def solve_b(A, b):
        return right_solve(A, b)

    outs = {verdict_of(capsys, f, reference_solve, random_system, name="solve")
            for f in (solve_a, solve_b)}
    assert outs == {"solve: all 5 cases passed"}


def test_check_nested_outputs_and_cases():
    from minigps.linear_gaussian import LinearGaussianController

    def ref(T, gain):
        return LinearGaussianController.constant(T, gain * np.eye(2), np.ones(2), np.eye(2))

    def off_k(T, gain):
        c = ref(T, gain)
        return LinearGaussianController(c.K, c.k + 0.5, c.C)

    cases = [Args(3, gain=1.0), (4, 2.0), {"T": 2, "gain": 0.5}]
    assert evaluate(ref, ref, cases).message == "ref: all 3 cases passed"
    def last(verdict):
        return verdict.message.splitlines()[-1].strip()

    assert last(evaluate(off_k, ref, cases)).startswith(
        "output.k: 6 of 6 entries wrong, max abs error 0.5; first output.k[0, 0]: expected 1, got 1.5")
    assert "case 1, with T=3, gain=1" in evaluate(off_k, ref, cases).message
    assert last(evaluate(lambda T, gain: (1, 2), ref, cases, name="f")) == \
        "output is a tuple, expected a LinearGaussianController"
    assert last(evaluate(lambda x: np.zeros(3), lambda x: np.zeros((3, 1)), [0], name="f")) \
        == "output has shape (3,), expected (3, 1)"
    assert last(evaluate(lambda x: {"a": 1.0}, lambda x: {"a": 1.0, "b": 2.0}, [0], name="f")) \
        == "output has no key 'b'"
    assert last(evaluate(lambda x: np.nan, lambda x: 1.0, [0], name="f")) == \
        "output is NaN, expected 1"
    assert evaluate(lambda x: 1, lambda x: 1.0, [0], name="f").passed
    # a near miss shows its digits: .4g would print 1.357e+04 for both numbers
    assert last(evaluate(lambda x: 13571.5, lambda x: 13571.0, [0], name="f")) == \
        "output is 13571.5, expected 13571"
    assert last(evaluate(lambda x: np.array([1.0, 13571.5]), lambda x: np.array([1.0, 13571.0]),
                         [0], name="f")).endswith("first output[1]: expected 13571, got 13571.5")


def test_check_isolates_the_calls():
    def ref(x, rng):
        return x.sum() + rng.normal()

    def mutating(x, rng):
        value = ref(x, rng)
        x[:] = 100.0  # must not change what the reference, or the next case, sees
        return value

    assert evaluate(mutating, ref, lambda rng: Args(rng.normal(size=4), rng=rng)).passed
    first, again = seeded(random_system, n=2), seeded(random_system, n=2)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(first, again))
    assert not np.array_equal(first[0][0], first[1][0])


def test_choose_follows_the_latest_check(capsys):
    check(right_solve, reference_solve, random_system)
    assert choose(right_solve, reference_solve) is right_solve
    check(unsolved_solve, reference_solve, random_system)
    assert choose(unsolved_solve, reference_solve, name="solve") is reference_solve
    check(wrong_solve, reference_solve, random_system)
    assert choose(wrong_solve, reference_solve) is reference_solve

    def never_checked(A, b):
        return reference_solve(A, b)

    assert choose(never_checked, reference_solve) is reference_solve
    assert choose(right_solve, reference_solve, quiet=True) is right_solve
    lines = [line for line in capsys.readouterr().out.splitlines() if "the rest of" in line]
    ref = f"{reference_solve.__module__}.reference_solve instead"
    assert lines == [
        "right_solve: your implementation passed its check; the rest of this notebook uses it",
        f"solve: not implemented yet; the rest of this notebook uses {ref}",
        f"wrong_solve: did not pass its check; the rest of this notebook uses {ref}",
        f"never_checked: not checked (run its check cell first); the rest of this notebook uses {ref}",
    ]


def test_strict_mode_raises_unless_passed(monkeypatch, capsys):
    monkeypatch.setenv(checks.STRICT_ENV, "1")
    check(right_solve, reference_solve, random_system)
    with pytest.raises(AssertionError, match="not implemented yet"):
        check(unsolved_solve, reference_solve, random_system)
    with pytest.raises(AssertionError, match="failed"):
        check(wrong_solve, reference_solve, random_system)
    monkeypatch.setenv(checks.STRICT_ENV, "0")
    check(unsolved_solve, reference_solve, random_system)


def test_minigps_book_is_installed_and_minigps_does_not_import_it(tmp_path):
    code = ("import sys, minigps, minigps.lqr, minigps.kl_update\n"
            "assert 'minigps_book' not in sys.modules, 'minigps imports minigps_book'\n"
            "import minigps_book\nprint(minigps_book.__file__)")
    result = subprocess.run([PY, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.strip()).parent == REPO / "minigps_book"


def test_merge_streams_joins_consecutive_streams_of_one_name_only():
    """A print flushed as two messages ("True", "\\n") is stored as one output; streams of another
    name, or separated by a figure, stay apart and in order; the inputs are left as they were."""
    from nbformat.v4 import new_output
    outs = [new_output("stream", name="stdout", text="True"), new_output("stream", name="stdout", text="\n"),
            new_output("stream", name="stderr", text="warn\n"), new_output("stream", name="stderr", text="more\n"),
            new_output("display_data", data={"text/plain": "<Figure>"}),
            new_output("stream", name="stdout", text="after\n")]
    before = copy.deepcopy(outs)
    merged = bookutils.merge_streams(outs)
    assert [(o.output_type, o.get("name"), o.get("text")) for o in merged] == [
        ("stream", "stdout", "True\n"), ("stream", "stderr", "warn\nmore\n"), ("display_data", None, None),
        ("stream", "stdout", "after\n")]
    assert outs == before
    assert bookutils.merge_streams([]) == []


# ---------------------------------------------------------------------------------------------
# end to end on a synthetic notebook: execute, generate, nbval

E2E_CELLS = [
    ("md", "# End to end\n\nA throwaway chapter."),
    ("code", "import numpy as np\nimport matplotlib.pyplot as plt\n"
             "from minigps_book import check, choose"),
    ("code", "def reference_double(x):\n    return x + x"),
    ("code", "def double(x):\n    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION"),
    ("code", checks.CHECK_LABEL + "\ncheck(double, reference_double, lambda rng: rng.normal(size=3))"),
    ("code", "impl = choose(double, reference_double)\nprint(impl(np.arange(3)))"),
    ("code", "fig, ax = plt.subplots(figsize=(2, 2))\nax.plot([0, 1], [1, 0])\nplt.show()"),
    ("code", "# NBVAL_RAISES_EXCEPTION\nraise ValueError('an error the chapter shows')"),
    ("code", "import os\nprint(os.path.exists('01_e2e.ipynb'))"),
]


def test_end_to_end_on_a_synthetic_notebook(tmp_path):
    sol, chap = tmp_path / "solutions", tmp_path / "chapters"
    sol.mkdir()
    nb = new_notebook(metadata={"kernelspec": dict(KERNELSPEC)})
    nb.cells = [new_markdown_cell(s) if kind == "md" else new_code_cell(s) for kind, s in E2E_CELLS]
    bookutils.write(nb, sol / "01_e2e.ipynb")
    run = subprocess.run(
        [PY, str(REPO / "book" / "execute.py"), "e2e", "--solutions", str(sol), "--chapters",
         str(chap), "--toc", str(tmp_path / "_toc.yml")],
        capture_output=True, text=True, env=clean_env(MPLBACKEND="Agg"), timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "01_e2e.ipynb" in run.stdout and " s" in run.stdout  # the runtime is reported

    executed = bookutils.read(sol / "01_e2e.ipynb")
    assert bookutils.hygiene_problems(executed, "solution") == []
    outputs = [c.outputs for c in executed.cells if c.cell_type == "code"]
    assert outputs[3][0].text == "double: all 5 cases passed\n"
    assert outputs[5][0].output_type == "display_data" and "image/png" in outputs[5][0].data
    assert outputs[6][0].output_type == "error"
    assert outputs[7][0].text == "True\n"  # ran in the notebook's folder
    assert "tags" not in executed.cells[7].metadata
    assert bookutils.hygiene_problems(bookutils.read(chap / "01_e2e.ipynb"), "chapter") == []

    # a failing cell: reported, exit 1, the notebook left as it was
    broken = new_notebook(metadata={"kernelspec": dict(KERNELSPEC)})
    broken.cells = [new_markdown_cell("# Broken"), new_code_cell("1 / 0")]
    bookutils.write(broken, sol / "02_broken.ipynb")
    before = (sol / "02_broken.ipynb").read_bytes()
    run = subprocess.run([PY, str(REPO / "book" / "execute.py"), "2", "--solutions", str(sol),
                          "--no-chapters"], capture_output=True, text=True, env=clean_env())
    assert run.returncode == 1 and "ZeroDivisionError" in run.stderr, run.stdout + run.stderr
    assert (sol / "02_broken.ipynb").read_bytes() == before
    (sol / "02_broken.ipynb").unlink()

    solved = tmp_path / "solved"
    solved.mkdir()
    student = bookutils.read(chap / "01_e2e.ipynb")
    student.cells[3].source = "def double(x):\n    return np.multiply(x, 2)"  # another solution
    bookutils.write(student, solved / "01_e2e.ipynb")

    # Three nbval runs, concurrently; each lists the notebooks that must fail (their folder).
    runs = {
        "strict": (nbval_cmd("--nbval", sol, solved, chap), {}, {"chapters"}),
        "lax": (nbval_cmd("--nbval-lax", chap), {}, set()),
        "strict checks": (nbval_cmd("--nbval-lax", solved, chap), {checks.STRICT_ENV: "1"},
                          {"chapters"}),
    }
    procs = {name: subprocess.Popen(cmd, cwd=tmp_path, env=clean_env(**env), text=True,
                                    stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
             for name, (cmd, env, _) in runs.items()}
    for name, proc in procs.items():
        out = proc.communicate(timeout=600)[0]
        failed = {line.split()[1].split("/")[0] for line in out.splitlines()
                  if line.startswith("FAILED ")}
        assert failed == runs[name][2], f"{name}: exit {proc.returncode}\n{tail(out)}"
        assert (proc.returncode == 0) == (not failed), tail(out)
        if name == "strict":  # the unsolved chapter fails where its verdicts differ
            assert "double: not implemented yet" in out and "all 5 cases passed" in out


def test_a_kernel_that_dies_while_starting_is_started_again(tmp_path):
    """minigps_book.nbval_retry on a real kernel that dies at start (an argument ipykernel rejects,
    as a kernel dies whose port another process took): once is retried, every time fails with the
    kernel's own stderr in the error."""
    nb = new_notebook(cells=[new_code_cell("print(1 + 1)", execution_count=1,
                                           outputs=[new_output("stream", name="stdout", text="2\n")])])
    bookutils.write(nb, tmp_path / "one.ipynb")
    (tmp_path / "die_first.py").write_text(
        "import os\n"
        "import minigps_book.nbval_retry as retry\n"
        "_start, _calls = retry._original_start, []\n"
        "def dying(*args, **kwargs):\n"
        "    _calls.append(1)\n"
        "    if len(_calls) <= int(os.environ['DIE_TIMES']):\n"
        "        kwargs = {**kwargs, 'extra_arguments': ['--no-such-flag']}\n"
        "    return _start(*args, **kwargs)\n"
        "retry._original_start = dying\n")
    cmd = nbval_cmd("--nbval", "one.ipynb") + ["-p", "die_first"]
    procs = {times: subprocess.Popen(cmd, cwd=tmp_path, text=True, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT,
                                     env=clean_env(DIE_TIMES=str(times), PYTHONPATH=os.pathsep.join(
                                         [str(tmp_path), os.environ.get("PYTHONPATH", "")])))
             for times in (1, 3)}
    out = {times: proc.communicate(timeout=300)[0] for times, proc in procs.items()}
    assert procs[1].returncode == 0 and "1 passed" in out[1], tail(out[1])
    assert "attempt 1 of 3, trying again" in out[1] and "--no-such-flag" in out[1], tail(out[1])
    assert procs[3].returncode != 0 and "kernel failed to start 3 times" in out[3], tail(out[3])
    assert "unrecognized arguments: --no-such-flag" in out[3], tail(out[3])


# ---------------------------------------------------------------------------------------------
# the real notebooks under nbval, and the HTML book

@pytest.fixture(scope="module")
def nbval_runs():
    """Strict nbval on solutions/ and lax nbval on chapters/, started together (two cores)."""
    procs = {}
    for name, mode, paths in [("solutions", "--nbval", SOLUTION_NBS),
                              ("chapters", "--nbval-lax", CHAPTER_NBS)]:
        if paths:
            procs[name] = (subprocess.Popen(
                nbval_cmd(mode, *(p.relative_to(REPO) for p in paths)), cwd=REPO,
                env=clean_env(), text=True, stdout=subprocess.PIPE, stderr=subprocess.STDOUT),
                time.perf_counter())
    yield procs
    for proc, _ in procs.values():
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def finish(procs, name):
    if name not in procs:
        pytest.skip(f"no notebooks in {name}/ yet")
    proc, start = procs[name]
    out = proc.communicate(timeout=3600)[0]
    print(f"nbval on {name}/: {time.perf_counter() - start:.1f} s\n{tail(out, 5)}")
    return proc.returncode, out


def test_nbval_strict_on_solutions(nbval_runs):
    code, out = finish(nbval_runs, "solutions")
    assert code == 0, tail(out, 120)


def test_nbval_lax_on_chapters(nbval_runs):
    """Every chapter, unsolved, runs top to bottom without an error."""
    code, out = finish(nbval_runs, "chapters")
    assert code == 0, tail(out, 120)


def test_html_book_builds(tmp_path):
    start = time.perf_counter()
    result = subprocess.run([PY, str(REPO / "book" / "build_html.py"), "--out", str(tmp_path),
                             "--strict", "--quiet"],
                            capture_output=True, text=True, cwd=REPO, timeout=600)
    assert result.returncode == 0, tail(result.stdout + result.stderr, 80)
    html = tmp_path / "_build" / "html"
    pages = ["index", "intro", "notation"] + [p.stem for p in SOLUTION_NBS]
    missing = [p for p in pages if not (html / f"{p}.html").exists()]
    assert not missing, missing
    print(f"HTML book: {len(SOLUTION_NBS)} notebook(s) in {time.perf_counter() - start:.1f} s")


def test_ch05_reference_moment_match_is_the_mixtures_moments():
    # chapter 05's exercise-3 reference against samples of the mixture drawn in two stages
    from minigps_book.ch05 import reference_moment_match
    rng = np.random.default_rng(5)
    K, D, n = 3, 2, 400_000
    weights = np.array([0.2, 0.5, 0.3])
    means = rng.normal(size=(K, D)) * 3 + 5
    A = rng.normal(size=(K, D, D))
    covariances = A @ np.swapaxes(A, 1, 2) + 0.1 * np.eye(D)
    mu, Sigma = reference_moment_match(weights, means, covariances)
    which = rng.choice(K, size=n, p=weights)
    L = np.linalg.cholesky(covariances)
    S = means[which] + np.einsum("nij,nj->ni", L[which], rng.standard_normal((n, D)))
    assert np.all(np.abs(S.mean(0) - mu) < 4 * np.sqrt(np.diag(Sigma) / n))
    assert np.abs(np.cov(S.T) - Sigma).max() < 0.02 * np.abs(Sigma).max()
    assert np.allclose(reference_moment_match(np.eye(K)[1], means, covariances)[1], covariances[1])


def test_importing_the_book_helpers_keeps_mujoco_warnings_out_of_the_cells_output(tmp_path):
    # MuJoCo's C-level warnings would land in whichever notebook cell the kernel flushes them into;
    # importing minigps_book collects them in minigps_book.mujoco_warnings instead.
    script = ("import numpy as np, mujoco, minigps_book\n"
              "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><body><joint/><geom size=\".1\"/>"
              "</body></worldbody></mujoco>')\n"
              "d = mujoco.MjData(m)\nd.qpos[0] = np.nan\nmujoco.mj_step(m, d)\n"
              "print(sorted(minigps_book.mujoco_warnings.items()))\n")
    out = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=clean_env(PYTHONPATH=str(REPO)),
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stderr == "" and "WARNING" not in out.stdout, (out.stdout, out.stderr)
    assert "QPOS at DOF 0" in out.stdout and out.stdout.strip().endswith(", 1)]"), out.stdout
