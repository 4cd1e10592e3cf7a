"""Stored studies (book/study.py, minigps_book.studies, results/): the stored results match the
source that made them, and the mechanism works end to end on a tiny synthetic study."""
import json
import subprocess
import sys
from pathlib import Path

import pytest

from minigps_book import studies
from minigps_book.studies import assert_within, stored

REPO = Path(__file__).resolve().parent.parent
PY = sys.executable
RESULT_FILES = sorted((REPO / "results").glob("*.json"))
FIELDS = {"study", "command", "date", "seeds", "source_sha256", "definition", "runs", "reduced"}


@pytest.mark.parametrize("path", RESULT_FILES, ids=lambda p: p.name)
def test_stored_result_matches_the_current_source(path):
    record = json.loads(path.read_text())
    assert FIELDS <= set(record), f"{path.name} lacks {FIELDS - set(record)}"
    result = studies.Stored(record, path)
    assert result.is_current(), (
        f"{path.relative_to(REPO)} was made from other source than today's minigps/, "
        f"minigps_worlds/ or study definition (hash {record['source_sha256'][:12]}): regenerate it "
        f"with `{record['command']}`")
    assert record["runs"] and all({"spec", "result", "seconds"} <= set(r) for r in record["runs"])


@pytest.mark.parametrize("name", studies.names())
def test_study_definitions(name):
    study = studies.load(name)
    full, reduced = study.specs(), study.specs(reduced=True)
    assert 0 < len(reduced) < len(full)
    assert all(spec in full for spec in reduced), "the reduced study must be a subset of the full one"
    assert all("seed" in spec for spec in full)
    json.dumps(full)  # specs are stored as JSON
    assert study.CHAPTER and study.DESCRIPTION


TINY = '''"""A tiny synthetic study: the mean of n draws from N(mu, 1)."""
import numpy as np

DESCRIPTION = "mean of n normal draws"
CHAPTER = "00_test"
{extra}

def specs(reduced=False):
    return [{{"mu": mu, "seed": s}} for mu in (0.0, 5.0) for s in (range(1) if reduced else range(4))]


def run(spec):
    if spec["mu"] > 100:
        raise RuntimeError("boom")
    rng = np.random.default_rng(spec["seed"])
    return {{"mean": float(rng.normal(spec["mu"], 1.0, 50).mean())}}
'''


def test_a_tiny_study_end_to_end(tmp_path):
    definition = tmp_path / "tiny.py"
    definition.write_text(TINY.format(extra=""))
    results = tmp_path / "results"
    cli = [PY, str(REPO / "book" / "study.py"), str(definition), "--results", str(results)]
    run = subprocess.run(cli, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "tiny: run 3 of 8" in run.stderr and "elapsed 0:0" in run.stderr and "left about" in run.stderr
    assert "wrote" in run.stdout
    record = json.loads((results / "tiny.json").read_text())
    assert record["command"] == f"python book/study.py {definition} --results {results}"
    assert record["seeds"] == [0, 1, 2, 3] and record["reduced"] is False
    assert record["date"].endswith("Z") and len(record["runs"]) == 8
    assert record["definition"] == str(definition.resolve())

    full = stored("tiny", results=results)
    assert full.is_current() and "8 runs, seeds 0-3" in full.caption()
    lo, hi = full.interval("mean", mu=5.0)
    assert 4.5 < lo <= hi < 5.5 and len(full.values("mean", mu=0.0)) == 4

    # the reduced study, run live, lies within the stored intervals of its kinds
    study = studies.load(definition)
    live = [{"spec": s, "result": study.run(s)} for s in study.specs(reduced=True)]
    checked = assert_within(live, full, "mean", by=("mu",))
    assert [kind for kind, _, _ in checked] == [{"mu": 0.0}, {"mu": 5.0}]
    wrong = [{"spec": {"mu": 0.0, "seed": 9}, "result": {"mean": 3.0}}]
    with pytest.raises(AssertionError, match="outside the stored interval.*regenerate it: python book/study.py"):
        assert_within(wrong, full, "mean", by=("mu",))

    # the stored source hash follows the study's own definition (minigps/ and minigps_worlds/ too)
    definition.write_text(TINY.format(extra="SCALE = 2.0"))
    assert not stored("tiny", results=results).is_current()

    # a failing run writes nothing
    definition.write_text(TINY.format(extra="").replace('(0.0, 5.0)', '(0.0, 500.0)'))
    before = (results / "tiny.json").read_bytes()
    run = subprocess.run(cli, capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert run.returncode != 0 and "not written" in run.stderr and "boom" in run.stderr
    assert (results / "tiny.json").read_bytes() == before


def test_source_hash_covers_the_library():
    files = {p.relative_to(REPO).parts[0] for p in studies.source_files(studies.load("adaptive_ablation"))}
    assert files == {"minigps", "minigps_worlds", "minigps_book"}
    names = {p.name for p in studies.source_files(studies.load("gps_knobs"))}
    assert {"gps.py", "_gps2d.py", "gps_knobs.py", "learning.py", "planar.py"} <= names
    # a 2D study's hash does not cover the MuJoCo arm: work on the arm leaves it current
    # nor the other studies: changing one study leaves the others current
    assert "gps_synthetic.py" not in names and "adaptive_ablation.py" not in names
    assert not any("arm7" in p.parts for p in studies.source_files(studies.load("gps_knobs")))


def test_study_cells_are_inserted_once_and_updated_in_place():
    sys.path.insert(0, str(REPO / "book"))
    import study_cells
    from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

    nb = new_notebook()
    nb.cells = [new_markdown_cell("# 07"), new_code_cell('print("3. adapting N as well ...")'),
                new_markdown_cell("### What was measured")]
    entry = {"notebook": "07_x", "after": 'print("3. adapting N as well',
             "cells": [("markdown", "m-id", "text"), ("code", "c-id", "print(1)")]}
    assert study_cells.apply(nb, entry)
    assert [c.get("id") for c in nb.cells][1:4] == [nb.cells[1].id, "m-id", "c-id"]
    assert not study_cells.apply(nb, entry) and len(nb.cells) == 5  # idempotent
    entry["cells"][1] = ("code", "c-id", "print(2)")
    assert study_cells.apply(nb, entry) and nb.cells[3].source == "print(2)" and len(nb.cells) == 5
    assert all(any(e["after"] in c.source for c in bookutils_read(REPO / "solutions" / f"{e['notebook']}.ipynb").cells)
               or any(cid == c.get("id") for _, cid, _ in e["cells"]
                      for c in bookutils_read(REPO / "solutions" / f"{e['notebook']}.ipynb").cells)
               for e in study_cells.CELLS), "an anchor of book/study_cells.py is gone from its notebook"


def bookutils_read(path):
    import nbformat
    with open(path, encoding="utf-8") as f:
        return nbformat.read(f, as_version=4)


def test_stale_studies_rerun_in_parallel_and_a_failure_stops_only_itself(tmp_path):
    a, b, bad = tmp_path / "tiny_a.py", tmp_path / "tiny_b.py", tmp_path / "tiny_bad.py"
    a.write_text(TINY.format(extra=""))
    b.write_text(TINY.format(extra="SCALE = 3.0"))
    bad.write_text(TINY.format(extra="").replace('(0.0, 5.0)', '(0.0, 500.0)'))
    chatty = tmp_path / "tiny_chatty.py"  # 200 KB of output: more than a pipe holds, so it must not block
    chatty.write_text(TINY.format(extra='import sys\nsys.stdout.write("chatter " * 25000)'))
    results = tmp_path / "results"

    def cli(*args):
        return subprocess.run([PY, str(REPO / "book" / "study.py"), *args, "--results", str(results)],
                              capture_output=True, text=True, cwd=tmp_path, timeout=300)

    run = cli(str(a), str(b), str(bad), str(chatty), "--jobs", "2")
    assert run.returncode == 1, run.stdout + run.stderr
    assert "3 of 4 studies written" in run.stdout and "failed: " in run.stdout and "boom" in run.stdout
    assert sorted(p.name for p in results.glob("*.json")) == ["tiny_a.json", "tiny_b.json", "tiny_chatty.json"]
    record = json.loads((results / "tiny_a.json").read_text())
    assert record["command"] == f"python book/study.py {a} --quiet --results {results}"  # its own command
    # --stale: the current ones are skipped, a changed definition is run again, the dry run runs nothing
    b.write_text(TINY.format(extra="SCALE = 4.0"))
    before = (results / "tiny_a.json").read_bytes()
    plan = cli(str(a), str(b), "--stale", "--dry-run")
    assert plan.returncode == 0 and "1 stale studies" in plan.stdout and "tiny_b" in plan.stdout
    assert "tiny_a" not in plan.stdout
    assert not stored("tiny_b", results=results).is_current()
    run = cli(str(a), str(b), "--stale", "--jobs", "2")
    assert run.returncode == 0 and "1 of 1 studies written" in run.stdout, run.stdout + run.stderr
    assert stored("tiny_b", results=results).is_current() and (results / "tiny_a.json").read_bytes() == before
    again = cli(str(a), str(b), "--stale")
    assert again.returncode == 0 and "nothing to run" in again.stdout
