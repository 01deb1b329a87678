"""``make bench-peers``: our whole-body QP and TSID's on the same problems, side by side.

Each side runs in its own process (TSID in its own venv, ``--tsid-python``); both are
built and warmed up, then timed in interleaved blocks (the order alternating), so load
from elsewhere on the machine hits both alike. Prints, per problem, each side's QP size,
the median tick over blocks [us] with the block range, CPU time per tick, the ratio to
TSID, and the closed-loop CoM tracking over the ticks run (warm-up included) and peak
torque (the same problem gives the same motion). Our formulations (``--formulations``) and
Drake's solvers on our QP (``--drake-python``, ``drake_peer.py``) are sides of their own.
Results also go to ``--out`` as CSV (one row per block).

    python bench/peers/run.py --tsid-python .venv-peers/bin/python [--blocks 5] [--ticks 1000]
        [--formulations projected,reduced] [--drake-python .venv-drake/bin/python]
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from workbench.machine import describe

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent


class Peer:
    """One side's process, spoken to line by line (``worker.py``)."""

    def __init__(self, name: str, python: str, script: str, *args: str) -> None:
        env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1",
                   MKL_NUM_THREADS="1", PYTHONPATH="" if script == "tsid_peer.py" else str(ROOT))
        self.name = name
        self.proc = subprocess.Popen([python, str(HERE / script), *args],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
                                     env=env, cwd=HERE)

    def ask(self, line: str | None = None) -> dict:
        """Send ``line`` (if any) and read one JSON answer."""
        assert self.proc.stdin is not None and self.proc.stdout is not None
        if line is not None:
            self.proc.stdin.write(line + "\n")
            self.proc.stdin.flush()
        out = self.proc.stdout.readline()
        if not out:
            raise SystemExit(f"{self.name} exited (code {self.proc.wait()})")
        return json.loads(out)

    def close(self) -> None:
        """Ask the process to quit and wait for it."""
        if self.proc.poll() is None:
            assert self.proc.stdin is not None
            self.proc.stdin.write("quit\n")
            self.proc.stdin.close()
            self.proc.wait(timeout=30)


def main() -> None:
    """Parse the arguments, run the blocks, print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tsid-python", required=True, help="python of the TSID venv")
    ap.add_argument("--drake-python", help="python of the Drake venv (no Drake side "
                    "without; drake_peer.py runs in our python with its pydrake)")
    ap.add_argument("--drake-solvers", default="osqp,clarabel",
                    help="Drake's solvers, each a side (drake_peer.py)")
    ap.add_argument("--formulations", default="projected",
                    help="our WholeBodyQP formulations, each a side (projected, reduced, full)")
    ap.add_argument("--problems", default="talos,solo12")
    ap.add_argument("--blocks", type=int, default=5)
    ap.add_argument("--ticks", type=int, default=1000)
    ap.add_argument("--drake-ticks", type=int, default=100,
                    help="ticks per block of a Drake side (its ticks are 20-50x ours)")
    ap.add_argument("--out", default=str(ROOT / "results" / "bench_peers.csv"))
    args = ap.parse_args()
    rows = []
    drake_site = ""
    if args.drake_python:  # its pydrake, imported by our python (the QP is ours)
        drake_site, version = subprocess.check_output(
            [os.path.abspath(args.drake_python), "-c", "import os, pydrake, importlib.metadata "
             "as m; print(os.path.dirname(os.path.dirname(pydrake.__file__)), "
             "m.version('drake'))"], text=True).split()
        print(f"drake {version} ({drake_site})")
    print(describe(("daqp",)))
    print(f"one BLAS thread per side; {args.blocks} interleaved blocks of {args.ticks} ticks")
    table = ["| problem | implementation | variables / equalities / inequalities "
             "| tick median [us] (block range) | mean wall / CPU per tick [us] | vs TSID "
             "| CoM rms [mm] (over ticks) | max abs tau [N m] |",
             "|---|---|---|---:|---:|---:|---:|---:|"]
    for problem in args.problems.split(","):
        peers = [Peer(f"ours ({f})", sys.executable, "ours.py", problem, f)
                 for f in args.formulations.split(",")]
        peers.append(Peer("tsid", os.path.abspath(args.tsid_python), "tsid_peer.py", problem))
        if drake_site:
            peers += [Peer(f"drake ({s})", sys.executable, "drake_peer.py", problem, s,
                           drake_site) for s in args.drake_solvers.split(",")]
        try:
            sizes = {p.name: p.ask()["ready"] for p in peers}
            times: dict[str, list[dict]] = {p.name: [] for p in peers}
            for b in range(args.blocks):
                for p in peers[b % len(peers):] + peers[: b % len(peers)]:  # rotating order
                    n = args.drake_ticks if p.name.startswith("drake") else args.ticks
                    r = p.ask(f"run {n}")
                    times[p.name].append(r)
                    rows.append({"problem": problem, "side": p.name, "block": b, **r})
            stats = {p.name: p.ask("stats") for p in peers}
        finally:
            for p in peers:
                p.close()
        med = {k: statistics.median(r["median_us"] for r in v) for k, v in times.items()}
        for name in times:
            s, t = sizes[name], times[name]
            lo, hi = min(r["median_us"] for r in t), max(r["median_us"] for r in t)
            cpu = statistics.median(r["cpu_us"] for r in t)
            mean = statistics.median(r["mean_us"] for r in t)
            table.append(
                f"| {problem} | {name} | {s['variables']} / {s['equalities']} / "
                f"{s['inequalities']} | {med[name]:.0f} ({lo:.0f}-{hi:.0f}) | "
                f"{mean:.0f} / {cpu:.0f} | "
                f"{med[name] / med['tsid']:.2f} | {stats[name]['com_rms_mm']:.3f} "
                f"({stats[name]['ticks']}) | "
                f"{stats[name]['tau_abs_max']:.2f} |"
            )
    print("\n".join(table))
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    print(f"blocks written to {out}")


if __name__ == "__main__":
    main()
