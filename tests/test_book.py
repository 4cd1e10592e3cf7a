"""The book's machinery and its notebooks.

- the chapter generator (book/make_chapters.py), on synthetic notebooks and on the repository;
- the check-cell helpers (minigps_book.checks);
- the notebook rules for every notebook in solutions/ and chapters/;
- end to end on a synthetic notebook: execute, generate, nbval strict/lax, solved chapter;
- strict nbval on solutions/ and lax nbval on chapters/ (subprocesses, run concurrently);
- the HTML book builds.

Quick run without the notebooks and the HTML build: pytest -k "not nbval and not html".
"""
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
from minigps_book.checks import Args, check, choose, evaluate, seeded  # noqa: E402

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
    return [PY, "-m", "pytest", mode, "--nbval-current-env", "-p", "no:cacheprovider", "-q",
            "-o", "addopts=", "-rf", *map(str, paths)]


def tail(text, n=60):
    return "\n".join(text.splitlines()[-n:])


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
    assert "stale:" in result.stdout and "03_synthetic" in result.stdout
    assert "missing:" in result.stdout and "12_more" in result.stdout
    assert "orphan:" in result.stdout and "13_orphan" in result.stdout
    make_chapters.run(sol, chap, toc, prune=True, out=messages.append)
    assert sorted(p.name for p in chap.iterdir()) == ["03_synthetic.ipynb", "12_more.ipynb"]
    assert "Part II" in toc.read_text()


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
    problems = "\n".join(bookutils.hygiene_problems(bad, "solution"))
    for phrase in ["kernelspec", "# Title", "order 1..N", "SVG", "stderr", "error output",
                   "memory address", "top level", "empty code cell"]:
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
    assert err == "" and out.count("\n") == 1
    return out.strip()


def test_check_verdicts(capsys):
    assert verdict_of(capsys, right_solve, reference_solve, random_system) == \
        "right_solve: all 5 cases passed"
    assert verdict_of(capsys, unsolved_solve, reference_solve, random_system) == \
        "unsolved_solve: not implemented yet"
    assert verdict_of(capsys, wrong_solve, reference_solve, random_system, n=3) == \
        "wrong_solve: case 1 of 3 failed: max abs error 0.25 in output[0]"
    msg = verdict_of(capsys, crashing_solve, reference_solve, random_system, name="solve")
    assert msg.startswith("solve: case 1 of 5 raised ValueError: ")
    assert verdict_of(capsys, wrong_solve, reference_solve, random_system, atol=0.3) == \
        "wrong_solve: all 5 cases passed"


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
    assert evaluate(off_k, ref, cases).message == \
        "off_k: case 1 of 3 failed: max abs error 0.5 in output.k"
    assert evaluate(lambda T, gain: (1, 2), ref, cases, name="f").message == \
        "f: case 1 of 3 failed: output is a tuple, expected a LinearGaussianController"
    assert evaluate(lambda x: np.zeros(3), lambda x: np.zeros((3, 1)), [0], name="f").message \
        == "f: case 1 of 1 failed: output has shape (3,), expected (3, 1)"
    assert evaluate(lambda x: {"a": 1.0}, lambda x: {"a": 1.0, "b": 2.0}, [0], name="f").message \
        == "f: case 1 of 1 failed: output has no key 'b'"
    assert evaluate(lambda x: np.nan, lambda x: 1.0, [0], name="f").message == \
        "f: case 1 of 1 failed: output contains NaN"
    assert evaluate(lambda x: 1, lambda x: 1.0, [0], name="f").passed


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
    ref = f"the reference {reference_solve.__module__}.reference_solve"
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


# ---------------------------------------------------------------------------------------------
# end to end on a synthetic notebook: execute, generate, nbval

E2E_CELLS = [
    ("md", "# End to end\n\nA throwaway chapter."),
    ("code", "import numpy as np\nimport matplotlib.pyplot as plt\n"
             "from minigps_book import check, choose"),
    ("code", "def reference_double(x):\n    return x + x"),
    ("code", "def double(x):\n    ### BEGIN SOLUTION\n    return 2 * x\n    ### END SOLUTION"),
    ("code", "check(double, reference_double, lambda rng: rng.normal(size=3))"),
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
