"""Run a study too slow for a chapter and store its results in the repository.

    python book/study.py --list                    # the studies, their chapters, their state
    python book/study.py adaptive_ablation         # run it in full -> results/adaptive_ablation.json
    python book/study.py adaptive_ablation --reduced   # the chapter's live version -> ....reduced.json
    python book/study.py path/to/my_study.py --results /tmp/r   # a study file anywhere
    python book/study.py --stale --dry-run         # which stored files a source change made stale
    python book/study.py --stale --jobs 2          # re-run them all, 2 at a time, longest first

After a change to minigps/ every study is stale (each hashes the library). ``--stale`` selects the
studies whose file is missing or was made from other source (of those named, or of all);
``--jobs N`` runs them in N processes, each as ``python book/study.py NAME --quiet`` (so each file
records its own command), the longest first by its stored seconds, with a line as each starts and
ends. A study that fails writes nothing and the others go on; the exit status is then 1.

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
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))
os.environ.setdefault("OMP_NUM_THREADS", "1")  # as book/execute.py: threaded BLAS is slower here

from minigps_book import studies  # noqa: E402


def stored_record(name, results):
    """The stored record of study ``name`` (a name or a .py file), or None if there is none."""
    path = studies.result_path(studies.load(name).NAME, results=results)
    return json.loads(path.read_text(encoding="utf-8")) if path.exists() else None


def is_stale(name, results):
    """Whether the stored file is missing or was made from other source than today's."""
    record = stored_record(name, results)
    return record is None or record["source_sha256"] != studies.source_hash(studies.load(name))


def status(name, results):
    record = stored_record(name, results)
    if record is None:
        return "not stored"
    return (f"stored {record['date']}, {len(record['runs'])} runs, "
            + ("SOURCE CHANGED: re-run" if is_stale(name, results) else "source current"))


def run_many(args):
    """--stale / several studies / --jobs: each study in its own ``book/study.py NAME --quiet``."""
    if args.reduced or args.list:
        print("--reduced and --list take one study at a time", file=sys.stderr)
        return 2
    names = args.study or studies.names()
    for name in names:
        studies.load(name)  # an unknown name fails here, before anything runs
    chosen = [n for n in names if is_stale(n, args.results)] if args.stale else list(names)
    if not chosen:
        print("every stored study is current: nothing to run")
        return 0
    estimate = {n: (stored_record(n, args.results) or {}).get("seconds") for n in chosen}  # for scheduling
    known = [e for e in estimate.values() if e is not None]
    fallback = max(known) if known else 0.0  # an unknown study is scheduled as the longest known
    order = sorted(chosen, key=lambda n: -(estimate[n] if estimate[n] is not None else fallback))
    lanes = [0.0] * args.jobs  # longest first onto the least loaded lane: the expected wall time
    for n in order:
        lanes[lanes.index(min(lanes))] += estimate[n] if estimate[n] is not None else fallback
    print(f"{len(order)} {'stale ' if args.stale else ''}studies, {args.jobs} at a time, longest first "
          f"(stored seconds; about {max(lanes) / 60:.0f} min if they run as long as they did):")
    for n in order:
        print(f"  {n:22s} {'not stored' if estimate[n] is None else f'{estimate[n]:.0f} s stored'}")
    if args.dry_run:
        return 0
    sys.stdout.flush()
    start, waiting, running, failed = time.perf_counter(), list(order), {}, []
    while waiting or running:
        while waiting and len(running) < args.jobs:
            name = waiting.pop(0)
            target = str(Path(name).resolve()) if name.endswith(".py") else name  # the child runs in REPO
            cmd = [sys.executable, str(Path(__file__).resolve()), target, "--quiet"]
            if args.results != studies.RESULTS:
                cmd += ["--results", str(args.results)]
            log = tempfile.TemporaryFile("w+")  # a file, not a pipe: a chatty study cannot fill it and block
            running[name] = (subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT, text=True),
                             log, time.perf_counter())
            print(f"{_clock(time.perf_counter() - start)} start {name}", flush=True)
        time.sleep(0.2)
        for name, (proc, log, t0) in list(running.items()):
            if proc.poll() is None:
                continue
            log.seek(0)
            out = log.read()
            log.close()
            del running[name]
            if proc.returncode:
                failed.append(name)
                print(f"{_clock(time.perf_counter() - start)} FAILED {name} (exit {proc.returncode}); "
                      f"its file is unchanged:\n{out[-3000:]}", flush=True)
            else:
                print(f"{_clock(time.perf_counter() - start)} done {name} in {time.perf_counter() - t0:.0f} s",
                      flush=True)
    print(f"{len(order) - len(failed)} of {len(order)} studies written in {_clock(time.perf_counter() - start)}"
          + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


def _clock(seconds):
    seconds = int(round(seconds))
    return f"{seconds // 3600}:{seconds % 3600 // 60:02d}:{seconds % 60:02d}"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("study", nargs="*", help="study names (see --list) or .py files")
    parser.add_argument("--reduced", action="store_true",
                        help="the reduced version (what the chapter runs live)")
    parser.add_argument("--list", action="store_true", help="list the studies and exit")
    parser.add_argument("--results", type=Path, default=studies.RESULTS,
                        help="folder of the result files (default: results/ of the repository)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    parser.add_argument("--stale", action="store_true",
                        help="only the studies (named, or all) whose stored file is missing or stale")
    parser.add_argument("--jobs", type=int, default=1, help="how many studies run at once (default 1)")
    parser.add_argument("--dry-run", action="store_true", help="with --stale or several studies: the plan only")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    if args.stale or len(args.study) > 1 or args.jobs > 1:
        return run_many(args)
    if args.list or not args.study:
        for name in studies.names():
            study = studies.load(name)
            n, r = len(study.specs()), len(study.specs(reduced=True))
            print(f"{name:20s} chapter {getattr(study, 'CHAPTER', '-')}, {n} runs ({r} reduced): "
                  f"{study.DESCRIPTION}\n{'':20s} {status(name, args.results)}")
        return 0 if args.list else 2
    study = studies.load(args.study[0])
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
