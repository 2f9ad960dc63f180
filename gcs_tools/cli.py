"""rov-gcs: a command-line ground station for an ArduSub-compatible vehicle (and for scripts).

    rov-gcs [--connect URL] [--json] [--timeout S] COMMAND ...

Each run connects (default udpin:127.0.0.1:14550, where `rov-vehicle` sends), waits for the vehicle's
heartbeat, beats itself while it runs, does one command and exits: 0 on success, else a one-line reason on
stderr and 1 refused by the vehicle, 2 bad input or file, 3 no vehicle, 4 timed out. --json prints the
result as one JSON object. Angles on the command line are degrees; positions metres NED from home.

Between two runs nobody beats: at --speedup 10 ArduSub's 5 s FS_GCS_TIMEOUT is 0.5 s of wall time, so a
script of separate commands raises it first (`rov-gcs param set FS_GCS_TIMEOUT 60`), or uses the Python
API (gcs_tools.client.Vehicle), which keeps one connection.
"""
from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time

from gcs_tools import client as gcs
from gcs_tools import conventions
from gcs_tools import waypoints
from gcs_tools.paramfile import ParamFileError
from gcs_tools.view import options as view_options
from gcs_tools.waypoints import WaypointFileError


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"expected a number > 0, got {text!r}")
    return v


def _finite(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = conventions.Parser(prog="rov-gcs", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", default=gcs.DEFAULT_URL, metavar="URL", help=f"MAVLink link (default {gcs.DEFAULT_URL})")
    p.add_argument("--json", action="store_true", help="print results as JSON")
    p.add_argument("--timeout", type=_positive, default=10.0, metavar="S",
                   help="seconds to wait for the vehicle and each answer (default 10)")
    p.add_argument("--heartbeat-hz", type=_positive, default=None, metavar="HZ",
                   help="our heartbeat rate, wall Hz (default: 2 Hz of the vehicle's clock, so faster at a speedup)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key (32 bytes, 64 hex chars or a passphrase)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("status", help="the vehicle's state (once, or --watch until interrupted)")
    s.add_argument("--watch", action="store_true")
    s.add_argument("--interval", type=_positive, default=1.0, metavar="S")
    for name in ("arm", "disarm"):
        sub.add_parser(name, help=f"{name} the motors").add_argument("--force", action="store_true")
    sub.add_parser("mode", help="change flight mode").add_argument("name", help=", ".join(gcs.MODES))
    sub.add_parser("depth", help="depth target [m] (GUIDED, or ALT_HOLD)").add_argument("depth", type=_finite)
    s = sub.add_parser("goto", help="GUIDED position target N E D [m]")
    for axis in ("north", "east", "down"):
        s.add_argument(axis, type=_finite)
    s.add_argument("--yaw", type=_finite, metavar="DEG")
    s = sub.add_parser("attitude", help="GUIDED attitude target [deg], streamed for --duration vehicle seconds")
    for axis in ("roll", "pitch", "yaw"):
        s.add_argument(axis, type=_finite)
    s.add_argument("--thrust", type=_finite, default=0.5, help="0..1, 0.5 holds depth")
    s.add_argument("--duration", type=_positive, default=3.0, metavar="S")
    s = sub.add_parser("helix", help="fly a NAV_LOITER_TURNS helix (default: the paper's eq. 16 geometry)")
    s.add_argument("--centre", type=_finite, nargs=2, metavar=("N", "E"), help="default: one radius south")
    s.add_argument("--radius", type=_positive, default=gcs.PAPER_RADIUS_M)
    s.add_argument("--depth-per-turn", type=_finite, default=gcs.PAPER_DEPTH_PER_TURN_M, metavar="M")
    s.add_argument("--turns", type=_positive, default=1.0)
    s.add_argument("--speed", type=_positive, default=gcs.HOLDABLE_SPEED_M_S, metavar="M/S")
    s.add_argument("--ccw", action="store_true", help="counter-clockwise seen from above")
    s.add_argument("--no-start", action="store_true", help="upload only")

    s = sub.add_parser("mission", help="mission upload|download FILE (QGC WPL 110), start, clear")
    s.add_argument("action", choices=("upload", "download", "start", "clear"))
    s.add_argument("file", nargs="?")
    s = sub.add_parser("param", help="param get NAME | set NAME VALUE | show [PATTERN] | save|load|diff FILE")
    s.add_argument("action", choices=("get", "set", "show", "save", "load", "diff"))
    s.add_argument("args", nargs="*")
    s = sub.add_parser("wait", help="wait depth D | position N E D | mode NAME | armed | disarmed | ready | "
                                    "mission-complete")
    s.add_argument("condition", choices=("depth", "position", "mode", "armed", "disarmed", "ready", "mission-complete"))
    s.add_argument("args", nargs="*")
    s.add_argument("--tol", type=_positive, default=None, metavar="M", help="depth 0.1 m, position 0.5 m")
    s.add_argument("--timeout", type=_positive, default=60.0, dest="wait_timeout", metavar="S")

    s = sub.add_parser("record", help="record Zenoh telemetry to OUT (MCAP; .npz by its suffix), optionally MAVLink to --tlog")
    s.add_argument("out", nargs="?", help="FILE.mcap (the default format) or FILE.npz")
    s.add_argument("--mcap", metavar="FILE", help="the MCAP file (instead of OUT)")
    s.add_argument("--duration", type=_positive, default=None, metavar="S", help="wall seconds (default: until interrupted)")
    s.add_argument("--sysid", type=int, default=1)
    s.add_argument("--zenoh", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    s.add_argument("--tlog", metavar="FILE", help="also log the MAVLink stream heard on --connect (passively)")
    s = sub.add_parser("convert", help="a MAVLink telemetry log (.tlog) to MCAP (Foxglove, PlotJuggler, Rerun)")
    s.add_argument("tlog")
    s.add_argument("--mcap", required=True, metavar="OUT")
    view_options.add_parser(sub)
    s = sub.add_parser("plot", help="PNG figures and tracking figures from a recording")
    s.add_argument("recording")
    s.add_argument("--out", required=True, metavar="DIR")
    s.add_argument("--no-progress", action="store_true")
    s.add_argument("--all-modes", action="store_true", help="tracking over every mode, not only AUTO")
    conventions.finish(p, "rov-gcs")
    return p


def _need(args, n: int, usage: str) -> list[str]:
    if len(args.args) != n:
        raise gcs.BadInput(f"usage: {usage}")
    return args.args


def _numbers(values: list[str]) -> list[float]:
    try:
        out = [float(v) for v in values]
    except ValueError:
        raise gcs.BadInput(f"expected numbers, got {' '.join(values)}") from None
    if not all(math.isfinite(v) for v in out):
        raise gcs.BadInput(f"expected finite numbers, got {' '.join(values)}")
    return out


def run_param(v: gcs.Vehicle, args) -> dict:
    a = args.action
    if a == "get":
        (name,) = _need(args, 1, "param get NAME")
        return {"name": name.upper(), "value": v.param_get(name)}
    if a == "set":
        name, value = _need(args, 2, "param set NAME VALUE")
        return v.param_set(name, _numbers([value])[0])
    if a == "show":
        if len(args.args) > 1:
            raise gcs.BadInput("usage: param show [PATTERN]")
        return {"params": v.param_show(args.args[0] if args.args else "*")}
    (path,) = _need(args, 1, f"param {a} FILE")
    return {"save": v.param_save, "load": v.param_load, "diff": v.param_diff}[a](path)


def run_mission(v: gcs.Vehicle, args) -> dict:
    if args.action in ("upload", "download") and not args.file:
        raise gcs.BadInput(f"usage: mission {args.action} FILE")
    if args.action == "upload":
        return dict(v.mission_upload(waypoints.read(args.file)), file=args.file)
    if args.action == "download":
        items = v.mission_download()
        waypoints.write(args.file, items)
        return {"command": "mission download", "file": args.file, "items": len(items)}
    return v.mission_start() if args.action == "start" else v.mission_clear()


def run_wait(v: gcs.Vehicle, args) -> dict:
    c, t = args.condition, args.wait_timeout
    if c == "depth":
        (d,) = _numbers(_need(args, 1, "wait depth D [--tol M]"))
        return v.wait_depth(d, args.tol or 0.1, t)
    if c == "position":
        n, e, d = _numbers(_need(args, 3, "wait position N E D [--tol M]"))
        return v.wait_position(n, e, d, args.tol or 0.5, t)
    if c == "mode":
        (name,) = _need(args, 1, "wait mode NAME")
        return v.wait_mode(name, t)
    _need(args, 0, f"wait {c}")
    if c == "mission-complete":
        return v.wait_mission_complete(t)
    if c == "ready":
        return v.wait_ready(t)
    return v.wait_armed(c == "armed", t)


def run_vehicle_command(v: gcs.Vehicle, args) -> dict:
    c = args.command
    if c == "arm":
        return v.arm(args.force)
    if c == "disarm":
        return v.disarm(args.force)
    if c == "mode":
        return v.set_mode(args.name)
    if c == "depth":
        return v.set_depth(args.depth)
    if c == "goto":
        return v.goto(args.north, args.east, args.down, None if args.yaw is None else math.radians(args.yaw))
    if c == "attitude":
        r = v.attitude(*(math.radians(a) for a in (args.roll, args.pitch, args.yaw)), thrust=args.thrust,
                       duration=args.duration)
        return dict(r, target_deg=[math.degrees(a) for a in r.pop("target")],
                    reached_deg=[round(math.degrees(a), 2) for a in r.pop("reached")])
    if c == "helix":
        return v.helix(tuple(args.centre) if args.centre else None, args.radius, args.depth_per_turn, args.turns,
                       args.speed, clockwise=not args.ccw, start=not args.no_start)
    if c == "mission":
        return run_mission(v, args)
    if c == "param":
        return run_param(v, args)
    if c == "wait":
        return run_wait(v, args)
    raise gcs.BadInput(f"unknown command {c}")


def _text(result: dict) -> str:
    if "params" in result:
        return "\n".join(f"{n:<16} {val:g}" for n, val in result["params"].items())
    if "changed" in result and "missing" in result:
        lines = [f"{n:<16} file {a:g}  vehicle {b:g}" for n, a, b in result["changed"]]
        lines += [f"{n:<16} not on the vehicle" for n in result["missing"]]
        return "\n".join(lines) if lines else "no differences"
    return "  ".join(f"{k}={_short(val)}" for k, val in result.items())


def _short(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        return ",".join(_short(x) for x in v)
    return str(v)


def _emit(args, result: dict) -> None:
    print(json.dumps(result) if args.json else _text(result), flush=True)


def _record(args) -> dict:
    from gcs_tools import record
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())

    started = []

    def tick(frames, elapsed):
        if not started:          # one line once subscribed, for people and for scripts waiting on it
            started.append(True)
            print(f"rov-gcs record: recording to {args.out or args.mcap} (SIGINT or Ctrl-C stops)", file=sys.stderr,
                  flush=True)
        if not args.json and sys.stderr.isatty():
            sys.stderr.write(f"\rrecording: {frames} frames in {elapsed:.0f} s")
    if (args.out is None) == (args.mcap is None):
        raise gcs.BadInput("usage: record OUT | record --mcap FILE")
    if args.mcap is not None and args.mcap.endswith(".npz"):
        raise gcs.BadInput(f"--mcap {args.mcap}: an MCAP file does not end in .npz")
    return record.record(args.out or args.mcap, args.duration, args.sysid, args.zenoh, tlog=args.tlog,
                         mavlink_url=args.connect, stop=stop, on_tick=tick)


def _plot(args) -> dict:
    from gcs_tools import plot, record
    result = plot.plot_all(record.load(args.recording), args.out, progress=not args.no_progress,
                           all_modes=args.all_modes)
    if not args.json:
        t = result["tracking"]
        print(f"tracking ({t['source']}, {t['modes']} modes, {t['samples']} samples, {t['duration_s']:.0f} s): RMS x {t['rms_x_m']:.3f} m, "
              f"y {t['rms_y_m']:.3f} m, z {t['rms_z_m']:.3f} m, 3-D {t['rms_3d_m']:.3f} m")
    return result


def _watch(v: gcs.Vehicle, args) -> None:
    try:
        while True:
            _emit(args, v.status())
            time.sleep(args.interval)
    except KeyboardInterrupt:
        pass


def main(argv: list[str] | None = None) -> int:
    conventions.Parser.json_errors = conventions.json_requested(argv)
    args = build_parser().parse_args(argv)
    try:
        if args.command == "record":
            _emit(args, _record(args))
            return 0
        if args.command == "convert":
            from gcs_tools.mcapfile import tlog
            _emit(args, tlog.convert(args.tlog, args.mcap))
            return 0
        if args.command == "view":
            from gcs_tools.view import cli as view_cli
            _emit(args, view_cli.run(args))
            return 0
        if args.command == "plot":
            result = _plot(args)
            if args.json:
                _emit(args, result)
            return 0
        with gcs.Vehicle(args.connect, timeout=args.timeout, heartbeat_hz=args.heartbeat_hz,
                         signing_key=args.signing_key) as v:
            if args.command == "status":
                if args.watch:
                    _watch(v, args)
                else:
                    time.sleep(0.3)          # let one round of telemetry arrive
                    _emit(args, v.status())
                return 0
            _emit(args, run_vehicle_command(v, args))
        return 0
    except gcs.GcsError as e:
        conventions.emit_error(f"rov-gcs: {e}", e.exit_code, args.json)
        return e.exit_code
    except ConnectionError as e:                       # zenoh could not reach the vehicle's endpoint
        conventions.emit_error(f"rov-gcs: {e}", 3, args.json)
        return 3
    except (WaypointFileError, ParamFileError) as e:
        conventions.emit_error(f"rov-gcs: {e}", 2, args.json)
        return 2
    except (ValueError, KeyError, OSError) as e:      # bad recordings, unwritable files, zenoh refusals
        conventions.emit_error(f"rov-gcs: {e}", 2, args.json)
        return 2


if __name__ == "__main__":
    sys.exit(main())
