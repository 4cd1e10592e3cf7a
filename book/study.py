"""Run a study too slow for a chapter and store its results in the repository.

    python book/study.py --list                    # the studies, their chapters, their state
    python book/study.py adaptive_ablation         # run it in full -> results/adaptive_ablation.json
    python book/study.py adaptive_ablation --reduced   # the chapter's live version -> ....reduced.json
    python book/study.py path/to/my_study.py --results /tmp/r   # a study file anywhere

The studies are the modules of ``minigps_book/studies/`` (their docstrings say what each measures
and which chapter quotes it). Progress (run i of n, elapsed, time left) goes to the terminal; the
file is written only when every run finished, with the command, the seeds, the date, the seconds
per run and the SHA-256 of the source that ran (minigps/, minigps_worlds/ and the study's own
definition). ``tests/test_studies.py`` fails when that hash no longer matches the source: then
re-run the command the failure names. Chapters load the file with ``minigps_book.stored(NAME)``.
"""
import argparse
import json
import os
import shlex
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("OMP_NUM_THREADS", "1")  # as book/execute.py: threaded BLAS is slower here

from minigps_book import studies  # noqa: E402


def status(name, results):
    path = studies.result_path(name, results=results)
    if not path.exists():
        return "not stored"
    record = json.loads(path.read_text(encoding="utf-8"))
    current = record["source_sha256"] == studies.source_hash(studies.load(name))
    return (f"stored {record['date']}, {len(record['runs'])} runs, "
            + ("source current" if current else "SOURCE CHANGED: re-run"))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", nargs="?", help="a study name (see --list) or a .py file")
    parser.add_argument("--reduced", action="store_true",
                        help="the reduced version (what the chapter runs live)")
    parser.add_argument("--list", action="store_true", help="list the studies and exit")
    parser.add_argument("--results", type=Path, default=studies.RESULTS,
                        help="folder of the result files (default: results/ of the repository)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    args = parser.parse_args(argv)
    if args.list or not args.study:
        for name in studies.names():
            study = studies.load(name)
            n, r = len(study.specs()), len(study.specs(reduced=True))
            print(f"{name:20s} chapter {getattr(study, 'CHAPTER', '-')}, {n} runs ({r} reduced): "
                  f"{study.DESCRIPTION}\n{'':20s} {status(name, args.results)}")
        return 0 if args.list else 2
    study = studies.load(args.study)
    command = "python book/study.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    out = studies.result_path(study.NAME, args.reduced, args.results)
    try:
        record = studies.run_study(study, reduced=args.reduced,
                                   progress=None if args.quiet else sys.stderr, command=command)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {out} not written", file=sys.stderr)
        return 130
    except Exception:
        print(f"\na run failed: {out} not written", file=sys.stderr)
        raise
    studies.write(record, out)
    print(f"wrote {out}: {len(record['runs'])} runs in {record['seconds']:.0f} s, source "
          f"{record['source_sha256'][:12]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
