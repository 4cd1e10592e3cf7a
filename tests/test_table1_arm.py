"""Chapter 12's Table I study on the arm (minigps_book/studies/table1_arm.py): the paper's table as
the study quotes it, the test trials, the friction-cone prediction of the ring's capture window
(against a brute-force geometry oracle and against the simulated baseline), and the reading of
a stored record (counts, first-5 cells) against independent counts of the verdicts."""
import json
import re
from pathlib import Path

import numpy as np
import pytest

from minigps_book.studies import Stored, stored
from minigps_book.studies import table1_arm as study
from minigps_worlds.arm7 import CM, KinematicBaseline, rollout
from minigps_worlds.learning import arm_env

REPO = Path(__file__).resolve().parent.parent
PAPER_TEX = REPO.parent / "shared" / "paper" / "robotgps.tex"


def test_the_quoted_table_is_the_papers():
    if not PAPER_TEX.exists():
        pytest.skip(f"{PAPER_TEX} is not on this machine")
    tex = PAPER_TEX.read_text()
    body = tex[tex.index(r"\label{tbl:var}") - 3000:tex.index(r"\label{tbl:var}")]
    body = body[body.index("lego block"):]
    lego, ring = body.split("ring on peg")
    for task, part in (("lego", lego), ("ring", ring)):
        found = {}
        for name, cells in re.findall(r"^\s*(0 cm|1 cm|2 cm|kinematic baseline)\s*&(.*?)\\\\", part, re.M):
            row = "baseline" if name == "kinematic baseline" else int(name[0])
            fractions = [c.strip() for c in cells.split("&")]
            assert all(f.endswith("/5") for f in fractions)
            found[row] = tuple(int(f.split("/")[0]) for f in fractions)
        assert found == study.PAPER[task], task


def test_test_trials_are_seeded_shared_by_rows_and_at_the_radius():
    env = arm_env("ring", perturbation=1.5 * CM, perturbation_mode="radius")
    offsets = []
    for k in range(6):
        a = env.reset(0, study.trial_rng(1.5, k))
        b = env.reset(0, study.trial_rng(1.5, k))
        np.testing.assert_array_equal(a, b)
        offsets.append(env.offset[:2].copy())
    offsets = np.array(offsets)
    np.testing.assert_allclose(np.linalg.norm(offsets, axis=1), 1.5 * CM, rtol=1e-12)
    angles = np.arctan2(offsets[:, 1], offsets[:, 0])
    assert len(np.unique(np.round(angles, 6))) == 6  # the trials differ in direction
    # the first trials at a radius are the same whatever the number of trials (the 5-trial cells
    # are the first 5 of the 20), and differ between radii
    assert study.trial_rng(1, 0).random() == study.trial_rng(1, 0).random() != study.trial_rng(2, 0).random()


def _capture_by_sampling(a, b, c, mu, n=20001):
    """The capture edge found by brute force: points of the mating circle (radius a + c, offset d)
    around the lead-in's axis; the one nearest the axis lands first, and the lead-in's slope there
    (a finite difference of its height profile b sqrt(1 - (rho/a)^2)) must beat the friction; bisect d."""
    phi = np.linspace(0, 2 * np.pi, n)
    r = a + c

    def height(rho):
        return b * np.sqrt(np.clip(1 - (rho / a) ** 2, 0, None))

    def slides(d):
        rho = np.hypot(d + r * np.cos(phi), r * np.sin(phi)).min()
        if rho >= a:
            return True
        h = 1e-9
        return (height(rho - h) - height(rho + h)) / (2 * h) > mu

    lo, hi = 0.0, r
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if slides(mid) else (lo, mid)
    return lo


@pytest.mark.parametrize("mu", [0.0, 0.1, 0.3, 0.5, 1.0, 3.0])
def test_capture_offset_matches_the_sampled_geometry(mu):
    R, c = 1.0 * CM, 0.2e-3
    assert study.capture_offset(R, c, mu) == pytest.approx(_capture_by_sampling(R, R, c, mu), abs=2e-6)
    # the lego's lead-in: a stud's flat ellipsoidal cap (4.7 mm wide, 1.5 mm tall), 0.1 mm clearance
    a, b = 4.7e-3, 1.5e-3
    assert study.lead_in_capture(a, b, 1e-4, mu) == pytest.approx(_capture_by_sampling(a, b, 1e-4, mu), abs=2e-6)


def test_capture_offset_limits_and_bad_input():
    assert study.capture_offset(0.01, 2e-4, 0.0) == pytest.approx(0.0102)   # frictionless: the bore's radius
    assert study.capture_offset(0.01, 2e-4, 1e9) == pytest.approx(2e-4)     # no slip: only the clearance
    for kwargs in ({"peg_radius": -0.01}, {"clearance": np.nan}, {"friction": -1.0}):
        args = {"peg_radius": 0.01, "clearance": 2e-4, "friction": 1.0, **kwargs}
        with pytest.raises(ValueError, match=next(iter(kwargs))):
            study.capture_offset(**args)


@pytest.mark.parametrize("mu, inside, outside", [(1.0, 0.2, 0.6), (0.1, 0.6, 1.2)])
def test_the_baseline_seats_the_ring_inside_the_predicted_edge_and_not_far_outside(mu, inside, outside):
    edge = study.capture_offset(1.0 * CM, 0.2e-3, mu) / CM
    assert inside < edge < outside
    for rho, want in ((inside, True), (outside, False)):
        env = arm_env("ring", perturbation=rho * CM, perturbation_mode="radius", scene_options={"friction": mu})
        for k in range(2):
            assert rollout(env, KinematicBaseline(env, 0), 0, study.trial_rng(rho, k))["success"] == want, (mu, rho, k)


def _fake_record():
    """A stored record of the study's layout with known verdicts (drawn at random)."""
    g = np.random.default_rng(3)
    runs = []
    for spec in study.specs():
        radii = study.CAPTURE_OFFSETS[spec["task"]] if spec["kind"] == "capture" else (
            study.RADII if spec["kind"] == "longer" else study.WINDOW[spec["task"]])
        n = study.CAPTURE_TRIALS if spec["kind"] == "capture" else study.TRIALS
        def cells(radii, n):
            out = {}
            for rho in radii:
                v = "".join("1" if b else "0" for b in g.random(n) < g.random())
                out[study.key(rho)] = {"successes": v.count("1"), "verdicts": v, "error_mm": [0.0] * n}
            return out

        window = cells(radii, n)
        result = {"window": window, "samples": 50, **study._flat(window)}
        if spec["kind"] == "learned" and spec["seed"] == 0:
            for s in study.NOISE_SCALES:
                result.update(study._flat(cells(study.EDGE[spec["task"]], n), f" noise x{s:g}"))
        if spec["kind"] == "learned" and spec["task"] == "ring":
            result.update(study._flat(cells(study.LOW_FRICTION_RADII, n), " at low friction"))
        runs.append({"spec": spec, "result": result, "seconds": 1.0})
    return {"study": "table1_arm", "runs": runs, "seeds": [0, 1, 2]}, runs


def test_cells_count_the_stored_verdicts():
    record, runs = _fake_record()
    result = Stored(record, "fake.json")
    for task in study.TASKS:
        for row in study.rows(task):
            mine = [r for r in runs if r["spec"]["task"] == task and (
                r["spec"]["kind"] == "baseline" if row == "baseline"
                else r["spec"]["kind"] == "learned" and r["spec"]["train_cm"] == row)]
            for rho in study.RADII:
                v = [r["result"]["window"][study.key(rho)]["verdicts"] for r in mine]
                assert study.counts(result, task, row, rho) == (sum(s.count("1") for s in v), 20 * len(v))
                assert study.counts(result, task, row, rho, trials=5) == (sum(s[:5].count("1") for s in v), 5 * len(v))
                seed0 = [r for r in mine if r["spec"]["seed"] == 0][0]["result"]["window"][study.key(rho)]["verdicts"]
                assert study.counts_seed0(result, task, row, rho) == seed0[:5].count("1")
    text = study.table(result)
    assert text.count("kinematic baseline") == 2 and "1/5" in study.table(result, trials=5)
    # the experiments' tables read the same record (every row of them present)
    assert len(study.noise_rows(result).splitlines()) == 2 * (1 + len(study.TRAIN_CM))
    assert len(study.friction_rows(result).splitlines()) == 1 + len(study.TRAIN_CM)
    assert len(study.budget_rows(result).splitlines()) == 1 + 2 * len(study.LONGER)
    assert all(line.endswith("distinguishable") for line in study.comparisons(result).splitlines())


def test_the_stored_study_is_consistent_with_its_verdicts():
    try:
        result = stored("table1_arm")
    except FileNotFoundError:
        pytest.skip("results/table1_arm.json not stored yet")
    assert {json.dumps(r["spec"], sort_keys=True) for r in result.runs} == {
        json.dumps(s, sort_keys=True) for s in study.specs()}
    for r in result.runs:
        for k, cell in r["result"]["window"].items():
            assert len(cell["verdicts"]) == (study.CAPTURE_TRIALS if r["spec"]["kind"] == "capture" else study.TRIALS)
            assert r["result"][k] == cell["successes"] == cell["verdicts"].count("1")
            assert r["result"][f"{k} (5)"] == cell["verdicts"][:5].count("1")
            # a success needs every point within the scene's 5 mm of its real target
            ok = np.array([v == "1" for v in cell["verdicts"]])
            assert np.all(np.array(cell["error_mm"])[ok] <= 5.0)


def test_the_noise_study_reads_its_runs_and_table_i_row_by_seed():
    """table1_noise.successes: scale 1 is table1_arm's unperturbed row (no mean action stored for
    it: None), the other scales the study's own runs, both in seed order, counts of the verdicts."""
    from minigps_book.studies import table1_noise as tn
    try:
        table1, noise = stored("table1_arm"), stored("table1_noise")
    except FileNotFoundError:
        pytest.skip("results/table1_noise.json not stored yet")
    assert {json.dumps(r["spec"], sort_keys=True) for r in noise.runs} == {
        json.dumps(s, sort_keys=True) for s in tn.specs()}
    for task in study.TASKS:
        rho = study.WINDOW[task][1]
        row = {r["spec"]["seed"]: r["result"]["window"][study.key(rho)]["verdicts"].count("1")
               for r in table1.select(kind="learned", task=task, train_cm=0)}
        assert tn.successes(noise, table1, task, 1, rho) == [row[s] for s in sorted(row)]
        assert tn.successes(noise, table1, task, 1, rho, mean=True) is None
        for scale in tn.SCALES:
            for which, mean in (("window", False), ("mean_window", True)):
                own = {r["spec"]["seed"]: r["result"][which][study.key(rho)]["verdicts"].count("1")
                       for r in noise.select(task=task, scale=scale)}
                assert tn.successes(noise, table1, task, scale, rho, mean) == [own[s] for s in sorted(own)]
    assert len(tn.table(noise, table1).splitlines()) == sum(1 + len(study.WINDOW[t]) for t in study.TASKS)
