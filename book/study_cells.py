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

CELLS = [
    {"notebook": "06_trajopt", "after": 'assert table[name][0][0] == n',
     "cells": [("markdown", "stored-table1-text", TABLE1_MD),
               ("code", "stored-table1", TABLE1_CODE)]},
    {"notebook": "07_adaptive", "after": 'print("3. adapting N as well',
     "cells": [("markdown", "stored-ablation-text", ABLATION_MD),
               ("code", "stored-ablation", ABLATION_CODE)]},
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
