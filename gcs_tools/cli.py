"""rov-gcs: a command-line ground station for an ArduSub-compatible vehicle (and for scripts).

    rov-gcs [--connect URL] [--sysid N] [--json] [--timeout S] COMMAND ...

Each run connects (default udpin:127.0.0.1:14550, where `rov-vehicle` sends), waits for the vehicle's
heartbeat, beats itself while it runs, does one command and exits: 0 on success, else a one-line reason on
stderr and 1 refused by the vehicle, 2 bad input or file, 3 no vehicle (or the port is another program's),
4 timed out. --json prints the result as one JSON object. Angles on the command line are degrees; positions
metres NED from home; depth metres down. `rov-gcs COMMAND --help` gives each option's default and units.
On a lossy link idempotent commands (arm, disarm, mode, ...) and parameter sets are resent every second until
acknowledged, and the result says how many tries it took (`tries=N`); a reboot or a mission start is sent once
(a start whose ACK is lost counts as accepted once MISSION_CURRENT says ACTIVE, and says so).

Several vehicles on one port: --sysid chooses (a run that heard more than one says which it talked to);
two with the same sysid are found (two source addresses, or two sequence counters) and named in one line.
A UDP port has one listener: a port another program holds is refused (two listeners would split the
stream); give the vehicle a second link (`rov-vehicle --mavlink udpout:127.0.0.1:14550 --mavlink
udpout:127.0.0.1:14551`) for a recorder, which then beats (`rov-gcs --connect udpin:127.0.0.1:14551 record
run.mcap --tlog run.tlog`). Between two runs nothing beats, and an armed vehicle's GCS failsafe acts after
FS_GCS_TIMEOUT (5 s, wall time): `rov-gcs session` stays on the link as a ground station that beats (as
QGroundControl or MAVProxy left open), and every other run on that link goes through it.
`rov-gcs drive --keys` drives from the keyboard (in a terminal).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import signal
import sys
import threading
import time
from pathlib import Path

from gcs_tools import client as gcs
from gcs_tools import conventions
from gcs_tools import faults, paramfile, telemetry, waypoints
from gcs_tools.paramfile import ParamFileError
from gcs_tools.view import options as view_options
from gcs_tools.waypoints import WaypointFileError


_positive, _finite = conventions.positive, conventions.finite


def _identifier(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number 1..255, got {text!r}") from None
    if not 1 <= v <= 255:
        raise argparse.ArgumentTypeError(f"expected a whole number 1..255, got {text!r}")
    return v


def _stick(text: str) -> float:
    v = _finite(text)
    if not -1.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a stick position in -1..1, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = conventions.Parser(prog="rov-gcs", description=__doc__, formatter_class=conventions.RawDefaultsHelp)
    p.add_argument("--connect", default=gcs.DEFAULT_URL, metavar="URL", help="MAVLink link (pymavlink URL)")
    p.add_argument("--sysid", type=_identifier, default=None, metavar="N",
                   help="the vehicle to talk to, when several send to one port (default: the first heard)")
    p.add_argument("--target-component", type=_identifier, default=None, metavar="N",
                   help="its autopilot component (default: the first heard of that sysid, ArduPilot's 1)")
    p.add_argument("--json", action="store_true", help="print results as JSON")
    p.add_argument("--timeout", type=_positive, default=10.0, metavar="S",
                   help="wall seconds to wait for the vehicle and each answer")
    p.add_argument("--heartbeat-hz", type=_positive, default=None, metavar="HZ",
                   help="our heartbeat rate, wall Hz (default: 2 Hz of the vehicle's clock, so faster at a speedup)")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key (32 bytes, 64 hex chars or a passphrase)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=help)

    s = command("status", "the vehicle's state (once, or --watch until interrupted)")
    s.add_argument("--watch", action="store_true", help="print the state every --interval")
    s.add_argument("--interval", type=_positive, default=1.0, metavar="S", help="wall seconds between lines")
    for name in ("arm", "disarm"):
        command(name, f"{name} the motors").add_argument("--force", action="store_true",
                                                         help="skip the vehicle's checks (ArduPilot's magic 2989/21196)")
    command("mode", "change flight mode").add_argument("name", help=", ".join(gcs.MODES))
    command("depth", "depth target [m below the surface] (GUIDED, or ALT_HOLD)").add_argument(
        "depth", type=_finite, help="metres down, >= 0")
    s = command("goto", "GUIDED position target N E D [m NED from home]")
    for axis in ("north", "east", "down"):
        s.add_argument(axis, type=_finite, help=f"{axis} [m]")
    s.add_argument("--yaw", type=_finite, metavar="DEG", help="heading [deg clockwise from north] (default: kept)")
    s = command("attitude", "GUIDED attitude target [deg], streamed for --duration vehicle seconds")
    for axis in ("roll", "pitch", "yaw"):
        s.add_argument(axis, type=_finite, help=f"{axis} [deg]")
    s.add_argument("--thrust", type=_finite, default=0.5, help="0..1, 0.5 holds depth")
    s.add_argument("--duration", type=_positive, default=3.0, metavar="S", help="vehicle seconds")
    s = command("drive", "joystick-style driving (MANUAL_CONTROL) for --duration vehicle seconds, then sticks centred")
    s.add_argument("--forward", type=_stick, default=0.0, metavar="F", help="surge stick, -1..1 (+ ahead)")
    s.add_argument("--lateral", type=_stick, default=0.0, metavar="L", help="sway stick, -1..1 (+ starboard)")
    s.add_argument("--down", type=_stick, default=0.0, metavar="D", help="heave stick, -1..1 (+ descends)")
    s.add_argument("--yaw", type=_stick, default=0.0, metavar="R", help="yaw stick, -1..1 (+ clockwise)")
    s.add_argument("--duration", type=_positive, default=None, metavar="S", help="vehicle seconds (default: 3.0)")
    s.add_argument("--keys", action="store_true",
                   help="drive from the keyboard until q (a terminal's keys; the sticks latch, space centres them)")
    s.add_argument("--step", type=_stick, default=0.1, metavar="X", help="--keys: stick movement per key press")
    s = command("session", "stay on the link as a ground station that beats, and let the other rov-gcs runs on "
                           "it go through (so the GCS failsafe sees one ground station between them)")
    s.add_argument("--stop", action="store_true", help="stop the session holding --connect")
    s = command("helix", "fly a NAV_LOITER_TURNS helix (default: the paper's eq. 16 geometry)")
    s.add_argument("--centre", type=_finite, nargs=2, metavar=("N", "E"),
                   help="centre [m NED] (default: one radius south)")
    s.add_argument("--radius", type=_positive, default=gcs.PAPER_RADIUS_M, metavar="M", help="radius [m]")
    depth = s.add_mutually_exclusive_group()
    depth.add_argument("--depth-per-turn", type=_finite, default=None, metavar="M",
                       help=f"descent per turn [m, + down] (default: the paper's {gcs.PAPER_DEPTH_PER_TURN_M:.4g})")
    depth.add_argument("--depth-per-rad", type=_finite, default=None, metavar="M",
                       help="the same per radian [m/rad] (the paper's eq. 16 form: 2 m/rad), as rov-lab helix")
    s.add_argument("--turns", type=_positive, default=1.0, help="number of turns")
    s.add_argument("--speed", type=_positive, default=gcs.HOLDABLE_SPEED_M_S, metavar="M/S", help="path speed [m/s]")
    s.add_argument("--ccw", action="store_true", help="counter-clockwise seen from above")
    s.add_argument("--no-start", action="store_true", help="upload only")

    s = command("mission", "mission upload|download FILE (QGC WPL 110), start, clear")
    s.add_argument("action", choices=("upload", "download", "start", "clear"))
    s.add_argument("file", nargs="?", help="a .waypoints file (upload, download)")
    s = command("param", "param get NAME | set NAME VALUE | show [PATTERN] | save|load|diff FILE | reset")
    s.add_argument("action", choices=("get", "set", "show", "save", "load", "diff", "reset"))
    s.add_argument("args", nargs="*", help="NAME [VALUE], PATTERN or FILE (.parm, .param, .params)")
    s.add_argument("--reboot", action="store_true", help="reset: reboot the vehicle afterwards (ArduSub needs it)")
    s = command("fault", "inject a simulated fault (the vehicle's SIM_ parameters, as ArduPilot SITL): "
                         "fault thruster N --off | dvl dropout | position bias N E | depth ok | leak | clear | show")
    s.add_argument("kind", help=", ".join(faults.KINDS))
    s.add_argument("args", nargs="*", help="thruster: its number (1..); dvl, position, depth: dropout, ok, or bias "
                                           "and the values (dvl VX VY VZ [m/s], position N E [m], depth D [m])")
    s.add_argument("--off", action="store_true", help="thruster: dead (the default); leak: dry again")
    s.add_argument("--on", action="store_true", help="thruster: working again")
    s.add_argument("--scale", type=_finite, default=None, metavar="X",
                   help="thruster: its command times X in 0..1 (one factor for every failed thruster)")
    s = command("wait", "wait depth D | position N E D | mode NAME | armed | disarmed | ready | mission-complete")
    s.add_argument("condition", choices=("depth", "position", "mode", "armed", "disarmed", "ready", "mission-complete"))
    s.add_argument("args", nargs="*", help="D [m], N E D [m] or NAME")
    s.add_argument("--tol", type=_positive, default=None, metavar="M", help="tolerance [m] (default: depth 0.1, position 0.5)")
    s.add_argument("--timeout", type=_positive, default=60.0, dest="wait_timeout", metavar="S", help="wall seconds")

    s = command("record", "record Zenoh telemetry to OUT (MCAP; .npz by its suffix) and, with --tlog, the MAVLink "
                          "stream on --connect; with --tlog the recorder is a ground station: it beats, so the "
                          "vehicle's GCS failsafe holds off while it runs (unless --passive)")
    s.add_argument("out", nargs="?", help="FILE.mcap (the default format) or FILE.npz")
    s.add_argument("--mcap", metavar="FILE", help="the MCAP file (instead of OUT)")
    s.add_argument("--duration", type=_positive, default=None, metavar="S", help="wall seconds (default: until interrupted)")
    s.add_argument("--sysid", type=_identifier, default=None, dest="record_sysid", metavar="N",
                   help="the vehicle's sysid on zenoh (default: rov-gcs --sysid, else the one heard, else 1)")
    s.add_argument("--zenoh", default=telemetry.DEFAULT_ENDPOINT, metavar="ENDPOINT", help="the vehicle's zenoh endpoint")
    s.add_argument("--tlog", metavar="FILE", help="also log the MAVLink stream heard on --connect (a port of its own)")
    s.add_argument("--passive", action="store_true", help="with --tlog: listen only, send no heartbeat")
    s.add_argument("--stale", type=_positive, default=2.0, metavar="S",
                   help="say so when no telemetry came for this long (wall s), and again when it resumes")
    s = sub.add_parser("convert", help="a MAVLink telemetry log (.tlog) to MCAP (Foxglove, PlotJuggler, Rerun)")
    s.add_argument("tlog")
    s.add_argument("--mcap", required=True, metavar="OUT")
    view_options.add_parser(sub)
    s = command("plot", "PNG figures and tracking figures from a recording (MCAP or .npz) or a MAVLink log (.tlog)")
    s.add_argument("recording", help="an MCAP or .npz of rov-gcs record, or a .tlog")
    s.add_argument("--out", required=True, metavar="DIR", help="where the PNGs and tracking.json go")
    s.add_argument("--no-progress", action="store_true", help="no progress bar")
    s.add_argument("--all-modes", action="store_true",
                   help="tracking over every sample, not only the segment armed in AUTO (or GUIDED)")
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


def _param_request(args) -> tuple:
    """The checked operands of `param ACTION ...` (BadInput on a wrong count or a value that is no number)."""
    a = args.action
    if a == "get":
        return tuple(_need(args, 1, "param get NAME"))
    if a == "set":
        name, value = _need(args, 2, "param set NAME VALUE")
        return name, _numbers([value])[0]
    if a == "show":
        if len(args.args) > 1:
            raise gcs.BadInput("usage: param show [PATTERN]")
        return (args.args[0] if args.args else "*",)
    if a == "reset":
        return tuple(_need(args, 0, "param reset [--reboot]"))
    return tuple(_need(args, 1, f"param {a} FILE"))


def run_param(v: gcs.Vehicle, args) -> dict:
    a, operands = args.action, _param_request(args)
    if a == "get":
        return {"name": operands[0].upper(), "value": v.param_get(operands[0])}
    if a == "set":
        return v.param_set(*operands)
    if a == "show":
        return {"params": v.param_show(operands[0])}
    if a == "reset":
        return v.param_reset(reboot=args.reboot)
    return {"save": v.param_save, "load": v.param_load, "diff": v.param_diff}[a](operands[0])


def run_fault(v: gcs.Vehicle, args) -> dict:
    current = v.param_show("SIM_*")
    if not current:
        raise gcs.BadInput("the vehicle has no SIM_ fault parameters (only a simulated vehicle, rov-vehicle, has them)")
    if args.kind == "show":
        return {"params": current}
    try:
        wanted = faults.changes(args.kind, args.args, current, off=args.off, on=args.on, scale=args.scale)
    except faults.FaultUsage as e:
        raise gcs.BadInput(str(e)) from None
    for name, value in wanted.items():
        v.param_set(name, value)
    return {"command": f"fault {args.kind}", "set": wanted}


def run_mission(v: gcs.Vehicle, args) -> dict:
    if args.action == "upload":
        return dict(v.mission_upload(waypoints.read(args.file)), file=args.file)
    if args.action == "download":
        items = v.mission_download()
        waypoints.write(args.file, items)
        return {"command": "mission download", "file": args.file, "items": len(items)}
    return v.mission_start() if args.action == "start" else v.mission_clear()


def _wait_request(args) -> tuple:
    """The checked operands of `wait CONDITION ...`."""
    c = args.condition
    if c == "depth":
        return tuple(_numbers(_need(args, 1, "wait depth D [--tol M]")))
    if c == "position":
        return tuple(_numbers(_need(args, 3, "wait position N E D [--tol M]")))
    if c == "mode":
        return tuple(_need(args, 1, "wait mode NAME"))
    return tuple(_need(args, 0, f"wait {c}"))


def run_wait(v: gcs.Vehicle, args) -> dict:
    c, t, operands = args.condition, args.wait_timeout, _wait_request(args)
    if c == "depth":
        return v.wait_depth(*operands, args.tol or 0.1, t)
    if c == "position":
        return v.wait_position(*operands, args.tol or 0.5, t)
    if c == "mode":
        return v.wait_mode(*operands, t)
    if c == "mission-complete":
        return v.wait_mission_complete(t)
    if c == "ready":
        return v.wait_ready(t)
    return v.wait_armed(c == "armed", t)


def _check_offline(args) -> None:
    """What needs no vehicle is judged before connecting, so bad input is answered at once (exit 2) and not
    after a wait for a heartbeat: the link's form, operand counts and numbers, mode names, the files to read
    (whole: a parameter or mission file with a bad line is refused before anything is sent), and the folder
    of a file to write."""
    gcs.check_url(args.connect)
    c = args.command
    if c == "mode":
        gcs.mode_number(args.name)
    elif c == "wait":
        _wait_request(args)
        if args.condition == "mode":
            gcs.mode_number(args.args[0])
    elif c == "param":
        operands = _param_request(args)
        if args.action in ("load", "diff"):
            paramfile.read(operands[0])
        elif args.action == "save":
            _check_folder(operands[0])
    elif c == "mission" and args.action in ("upload", "download"):
        if not args.file:
            raise gcs.BadInput(f"usage: mission {args.action} FILE")
        if args.action == "upload":
            waypoints.read(args.file)
        else:
            _check_folder(args.file)
    _check_drive(args)


def _check_folder(path: str) -> None:
    folder = Path(path).parent
    if not folder.is_dir():
        raise gcs.BadInput(f"{path}: no folder {folder}")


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
        r = v.goto(args.north, args.east, args.down, None if args.yaw is None else math.radians(args.yaw))
        r.pop("yaw")
        return dict(r, yaw_deg=args.yaw)               # echo what was typed: degrees
    if c == "attitude":
        r = v.attitude(*(math.radians(a) for a in (args.roll, args.pitch, args.yaw)), thrust=args.thrust,
                       duration=args.duration)
        return dict(r, target_deg=[math.degrees(a) for a in r.pop("target")],
                    reached_deg=[round(math.degrees(a), 2) for a in r.pop("reached")])
    if c == "drive":
        if args.keys:
            from gcs_tools import keyboard_drive
            return keyboard_drive.drive(v, args.step)
        return v.drive(args.forward, args.lateral, args.down, args.yaw, 3.0 if args.duration is None else args.duration)
    if c == "helix":
        per_turn = (args.depth_per_turn if args.depth_per_rad is None else args.depth_per_rad * 2 * math.pi)
        return v.helix(tuple(args.centre) if args.centre else None, args.radius,
                       gcs.PAPER_DEPTH_PER_TURN_M if per_turn is None else per_turn, args.turns,
                       args.speed, clockwise=not args.ccw, start=not args.no_start)
    if c == "fault":
        return run_fault(v, args)
    if c == "mission":
        return run_mission(v, args)
    if c == "param":
        return run_param(v, args)
    if c == "wait":
        return run_wait(v, args)
    raise gcs.BadInput(f"unknown command {c}")


def _text(result: dict) -> str:
    if result.get("command") == "param load":
        lines = [f"{n:<16} {old:g} -> {new:g}" for n, old, new in result["changes"]]
        lines += [f"{n:<16} skipped: {why}" for n, why in result["skipped"]]
        lines.append(f"loaded {result['file']}: {len(result['changes'])} changed, {len(result['skipped'])} skipped, "
                     f"{result['unchanged']} already equal")
        return "\n".join(lines)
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

    started, heard = [], {"frames": 0, "at": 0.0, "silent": False}

    def tick(frames, elapsed):
        if not started:          # one line once subscribed, for people and for scripts waiting on it
            started.append(True)
            conventions.note(f"rov-gcs record: recording to {args.out or args.mcap} (SIGINT or Ctrl-C stops)")
        if frames != heard["frames"]:
            if heard["silent"]:
                conventions.note("rov-gcs record: telemetry resumed")
            heard.update(frames=frames, at=elapsed, silent=False)
        elif elapsed - heard["at"] >= args.stale and not heard["silent"]:     # as rov-gcs view says it
            heard["silent"] = True
            conventions.note(f"rov-gcs record: {'telemetry stopped' if frames else 'no telemetry'} for "
                             f"{elapsed - heard['at']:.1f} s (still recording)")
        if not args.json and sys.stderr.isatty():
            sys.stderr.write(f"\rrecording: {frames} frames in {elapsed:.0f} s")
    if (args.out is None) == (args.mcap is None):
        raise gcs.BadInput("usage: record OUT | record --mcap FILE")
    if args.mcap is not None and args.mcap.endswith(".npz"):
        raise gcs.BadInput(f"--mcap {args.mcap}: an MCAP file does not end in .npz")
    if args.tlog is None:
        conventions.note("rov-gcs: recording zenoh only: no MAVLink link, so this recorder sends no heartbeat "
                         "(--tlog FILE on a port of its own makes it a ground station that beats)")
    elif args.passive:
        conventions.note("rov-gcs: --passive: this recorder sends no heartbeat; the vehicle's GCS failsafe counts "
                         "only the other ground stations")
    return record.record(args.out or args.mcap, args.duration, args.record_sysid or args.sysid, args.zenoh, tlog=args.tlog,
                         mavlink_url=args.connect, stop=stop, on_tick=tick, beat=not args.passive,
                         timeout=args.timeout, target_component=args.target_component,
                         heartbeat_hz=args.heartbeat_hz, signing_key=args.signing_key)


def _print_tracking(t: dict) -> None:
    """One line of tracking figures, and one of the timeline, the same for a recording and a tlog."""
    print(f"tracking ({t['source']}; segment: {t['segment']}; {t['samples']} samples): error {t['error_sign']}, "
          f"RMS x {t['rms_x_m']:.3f} m, y {t['rms_y_m']:.3f} m, z {t['rms_z_m']:.3f} m, 3-D {t['rms_3d_m']:.3f} m")
    if t["timeline"]:
        print("timeline: " + "; ".join(f"{m['t']:.1f} s {m['text']}" for m in t["timeline"]))


def _plot(args) -> dict:
    from gcs_tools import plot, record
    if args.recording.lower().endswith(".tlog"):
        from gcs_tools import tlog
        result = tlog.plot_all(args.recording, args.out, sysid=args.sysid, all_modes=args.all_modes)
        if not args.json:
            print(f"vehicle {result['sysid']}: {', '.join(result['files'])}")
    else:
        result = plot.plot_all(record.load(args.recording), args.out, progress=not args.no_progress,
                               all_modes=args.all_modes)
    if result.get("no_tracking"):
        conventions.note(f"rov-gcs plot: no tracking figures: {result['no_tracking']}")
    elif not args.json:
        _print_tracking(result["tracking"])
    return result


def _without_rust_paths(text: str) -> str:
    """Zenoh's errors end in ' at /root/.cargo/.../file.rs:123.': where in zenoh, not what to do."""
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", text)


def _check_drive(args) -> None:
    """drive --keys: its options and the terminal are checked before connecting."""
    if args.command == "drive" and args.keys:
        from gcs_tools import keyboard_drive
        keyboard_drive.check_options([n for n in ("forward", "lateral", "down", "yaw") if getattr(args, n)],
                                     args.duration, args.step)


def _session(args) -> dict:
    from gcs_tools import session
    if args.stop:
        return session.stop_session(args.connect)
    return session.serve(args.connect, args.heartbeat_hz, args.signing_key)


def _say_whom(v: gcs.Vehicle) -> None:
    """When several vehicles were heard on the link: which one this run talked to, on stderr."""
    others = v.others()
    if others:
        heard = ", ".join(f"sysid {s}" + (f" component {c}" if c != 1 else "") for s, c in others)
        conventions.note(f"rov-gcs: talked to sysid {v.target_system} component {v.target_component}; also heard "
                         f"{heard} on {v.url} (--sysid N chooses)")


def _hint_armed(v: gcs.Vehicle, args) -> None:
    """After `arm` (or driving that ends armed) without a session: between runs nothing of ours beats."""
    ends_armed = args.command == "arm" or (args.command == "drive" and args.keys and v.armed)
    if ends_armed and v.session is None:
        conventions.note("rov-gcs: armed; no rov-gcs session holds this link, so between runs only another ground "
                         "station (QGC, a beating recorder) keeps the GCS failsafe (FS_GCS_TIMEOUT) from acting: "
                         "`rov-gcs session` keeps one on it")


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
        if args.command == "session":
            _emit(args, _session(args))
            return 0
        _check_offline(args)
        with gcs.Vehicle(args.connect, timeout=args.timeout, heartbeat_hz=args.heartbeat_hz,
                         signing_key=args.signing_key, sysid=args.sysid, target_component=args.target_component) as v:
            try:
                if args.command == "status":
                    if args.watch:
                        _watch(v, args)
                    else:
                        time.sleep(0.3)          # let one round of telemetry arrive
                        _emit(args, v.status())
                else:
                    _emit(args, run_vehicle_command(v, args))
                    _hint_armed(v, args)
            finally:
                _say_whom(v)
            if v.two_senders:                    # found after the command: what it did reached either vehicle
                raise gcs.NoVehicle(v.two_senders)
        return 0
    except gcs.GcsError as e:
        conventions.emit_error(f"rov-gcs: {e}", e.exit_code, args.json)
        return e.exit_code
    except ConnectionError as e:                       # zenoh could not reach the vehicle's endpoint
        conventions.emit_error(f"rov-gcs: {_without_rust_paths(str(e))}", 3, args.json)
        return 3
    except (WaypointFileError, ParamFileError) as e:
        conventions.emit_error(f"rov-gcs: {e}", 2, args.json)
        return 2
    except (ValueError, KeyError, OSError) as e:      # bad recordings, unwritable files, zenoh refusals
        conventions.emit_error(f"rov-gcs: {e}", 2, args.json)
        return 2


if __name__ == "__main__":
    sys.exit(main())
