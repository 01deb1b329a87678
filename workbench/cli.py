"""The ``workbench`` command: list, run, bench, compare, sweep, report, demo.

Every subcommand is a thin layer over a Python function of the same name, so
what the CLI does a script can do too (see the README).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from workbench.errors import WorkbenchError

CONTROLLER_HELP = (
    "one of the scenario's controllers (workbench list scenarios), or a sims.Controller of "
    "your own as FILE.py:CLASS or module:CLASS (instantiated without arguments)"
)

def _list(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.table import Table

    console = Console() if sys.stdout.isatty() else Console(width=200)
    if args.what == "backends":
        from workbench.listing import backend_rows

        table = Table("backend", "version", "dense", "sparse", "warm start", "update", "note")
        for row in backend_rows():
            table.add_row(*row)
    elif args.what == "robots":
        import robots

        table = Table("robot", "DoF (nv)", "mass [kg]", "contact frames")
        for r in robots.catalogue_table():
            table.add_row(
                r["name"], str(r["dof"]), f"{r['mass']:.3f}", ", ".join(r["contact_frames"])
            )
    elif args.what == "options":
        import sims

        if args.scenario is None:
            print("workbench: error: list options needs a scenario: workbench list options "
                  f"SCENARIO ({', '.join(sims.names())})", file=sys.stderr)
            return 2
        table = Table("option", "type", "default", "unit", "meaning",
                      title=f"{args.scenario}: --set option=value")
        for o in sims.scenario_class(args.scenario).options():
            table.add_row(o.name, o.type, repr(o.default), o.unit, o.meaning)
    elif args.what == "scenarios":
        import sims

        table = Table("scenario", "controllers", "summary")
        for name in sims.names():
            cls = sims.scenario_class(name)
            table.add_row(name, ", ".join(getattr(cls, "controllers", ())), cls.summary)
    else:
        from workbench.testsets import TESTSETS

        table = Table("test set", "source")
        for name, fn in TESTSETS.items():
            table.add_row(name, (fn.__doc__ or "").strip().splitlines()[0])
    console.print(table)
    return 0


def _bench(args: argparse.Namespace) -> int:
    from workbench.bench import bench

    backends = args.backends.split(",") if args.backends else None
    if args.recorded is not None:
        from workbench.api import bench_recorded

        replayed = bench_recorded(args.recorded, backends=backends, settings=args.settings,
                                  out=args.out)
        print(replayed.markdown())
        print(f"results in {replayed.out}")
        return 0
    if args.testset is None:
        print("workbench: error: bench needs --testset NAME or --recorded DIR", file=sys.stderr)
        return 2
    report = bench(
        args.testset, path=args.path, backends=backends, settings=args.settings,
        out=Path(args.out), progress=True, time_limit=args.time_limit,
    )
    print(report.summary)
    print(f"results in {report.out}")
    return 0


def _options(args: argparse.Namespace) -> dict[str, Any]:
    """The ``--set key=value`` pairs typed against the scenario's options."""
    import sims
    from sims.options import parse_assignments

    cls = sims.scenario_class(args.scenario)
    try:
        options = parse_assignments(cls.Params, args.set)
    except WorkbenchError as e:
        raise WorkbenchError(
            f"{e} (scenario {args.scenario}; see workbench list options {args.scenario})"
        ) from None
    if args.perturb_pose is not None:
        options["perturb_pose"] = args.perturb_pose
    if args.timestep_scale is not None:
        options["timestep_scale"] = args.timestep_scale
    return options


def _pose(text: str) -> tuple[float, float]:
    """``DX,DYAW`` of ``--perturb-pose``."""
    try:
        dx, dyaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected DX,DYAW (metres, radians), e.g. 0.001,-0.001; got {text!r}"
        ) from None
    return dx, dyaw


def _run(args: argparse.Namespace) -> int:
    from workbench.api import run

    result = run(
        args.scenario, controller=args.controller, backend=args.backend, settings=args.settings,
        duration=args.duration, seed=args.seed, out=args.out, plot=args.plot,
        video=args.video or False, progress=not args.viewer, viewer=args.viewer,
        record=args.record, log_format=args.log_format, **_options(args),
    )
    print(f"{args.scenario}: {result.status}" + (f" ({result.reason})" if result.reason else ""))
    for k, v in result.metrics.items():
        print(f"  {k:32s} {v:.6g}" if isinstance(v, float) else f"  {k:32s} {v}")
    if result.out is not None:
        print(f"log, summary.json and plots in {result.out}")
    return 0 if result.status == "ok" else 1


def _compare(args: argparse.Namespace) -> int:
    from workbench.api import compare

    backends = args.backends.split(",")
    table = compare(
        args.scenario, backends=backends, controller=args.controller, settings=args.settings,
        duration=args.duration, seed=args.seed, out=args.out, plot=args.out is not None,
        executor=args.executor, address=args.address, workers=args.workers,
        video=args.video or False, log_format=args.log_format, **_options(args),
    )
    print(table.markdown())
    if args.out is not None:
        from workbench.api import report

        print(f"runs in {args.out}; report: {report(args.out)}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from workbench.api import sweep

    res = sweep(args.spec, out=args.out, executor=args.executor, address=args.address,
                workers=args.workers)
    print(f"{res.cells} cells: {res.ran} run, {res.skipped} already done, "
          f"{len(res.errors())} failed; results in {res.out / 'results.csv'}")
    for cell, reason in res.errors():
        print(f"  {cell}: {reason}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from workbench.api import report

    print(report(args.dir))
    return 0


def _demo(args: argparse.Namespace) -> int:
    from sims.skidsteer.report import skidsteer_report
    from workbench.api import report

    print(skidsteer_report(Path(args.out), backend=args.backend))
    print(f"logs, report.md and the Fig. 5-14 plots in {args.out}")
    print(f"HTML report (open it in a browser): {report(args.out)}")
    return 0


def _scenario_arguments(p: argparse.ArgumentParser) -> None:
    """``--set``, ``--video``, ``--log-format`` and the perturbations of ``run`` and ``compare``."""
    p.add_argument(
        "--set", action="append", default=[], metavar="KEY=VALUE",
        help="a scenario option, typed and checked (workbench list options SCENARIO); repeatable",
    )
    p.add_argument(
        "--video", nargs="?", const="mp4", default=None, choices=["mp4", "gif"],
        help="write a video of the run (default mp4: H.264 720p 30 fps; gif)",
    )
    p.add_argument("--log-format", default="parquet", choices=["parquet", "csv"])
    p.add_argument(
        "--perturb-pose", type=_pose, default=None, metavar="DX,DYAW",
        help="move the start along world x [m] and turn it about z [rad] (sims.Perturbation)",
    )
    p.add_argument(
        "--timestep-scale", type=float, default=None, metavar="S",
        help="the physics timestep times S, the controller's period kept (in [0.5, 2])",
    )


def parser() -> argparse.ArgumentParser:
    """The argument parser of the ``workbench`` command."""
    p = argparse.ArgumentParser(prog="workbench", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    ls = sub.add_parser("list", help="list backends, robots, scenarios or test sets")
    ls.add_argument("what", choices=["backends", "robots", "scenarios", "testsets", "options"])
    ls.add_argument("scenario", nargs="?", default=None, help="the scenario of list options")
    ls.set_defaults(func=_list)

    b = sub.add_parser("bench", help="run a QP test set through backends")
    b.add_argument("--testset", default=None, choices=["builtin", "maros-meszaros", "mpc"])
    b.add_argument(
        "--recorded",
        default=None,
        metavar="DIR",
        help="replay the recorded QP sequences in DIR, cold and warm",
    )
    b.add_argument("--path", default=None, help="folder of the test set's files")
    b.add_argument("--backends", default=None, help="comma-separated; default: all installed")
    b.add_argument("--settings", default="mid", choices=["low", "default", "mid", "high"])
    b.add_argument("--out", default="results/bench")
    b.add_argument(
        "--time-limit", type=float, default=10.0,
        help="per-solve cap [s] for backends that take one (osqp, scs, clarabel, highs)",
    )
    b.set_defaults(func=_bench)

    r = sub.add_parser("run", help="run a scenario in closed loop")
    r.add_argument("scenario")
    r.add_argument(
        "--controller", default=None, metavar="NAME|FILE.py:CLASS",
        help=CONTROLLER_HELP,
    )
    r.add_argument("--backend", default="daqp")
    r.add_argument("--settings", default="mid", choices=["low", "default", "mid", "high"])
    r.add_argument("--duration", type=float, default=None, help="simulated time [s]")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", default=None)
    r.add_argument("--plot", action="store_true")
    _scenario_arguments(r)
    r.add_argument("--viewer", action="store_true", help="show the run in MuJoCo's viewer")
    r.add_argument(
        "--record",
        default=None,
        metavar="DIR",
        help="save every QP the run solves in DIR (for bench --recorded)",
    )
    r.set_defaults(func=_run)

    c = sub.add_parser("compare", help="one seeded scenario on several backends, side by side")
    c.add_argument("scenario")
    c.add_argument("--backends", required=True, help="comma-separated backend names")
    c.add_argument(
        "--controller", default=None, metavar="NAME|FILE.py:CLASS",
        help=CONTROLLER_HELP,
    )
    c.add_argument("--settings", default="mid", choices=["low", "default", "mid", "high"])
    c.add_argument("--duration", type=float, default=None)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", default=None)
    c.add_argument(
        "--executor",
        default=None,
        choices=["local", "ray"],
        help="run the backends in parallel (default: one after the other)",
    )
    c.add_argument("--address", default=None, help="Ray cluster address (--executor ray)")
    c.add_argument("--workers", type=int, default=None, help="parallel runs")
    _scenario_arguments(c)
    c.set_defaults(func=_compare)

    s = sub.add_parser("sweep", help="a grid or random sample over scenario parameters")
    s.add_argument("spec", help="a .json or .toml sweep spec (see workbench.sweep)")
    s.add_argument("--executor", default="local", choices=["local", "ray"])
    s.add_argument("--address", default=None, help="Ray cluster address (--executor ray)")
    s.add_argument("--workers", type=int, default=None, help="parallel runs; default every core")
    s.add_argument("--out", default="results/sweep")
    s.set_defaults(func=_sweep)

    rp = sub.add_parser("report", help="HTML report of a run, comparison, sweep or replay folder")
    rp.add_argument("dir")
    rp.set_defaults(func=_report)

    d = sub.add_parser("demo", help="the main job: skid-steer Set 1 with C1, C2, C3")
    d.add_argument("--out", default="results/demo")
    d.add_argument("--backend", default="daqp")
    d.set_defaults(func=_demo)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; a WorkbenchError becomes a one-line message and exit status 2."""
    args = parser().parse_args(argv)
    if getattr(args, "duration", None) is not None and args.duration <= 0:
        print(
            f"workbench: error: --duration must be positive, got {args.duration}", file=sys.stderr
        )
        return 2
    try:
        return int(args.func(args))
    except WorkbenchError as e:
        print(f"workbench: error: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
