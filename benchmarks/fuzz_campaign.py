"""Fuzz campaign for the engine: the hard input families of ``tests/fuzz_families.py``
(points a few ulps from segments' ends and interiors, near-collinear overlaps,
near-concurrent stars, epsilon grids, rotated grids, close parallel lines, random small
PSLGs, near-duplicates), each also rotated, moved to UTM coordinates and scaled by 1e-3
and 1e3, through every method, each call in a worker process with a time limit.

Every result is checked by ``tin_refine.validate`` and by the independent exact checker
(``tests/exact.py``); a failure is written to ``benchmarks/_work/fuzz_failures/`` as a JSON
case (exact hex floats) to become a regression file. Prints a table of outcomes per family
and method and writes it to ``benchmarks/results/fuzz_campaign.{md,json}``.

    python benchmarks/fuzz_campaign.py --seconds 600          # a bounded campaign
    python benchmarks/fuzz_campaign.py --seeds 200 --methods etcm
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import fuzz_families

OUTCOMES = ("valid", "invalid", "budget", "conformity", "hang", "crash", "input_error")


def _worker(conn: Any) -> None:
    import exact

    import tin_refine as tr

    not_conforming = getattr(tr, "ConformityError", ())  # absent before issue 13
    while True:
        try:
            family, seed, n, how, method = conn.recv()
        except EOFError:
            return
        points, segments = fuzz_families.make(family, seed, n, how)
        t0 = time.perf_counter()
        try:
            tin = tr.conforming_delaunay(points, segments, method=method)
        except tr.SteinerBudgetError as exc:
            conn.send(("budget", str(exc), time.perf_counter() - t0, 0))
            continue
        except not_conforming as exc:
            conn.send(("conformity", str(exc), time.perf_counter() - t0, 0))
            continue
        except ValueError as exc:
            conn.send(("input_error", str(exc), time.perf_counter() - t0, 0))
            continue
        except BaseException as exc:  # noqa: BLE001 - a panic is a crash of the engine
            conn.send(("crash", f"{type(exc).__name__}: {exc}", time.perf_counter() - t0, 0))
            continue
        seconds = time.perf_counter() - t0
        report = tr.validate(tin, points, segments)
        if not report.is_valid:
            conn.send(("invalid", "validate: " + "; ".join(report.problems[:2]), seconds, 0))
            continue
        checked = exact.check_tin(tin, points, segments)
        if not checked.ok:
            conn.send(("invalid", "exact: " + checked.summary(2), seconds, 0))
            continue
        conn.send(("valid", "", seconds, tin.n_steiner))


class Pool:
    """Worker processes fed one job at a time; a worker past the time limit is killed
    (that job is a hang) and replaced."""

    def __init__(self, size: int, limit: float) -> None:
        self.limit = limit
        self.ctx = mp.get_context("spawn")
        self.slots: list[list[Any]] = [self._spawn() for _ in range(size)]

    def _spawn(self) -> list[Any]:
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker, args=(child,), daemon=True)
        proc.start()
        child.close()
        return [proc, parent, None, 0.0]  # process, pipe, job, started

    def run(self, jobs: list[tuple[Any, ...]], deadline: float) -> list[tuple[Any, ...]]:
        todo = list(reversed(jobs))
        done: list[tuple[Any, ...]] = []
        while todo or any(slot[2] is not None for slot in self.slots):
            for k, slot in enumerate(self.slots):
                proc, conn, job, started = slot
                if job is None:
                    if todo and time.monotonic() < deadline:
                        slot[2], slot[3] = todo.pop(), time.monotonic()
                        conn.send(slot[2])
                    continue
                if conn.poll(0.01):
                    try:
                        done.append((job, *conn.recv()))
                    except EOFError:
                        done.append((job, "crash", "worker died", 0.0, 0))
                        self.slots[k] = self._spawn()
                        continue
                    slot[2] = None
                elif not proc.is_alive():
                    done.append((job, "crash", f"exit code {proc.exitcode}", 0.0, 0))
                    self.slots[k] = self._spawn()
                elif time.monotonic() - started > self.limit:
                    proc.kill()
                    proc.join()
                    done.append((job, "hang", f"no answer in {self.limit:.0f} s", self.limit, 0))
                    self.slots[k] = self._spawn()
            if todo and time.monotonic() >= deadline:
                todo.clear()  # past the deadline: finish the calls running, start no more
        for proc, conn, _, _ in self.slots:
            conn.close()
            proc.kill()
        return done


def save_failure(directory: Path, job: tuple[Any, ...], outcome: str, detail: str) -> None:
    family, seed, n, how, method = job
    points, segments = fuzz_families.make(family, seed, n, how)
    case = {
        "name": f"{family}-{seed}-{how}-{method}",
        "found_by": "benchmarks/fuzz_campaign.py",
        "outcome": outcome,
        "detail": detail,
        "method": method,
        "points": [[x.hex() for x in p] for p in points.tolist()],
        "segments": segments.tolist(),
    }
    directory.mkdir(parents=True, exist_ok=True)
    (directory / f"{case['name']}.json").write_text(json.dumps(case, indent=1))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=40, help="seeds per family and transform")
    ap.add_argument("--points", type=int, nargs="+", default=[8, 40, 400])
    ap.add_argument("--methods", default="etcm,sapidis,bisect")
    ap.add_argument("--families", default=",".join(fuzz_families.FAMILIES))
    ap.add_argument("--seconds", type=float, default=1800.0, help="stop starting jobs after this")
    ap.add_argument("--limit", type=float, default=30.0, help="seconds before a call is a hang")
    ap.add_argument("--workers", type=int, default=max(1, (os.cpu_count() or 2)))
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results")
    ap.add_argument("--failures", type=Path, default=ROOT / "benchmarks" / "_work" / "fuzz_failures")
    args = ap.parse_args()
    methods = args.methods.split(",")
    jobs = [
        (family, seed, n, how, method)
        for seed in range(args.seeds)
        for family in args.families.split(",")
        for n in args.points
        for how in fuzz_families.TRANSFORMS
        for method in methods
    ]
    t0 = time.monotonic()
    done = Pool(args.workers, args.limit).run(jobs, t0 + args.seconds)
    table: dict[tuple[str, str], Counter[str]] = defaultdict(Counter)
    worst: dict[str, float] = defaultdict(float)
    for job, outcome, detail, seconds, _steiner in done:
        family, _, _, _, method = job
        table[family, method][outcome] += 1
        worst[method] = max(worst[method], seconds)
        if outcome not in ("valid", "input_error"):
            save_failure(args.failures, job, outcome, detail)
            print(f"{outcome:11s} {job} {detail[:160]}", flush=True)
    lines = [
        "# Fuzz campaign",
        "",
        (
            f"`python benchmarks/fuzz_campaign.py --seeds {args.seeds} --points "
            f"{' '.join(map(str, args.points))} --methods {args.methods}` — {len(done)} calls "
            f"of {len(jobs)} in {time.monotonic() - t0:.0f} s; each input also rotated, at "
            "UTM magnitude and scaled by 1e-3 and 1e3; a call is a hang after "
            f"{args.limit:.0f} s. Every valid result passed `tin_refine.validate` and the "
            "independent exact checker (`tests/exact.py`)."
        ),
        "",
        "| family | method | " + " | ".join(OUTCOMES) + " |",
        "|---|---|" + "---:|" * len(OUTCOMES),
    ]
    for (family, method), counts in sorted(table.items()):
        lines.append(
            f"| {family} | {method} | " + " | ".join(str(counts[o]) for o in OUTCOMES) + " |"
        )
    totals = Counter()
    for counts in table.values():
        totals.update(counts)
    lines.append("| **all** | | " + " | ".join(f"**{totals[o]}**" for o in OUTCOMES) + " |")
    lines += ["", "Slowest call per method: " + ", ".join(f"{m} {s:.2f} s" for m, s in worst.items())]
    text = "\n".join(lines) + "\n"
    print(text)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fuzz_campaign.md").write_text(text)
    (args.out / "fuzz_campaign.json").write_text(
        json.dumps(
            {
                "args": {k: str(v) for k, v in vars(args).items()},
                "table": {f"{f}/{m}": dict(c) for (f, m), c in table.items()},
            },
            indent=1,
        )
    )
    bad = sum(totals[o] for o in ("invalid", "hang", "crash"))
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
