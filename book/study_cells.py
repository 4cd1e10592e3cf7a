"""Put the cells that show a stored study into the solution notebooks that quote it (idempotent).

    python book/study_cells.py          # insert or update the cells, then: python book/execute.py 07
    python book/study_cells.py --check  # exit 1 if a notebook lacks its study cells

Each entry of CELLS names a notebook, the cell after which the study's cells go (found by a line
of its source) and the cells (with fixed ids, so that a second run updates them in place instead
of adding more). The code cell loads ``results/NAME.json`` with ``minigps_book.stored``, prints
where its numbers come from (``caption``), its table and its figure, and asserts that the runs
the chapter made live lie within the stored intervals. Re-execute the notebooks it changed.
"""
import argparse
import sys
from pathlib import Path

from nbformat.v4 import new_code_cell, new_markdown_cell

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bookutils  # noqa: E402

ABLATION_MD = """\
### The full ablation, stored

Twelve seeds and six configurations (the four above, a fixed $\\epsilon = 500$, and the adaptive rule
started at $\\epsilon_0 = 100$) take several minutes, too long for the chapter. They are the study
`adaptive_ablation` (`minigps_book/studies/adaptive_ablation.py`), run by
`python book/study.py adaptive_ablation` and stored in `results/adaptive_ablation.json`. The table
and the figure below, and every number this chapter quotes for twelve seeds or for the last two
configurations, come from that file; the cell says when and from which source it was made. The live runs above
(seeds 0-2 of the first four configurations) are the study's reduced version: the cell asserts
that each of them lies within the stored range of its task and configuration."""

ABLATION_CODE = """\
from minigps_book import assert_within, stored

ablation = stored("adaptive_ablation")
print(ablation.caption())
print(ablation.table())
fig, ax = plt.subplots(figsize=(9, 4))
ablation.plot(ax)
fig.tight_layout()
plt.show()
live_runs = [{"spec": {"task": task, "config": name, "seed": seed}, "result": {"samples": BUDGET if r is None else r}}
             for (task, name), rs in results.items() for seed, r in zip(SEEDS, rs)]
assert_within(live_runs, ablation, "samples", by=("task", "config"), slack=3)
print(f"the {len(live_runs)} live runs above lie within the stored range of their task and configuration (+-3 samples)")"""

TABLE1_MD = """\
### Table I in 2D, stored: six seeds, 30 trials per cell

One training run per row and 5 trials per cell cannot tell a controller that succeeds 5 times in 5
from one that succeeds 4 or 3 times in 5: the 95 % Wilson interval of 5/5 reaches down to 0.57, and
that of 4/5 spans 0.38 to 0.96. The study `table1_2d` (`minigps_book/studies/table1_2d.py`) trains
every row from six seeds (0-5) and tests each controller as above, 30 trials per cell; it takes
about two minutes, so it is run by `python book/study.py table1_2d` and stored in
`results/table1_2d.json`. Every number below and in the rest of this chapter about more than one
training seed of Table I comes from that file; the cell says when and from which source it was
made, and asserts that the live seed-0 rows above lie within the stored range of their row.
Each cell gives the successes over the six seeds with their 95 % interval, then each seed's score."""

TABLE1_CODE = """\
from minigps_book import assert_within, stored

table1 = stored("table1_2d")
print(table1.caption())
print(table1.table())
fig, ax = plt.subplots(figsize=(8, 4))
table1.plot(ax)
fig.tight_layout()
plt.show()
live_runs = [{"spec": {"task": name, "train_cm": k, "seed": 0},
              "result": {f"{rho} cm": v for rho, v in zip(RADII, table[name][k])}} for name in TASKS for k in TRAIN_CM]
for rho in RADII:
    assert_within(live_runs, table1, f"{rho} cm", by=("task", "train_cm"), slack=1)
print(f"the {len(live_runs)} live seed-0 rows above lie within the stored per-seed range of their row (+-1 trial)")
print(ch06.comparisons(table1, table, TRAIN_CM, RADII))"""

# ---- chapter 09: the stored GPS studies (gps_synthetic, gps_start_pose, gps_knobs)
SEEDS_CODE = """\
synthetic = stored("gps_synthetic")
print(synthetic.caption())
seeds50 = synthetic.select(n_synthetic=50)
ch09.print_table({f"pi_theta, seed {r['spec']['seed']}": r["result"]["train_successes"] + r["result"]["test_successes"]
                  for r in seeds50})
s50 = synthetic.study().summary(synthetic, 50)
pairs = 9 * s50["seeds"]
print(f"\\npi_theta: >= 4/5 at {s50['pairs_at_least_4']} of {pairs} position-seed pairs, 5/5 at {s50['pairs_5']}")
print(f"all {seeds50[0]['result']['trials']} trials per position of the {s50['seeds']} seeds: "
      f"training positions {rate(*s50['train_trials'])}, test positions {rate(*s50['test_trials'])}")
failed = [round(e, 1) for r in seeds50 for e, ok in zip(r["result"]["mean_action_final_error_cm"],
          r["result"]["mean_action_train_successes"] + r["result"]["mean_action_test_successes"]) if not ok]
print(f"mean action: failed at {s50['mean_action_failures']} of {pairs} position-seed pairs; "
      f"their largest point error (cm): {failed}")
live_runs = [{"spec": {"n_synthetic": 50, "seed": 0}, "result": ours}]
for key in ("test_at_least_4", "train_at_least_4"):
    assert_within(live_runs, synthetic, key, by=("n_synthetic",), slack=1)
print("this chapter's run (seed 0) lies within the stored range of the six seeds (+-1 position at >= 4/5)")"""

START_POSE_MD = """\
### One start pose for all targets, and the paper's remedy

Every target above has its own start pose, 2 cm to the left of and 7 cm above it. With one start
pose shared by all targets, $\\mathbf{q}$ at $t = 0$ is the same for every target and the network must
read the target from $\\mathbf{p} - \\mathbf{p}^\\star$ alone. The stored study `gps_start_pose`
(`minigps_book/studies/gps_start_pose.py`, run by `python book/study.py gps_start_pose`) trains the
same recipe on a smaller region, 6 x 3 cm, from one start pose 2 cm to the left of and 9 cm above
its centre. Before giving each target its own start pose, it tries the paper's remedy for a
controller that must work where it was not trained exactly (Section VII-B, Table I): the target
(here the slot) is displaced at every training trial, by a planar Gaussian of standard deviation 1
or 2 cm, and the state, as in the paper, does not show the displacement. The test is on the
undisplaced slot, 20 trials per position."""

START_POSE_CODE = """\
start_pose = stored("gps_start_pose")
print(start_pose.caption())
print(start_pose.table())
shared = ch09.environment(ch09.SHARED_HALF, shared_start=True)
moves = [100 * np.linalg.norm(shared.start_tip(c) - shared.conditions[c]) for c in range(len(shared.conditions))]
print(f"the tip's move from the shared start: {min(moves):.1f}-{max(moves):.1f} cm; "
      f"from a start pose of its own: {100 * np.linalg.norm(env.start_tip(0) - env.conditions[0]):.1f} cm")
runs = {r["spec"]["perturbation_cm"]: r["result"] for r in start_pose.runs}
k = {p: (sum(r["test_successes_all"]), 5 * r["trials"]) for p, r in runs.items()}
assert all(r["samples_until_within"] is None for r in runs.values())       # never all four within 0.5 cm
assert distinguishable(*k[0.0], *k[2.0]) and k[2.0][0] < k[0.0][0]          # the perturbation made it worse"""

SEEDS_DISCUSSION = """\
Over the six seeds the stochastic policy reached at least 4/5 at 53 of the 54 position-seed pairs,
all 53 of them 5/5 (the exception is a training position), and succeeded in 600/600 [0.99-1.00] of
all test trials and 469/480 [0.96-0.99] of the training trials. Unlike the paper's lego policy,
whose failures were at the training corners (the first table), ours rarely fails anywhere; the 2D
world is kinder than the real one (no perception noise, no compliance in the gripper, exact
repeatable resets). These intervals count every trial as independent; the trials of one seed share
its policy, so they describe these six trained policies rather than the next training run.

The mean action is worth a note. The policy that GPS trains is the *stochastic*
$\\pi_\\theta(\\mathbf{u}|\\mathbf{x}) = \\mathcal{N}(\\mu_\\theta(\\mathbf{x}), \\Sigma_\\pi)$: the constraint matches it
to the stochastic controllers, whose samples are what the network saw. Its mean is a different
controller, which the training never looked at, and nothing guarantees that it works. With the
chapter's recipe it did, at every position of every seed (the printout); without synthetic samples
it failed more often than the stochastic policy (section 6). Here is the stochastic policy at
test position #1 (the centre), a target it never trained on:"""

START_POSE_DISCUSSION = """\
From one shared start pose GPS does not converge in 10 iterations: in none of the three runs were
the four controllers within 0.5 cm of their targets at the same iteration, and the policy succeeded
in 45/100 [0.36-0.55] of the test trials without perturbation. The paper's remedy does not help
here; it hurts: 19/100 [0.13-0.28] of the test trials with a 1 cm perturbation during training,
7/100 [0.03-0.14] with 2 cm. These intervals are over the trials of one training run each (seed 0),
not over training runs, so they say that these three policies differ, not by how much the remedy
hurts on average. That it does not help is plausible from what it is for. In the paper it makes a
controller that already works robust to a target it does not see exactly, by training on a spread
of targets. Here the controllers have not yet learned the longer moves from the shared start (the
printout), and a slot that moves at every trial, unseen in the state, adds noise to the very samples
the dynamics fits and the cost need; nor does it help the network tell the targets apart, which it
must now do from $\\mathbf{p} - \\mathbf{p}^\\star$ alone. So the chapter gives each target its
own start pose, as chapters 06 and 07 do."""

KNOBS_MD = """\
The remaining GPS knobs (`inner` alternations per dual step, the dual step `alpha`, `lam0`, and a
tighter trust region `eps_max = 20` instead of the default $100\\epsilon_0$) are the stored study
`gps_knobs` (`minigps_book/studies/gps_knobs.py`, run by `python book/study.py gps_knobs`): seven
variants, seeds 0 and 1 each, tested as in section 5. The last column is the total number of samples
after which all four controllers first ended within 0.5 cm of their targets, one entry per seed."""

KNOBS_DISCUSSION = """\
Two seeds per variant are anecdotes, not a ranking, but two things stand out. The smaller dual step,
`alpha = 0.3`, let controllers run away from the policy (one condition ended at 506 nats), and it is
the one variant whose success over all trials, 333/360 [0.89-0.95], is distinguishable from the
chapter's 360/360 [0.99-1.00] (asserted): the price of disagreement rose too slowly. The tighter trust
region, `eps_max = 20`, slowed the controllers: in one seed they were never all within 0.5 cm at the
same iteration, in the other only after 120 samples, against 72 and 96 with the default bound. The
other variants lie within what two seeds can tell apart; the defaults sit in a range where the
outcome is insensitive. (The intervals count trials as independent, as in section 5.)"""

SYNTHETIC_CODE = """\
print(synthetic.caption())
print(synthetic.table())
fig, ax = plt.subplots(figsize=(8, 4))
synthetic.plot(ax)
fig.tight_layout()
plt.show()
s0 = synthetic.study().summary(synthetic, 0)
for name, s in (("50 synthetic + 3 real", s50), ("3 real states only", s0)):
    print(f"{name:22s}: test positions >= 4/5 {rate(s['test_at_least_4'], 5 * s['seeds'])}, lowest {s['lowest_test_first5']}/5; "
          f"test trials {rate(*s['test_trials'])}; final KL median {s['kl_median']:.1f} nats, worst condition "
          f"{s['worst_condition_kl']:.0f}; mean action failed at {s['mean_action_failures']} of {9 * s['seeds']} pairs")
assert s50["kl_median"] < s0["kl_median"]                      # a closer match with synthetic states
assert distinguishable(*s0["test_trials"], *s50["test_trials"])  # told apart by 20 trials per position ...
assert not distinguishable(s0["test_at_least_4"], 30, s50["test_at_least_4"], 30)   # ... not by 5"""

KNOBS_CODE = """\
knobs = stored("gps_knobs")
print(knobs.caption())
print(knobs.table())
trials = {v: (sum(sum(r["result"]["test_successes_all"]) + sum(r["result"]["train_successes_all"]) for r in knobs.select(variant=v)),
              sum(9 * r["result"]["trials"] for r in knobs.select(variant=v))) for v in ("this chapter", "alpha = 0.3")}
assert distinguishable(*trials["this chapter"], *trials["alpha = 0.3"])"""


CELLS = [
    {"notebook": "06_trajopt", "after": 'assert table[name][0][0] == n',
     "cells": [("markdown", "stored-table1-text", TABLE1_MD),
               ("code", "stored-table1", TABLE1_CODE)]},
    {"notebook": "07_adaptive", "after": 'print("3. adapting N as well',
     "cells": [("markdown", "stored-ablation-text", ABLATION_MD),
               ("code", "stored-ablation", ABLATION_CODE)]},
    {"notebook": "09_gps", "after": "stored study of six seeds tells more",
     "cells": [("code", "stored-seeds", SEEDS_CODE), ("markdown", "stored-seeds-discussion", SEEDS_DISCUSSION)]},
    {"notebook": "09_gps", "after": "which is what the expectation over",
     "cells": [("markdown", "stored-start-pose-text", START_POSE_MD), ("code", "stored-start-pose", START_POSE_CODE),
               ("markdown", "stored-start-pose-discussion", START_POSE_DISCUSSION)]},
    {"notebook": "09_gps", "after": "## 6. Synthetic samples",
     "cells": [("code", "stored-synthetic", SYNTHETIC_CODE)]},
    {"notebook": "09_gps", "after": "network trains on\n39-dimensional states.",
     "cells": [("markdown", "stored-knobs-text", KNOBS_MD), ("code", "stored-knobs", KNOBS_CODE),
               ("markdown", "stored-knobs-discussion", KNOBS_DISCUSSION)]},
]


def apply(nb, entry):
    """Insert or update ``entry``'s cells in ``nb``; return True if anything changed."""
    ids = [c.get("id") for c in nb.cells]
    changed = False
    anchor = next((i for i, c in enumerate(nb.cells) if entry["after"] in c.source), None)
    if anchor is None and not any(cid in ids for _, cid, _ in entry["cells"]):
        raise SystemExit(f"{entry['notebook']}: no cell contains {entry['after']!r}; adapt "
                         "book/study_cells.py to where the study belongs now")
    position = anchor + 1 if anchor is not None else None
    for kind, cid, source in entry["cells"]:
        ids = [c.get("id") for c in nb.cells]
        if cid in ids:
            cell = nb.cells[ids.index(cid)]
            if cell.source != source:
                cell.source, changed = source, True
            position = ids.index(cid) + 1
            continue
        cell = new_markdown_cell(source) if kind == "markdown" else new_code_cell(source)
        cell["id"] = cid
        nb.cells.insert(position, cell)
        position += 1
        changed = True
    return changed


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true")
    parser.add_argument("--solutions", type=Path, default=bookutils.SOLUTIONS)
    args = parser.parse_args(argv)
    todo = []
    for entry in CELLS:
        path = args.solutions / f"{entry['notebook']}.ipynb"
        nb = bookutils.read(path)
        if apply(nb, entry):
            todo.append(path)
            if not args.check:
                bookutils.write(nb, path)
                print(f"updated the study cells of {path}")
    if args.check:
        for path in todo:
            print(f"{path}: study cells missing or out of date")
        return 1 if todo else 0
    if todo:
        print("now re-execute them: python book/execute.py "
              + " ".join(p.name[:2] for p in todo))
    else:
        print("every study cell is in place")
    return 0


if __name__ == "__main__":
    sys.exit(main())
