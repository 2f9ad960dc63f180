"""`rov-lab`: linearise, tune and reproduce the paper's experiments (docs/lab.md).

    rov-lab linearize [--vehicle V] [--depth M]
    rov-lab tune      [--rise S --settle S --steady PCT --overshoot PCT --margin F --parm FILE]
    rov-lab step      [--feedback ekf|truth --noise-m M --noise-deg DEG]
    rov-lab sweep     [--feedback ekf|truth --axes x y ... --band PCT --tail S]
    rov-lab helix     [--radius M --depth-per-rad M | --depth-per-turn M, --turns N --speed M/S --displacement M --current N,E,D]
    rov-lab step|helix --connect URL [--zenoh EP --sysid N --label NAME]   any MAVLink vehicle, scored on truth
    rov-lab step|helix --in-process [--seed N --current N,E,D]   the same flight on our vehicle in this process
    rov-lab compare   A.json B.json ... [--out DIR]
    rov-lab all       [--axes x y ... --turns N]   tune, then step, sweep and helix on the gains tune wrote
    rov-lab campaign  SPEC.toml [--workers N | --scheduler tcp://HOST:8786] [--resume]   (docs/campaigns.md)
    rov-lab campaign  replay RESULTS ROW
linearize, tune, step, sweep, helix and all: --json FILE, --out DIR (report.md + PNG), --workers N, --vehicle, --params FILE, --seed N,
--quiet; every report states the parameter set it flew (the --params file and its sha256, or the built-in defaults).
"""
from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

from gcs_tools import conventions
from gcs_tools.lab import helix, linearize, steps, sweep, tune
from gcs_tools.lab.metrics import DEFINITIONS
from gcs_tools.lab.report import DEFAULT_SEED, param_set, write_json
from gcs_tools.telemetry import DEFAULT_ENDPOINT


class _Vector3(argparse.Action):
    """N,E,D as rov-vehicle --current writes it; N E D (three words, this tool's older form) also accepted."""

    def __call__(self, parser, namespace, values, option_string=None):
        words = [w for v in values for w in v.split(",") if w]
        try:
            vector = tuple(float(w) for w in words)
        except ValueError:
            vector = ()
        if len(vector) != 3:
            parser.error(f"{option_string} must be three numbers N,E,D [m/s], got {' '.join(values)!r}")
        setattr(namespace, self.dest, vector)


def _common(p: argparse.ArgumentParser, name: str) -> None:
    p.add_argument("--vehicle", default="bluerov2_heavy", help="vehicle name in sim/vehicles/ or a TOML path")
    p.add_argument("--params", default=None, metavar="FILE",
                   help=".parm file loaded over the built-in SITL defaults (default: none, the built-in defaults)")
    p.add_argument("--json", default=None, help="write the figures as JSON to this file")
    p.add_argument("--out", default=f"lab_reports/{name}", help="folder for report.md and the PNG plots")
    p.add_argument("--workers", type=int, default=1, help="processes for independent runs")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of plant, sensors and noise")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _recordings(p: argparse.ArgumentParser) -> None:
    p.add_argument("--mcap", default=None, metavar="FILE",
                   help="also write every run's trajectory (true pose and reference) as MCAP (docs/view.md)")
    p.add_argument("--rrd", default=None, metavar="FILE", help="... and as a Rerun recording")


def _connect(p: argparse.ArgumentParser) -> None:
    p.add_argument("--connect", default=None, metavar="URL",
                   help="fly a MAVLink vehicle instead (ours or ArduSub on our plant; docs/ardupilot.md)")
    p.add_argument("--in-process", action="store_true",
                   help="fly the --connect experiment in this process on our SimulatedVehicle, with rov-vehicle's "
                        "world (--vehicle, --params, --seed, --current, --start-depth): the like-for-like "
                        "reference of a --connect run of our rov-vehicle (docs/ardupilot.md)")
    p.add_argument("--start-depth", type=float, default=0.0,
                   help="with --in-process: the start depth [m] (rov-vehicle --depth; default 0)")
    p.add_argument("--start-time", type=float, default=0.0, metavar="S",
                   help="with --in-process: idle until the vehicle's clock reads S [s] before flying, as the "
                        "vehicle of a --connect run did until its client began (its JSON's offsets.start_time_s; default 0)")
    p.add_argument("--dive-depth", type=float, default=5.0,
                   help="with --connect/--in-process: the depth [m] dived to and held before the experiment (default 5)")
    p.add_argument("--hold-s", type=float, default=15.0,
                   help="with --connect/--in-process: seconds of each hold before a step and the helix (default 15)")
    p.add_argument("--zenoh", default=DEFAULT_ENDPOINT, help="with --connect: the plant's Zenoh endpoint (truth)")
    p.add_argument("--sysid", type=int, default=1, help="with --connect: the plant's telemetry sysid")
    p.add_argument("--label", default=None, help="with --connect/--in-process: the run's name in reports")
    p.add_argument("--timeout", type=float, default=120.0, help="with --connect: wall seconds for each wait")


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="rov-lab", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("linearize", help="numerical Jacobian at hover, per-DOF models, controllability")
    _common(p, "linearize")
    p.add_argument("--depth", type=float, default=5.0, help="hover depth to linearise at [m]")
    p = sub.add_parser("tune", help="PID tuning on the linear model, verified on the nonlinear plant")
    _common(p, "tune")
    p.add_argument("--rise", type=float, default=None, help="rise-time target [s] (seed: 2)")
    p.add_argument("--settle", type=float, default=None, help="settling-time target [s] (seed: 5)")
    p.add_argument("--steady", type=float, default=None, help="steady-error target [%%] (seed: 5)")
    p.add_argument("--overshoot", type=float, default=None, help="overshoot target [%%] (seed: 30)")
    p.add_argument("--margin", type=float, default=0.5, help="fraction of the rise/settling targets to design for")
    p.add_argument("--parm", default=None, metavar="FILE",
                   help="output .parm (default OUT/tuned_<vehicle>.parm; the committed params/ file is never "
                        "overwritten unless named here)")
    p = sub.add_parser("step", help="Table 3, Fig. 8a and Fig. 8b")
    _common(p, "step")
    p.add_argument("--feedback", choices=("ekf", "truth"), default="ekf",
                   help="what the loops close on: the EKF's estimate or the true state")
    p.add_argument("--noise-m", type=float, default=0.05, help="feedback noise std on x, y, z [m] (Fig. 8b)")
    p.add_argument("--noise-deg", type=float, default=1.0, help="feedback noise std on the angles [deg] (Fig. 8b)")
    _recordings(p)
    _connect(p)
    p.add_argument("--steps", nargs="+", choices=("z", "yaw", "x"), default=None,
                   help="with --connect/--in-process: only these steps (default z yaw x)")
    p.add_argument("--step-s", type=float, default=30.0,
                   help="with --connect/--in-process: seconds recorded after each step (default 30)")
    p.add_argument("--current", nargs="+", action=_Vector3, default=None, metavar="N,E,D",
                   help="with --in-process: the water current [m/s NED] (rov-vehicle --current)")
    p = sub.add_parser("sweep", help="Table 4: settling error over many set points")
    _common(p, "sweep")
    p.add_argument("--feedback", choices=("ekf", "truth"), default="ekf",
                   help="what the loops close on: the EKF's estimate or the true state")
    p.add_argument("--axes", nargs="+", choices=steps.DOFS, default=None)
    p.add_argument("--band", type=conventions.positive, default=1.0,
                   help="a run stops once within +-band %% of its step ...")
    p.add_argument("--tail", type=conventions.positive, default=2.0, help="... for this many seconds")
    _recordings(p)
    sub.add_parser("campaign", help="many seeded runs from a spec file on Dask (rov-lab campaign -h)")
    p = sub.add_parser("helix", help="paper eq. 16 under current, Fig. 9-10")
    _common(p, "helix")
    p.add_argument("--radius", type=conventions.positive, default=10.0, metavar="M", help="helix radius [m]")
    depth = p.add_mutually_exclusive_group()
    depth.add_argument("--depth-per-rad", type=conventions.finite, default=0.2, metavar="M",
                       help="descent per radian [m] (paper eq. 16: 2)")
    depth.add_argument("--depth-per-turn", type=conventions.finite, default=None, metavar="M",
                       help="the same per turn [m], as rov-gcs helix (2 pi times the per-radian figure)")
    p.add_argument("--turns", type=conventions.positive, default=1.0, help="turns of the helix")
    p.add_argument("--speed", type=conventions.positive, default=0.5, metavar="M/S", help="path speed [m/s]")
    p.add_argument("--displacement", type=conventions.finite, default=10.0, metavar="M",
                   help="the current's equivalent displacement per axis over the helix [m] (docs/lab.md)")
    p.add_argument("--current", nargs="+", action=_Vector3, default=None, metavar="N,E,D",
                   help="current [m/s NED] (overrides), as rov-vehicle --current; 'N E D' also accepted")
    _recordings(p)
    _connect(p)
    p = sub.add_parser("compare", help="runs side by side: tables and overlaid plots (docs/ardupilot.md)")
    p.add_argument("runs", nargs="+", help="JSON files of rov-lab step/helix --connect runs")
    p.add_argument("--out", default="lab_reports/compare", help="folder for report.md and the PNG plots")
    p.add_argument("--quiet", action="store_true")
    p = sub.add_parser("all", help="tune, then step, sweep and helix flying the gains tune wrote, in one report")
    _common(p, "all")
    p.add_argument("--axes", nargs="+", choices=steps.DOFS, default=None, help="sweep only these axes")
    p.add_argument("--turns", type=conventions.positive, default=None, help="helix turns (default: helix's default)")
    conventions.finish(ap, "rov-lab")
    return ap


def _sub_args(command: str, out: Path, args, *extra: str) -> argparse.Namespace:
    """The arguments of `rov-lab command` with its own defaults, the shared options of `args`, --out out."""
    argv = [command, "--out", str(out), "--vehicle", str(args.vehicle), "--workers", str(args.workers),
            "--seed", str(args.seed), *extra] + (["--quiet"] if args.quiet else [])
    return parser().parse_args(argv)


def _merged_report(out: Path, title: str, parts: list[str]) -> Path:
    """One report.md from the parts' reports in out/<part>/: headings one level down, images re-pointed,
    the metric definitions stated once."""
    lines = [f"# {title}", "", DEFINITIONS, ""]
    for part in parts:
        for line in (out / part / "report.md").read_text().splitlines():
            if line == DEFINITIONS:
                continue
            if line.startswith("#"):
                line = "#" + line
            lines.append(re.sub(r"!\[(.*?)\]\((?!/)([^)]+)\)", rf"![\1]({part}/\2)", line))
    path = out / "report.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def run_all_commands(args) -> dict:
    """`rov-lab all`: tune (from --params or the defaults), then step, sweep and helix with --params set to
    the .parm tune wrote, so every figure in the one report comes from the same gains (same sha256)."""
    param_set(args.params)                 # a missing file: one line before anything runs
    out = Path(args.out)
    tuned = tune.run(_sub_args("tune", out / "tune", args, *(["--params", args.params] if args.params else [])))
    flown = ["--params", tuned["parm"]]
    data = {"params": tuned["params"], "tune": tuned,
            "step": steps.run(_sub_args("step", out / "step", args, *flown)),
            "sweep": sweep.run(_sub_args("sweep", out / "sweep", args, *flown,
                                         *(["--axes", *args.axes] if args.axes else []))),
            "helix": helix.run(_sub_args("helix", out / "helix", args, *flown,
                                         *(["--turns", str(args.turns)] if args.turns is not None else [])))}
    _merged_report(out, f"rov-lab all: tuned, then flown on {tuned['params']['label']}",
                   ["tune", "step", "sweep", "helix"])
    return data


COMMANDS = {"linearize": linearize.run, "tune": tune.run, "step": steps.run, "sweep": sweep.run, "helix": helix.run,
            "all": run_all_commands}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] == ["campaign"]:           # its own options (gcs_tools/lab/campaign/cli.py)
        from gcs_tools.lab.campaign.cli import main as campaign_main
        return campaign_main(argv[1:])
    args = parser().parse_args(argv)
    if getattr(args, "depth_per_turn", None) is not None:
        args.depth_per_rad = args.depth_per_turn / (2 * math.pi)
    if getattr(args, "connect", None) and getattr(args, "in_process", False):
        print(f"rov-lab {args.command}: --connect or --in-process, not both", file=sys.stderr)
        return 2
    if args.command == "compare" or getattr(args, "connect", None) or getattr(args, "in_process", False):
        return _remote(args)
    if args.workers < 1:
        print("rov-lab: --workers must be >= 1", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    try:
        data = COMMANDS[args.command](args)
    except (ValueError, FileNotFoundError, RuntimeError) as e:
        print(f"rov-lab {args.command}: {e}", file=sys.stderr)
        return 1
    if args.command in ("linearize", "tune", "all"):
        write_json(args.json, data)
    if args.command == "tune":
        print(f"rov-lab tune: gains written to {data['parm']}; {data['install']}")
    if not args.quiet:
        print(f"rov-lab {args.command}: report in {args.out}/report.md ({time.perf_counter() - t0:.1f} s)")
    return 0


def _remote(args) -> int:
    """compare, and step/helix --connect (gcs_tools/lab/connected.py, compare.py)."""
    from gcs_tools.client import GcsError
    from gcs_tools.lab import compare, connected
    try:
        if args.command == "compare":
            compare.run(args)
        else:
            connected.run(args, args.command)
    except (ValueError, OSError, TimeoutError, RuntimeError, GcsError) as e:
        print(f"rov-lab {args.command}: {e}", file=sys.stderr)
        return 1
    if not args.quiet:
        print(f"rov-lab {args.command}: report in {args.out}/report.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
