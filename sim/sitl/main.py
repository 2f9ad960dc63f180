"""rov-vehicle: run a simulated ROV with its autopilot, ready for a ground station.

Simulated time drives everything; wall time only paces it (`--speedup`). The MAVLink endpoint and the
Zenoh publisher are polled once per control tick, so they see simulated time too; between ticks, while the
loop would sleep, the endpoint answers what arrives at the current simulated time. One exception: the GCS-loss
failsafe counts wall seconds (FS_GCS_TIMEOUT), because a ground station lives in wall time.

Several vehicles on one machine: --instance N (-I N, as ArduPilot SITL) gives vehicle N sysid N+1, MAVLink to
udp 14550+10N, Zenoh on tcp 7447+N and the store of its sysid. -w/--wipe starts on defaults.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import logging
import math
import signal
import sys
import time
import socket
from pathlib import Path

import compiled

log = logging.getLogger("rov-vehicle")

MAVLINK_PORT, ZENOH_PORT = 14550, 7447       # instance 0's; instance N adds 10N and N (ArduPilot SITL -I)


def _floats(text: str, n: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated numbers, got {text!r}") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"{what} must be {n} comma-separated finite numbers, got {text!r}")
    return values


def _speedup(text: str) -> float:
    if text == "max":
        return math.inf
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--speedup must be a number or 'max', got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"--speedup must be > 0, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rov-vehicle", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--vehicle", default="bluerov2_heavy", help="vehicle name in sim/vehicles/ or a TOML path")
    p.add_argument("--params", type=Path, help=".parm or .params file loaded at boot")
    p.add_argument("--store", type=Path, default=None,
                   help="store directory: parameters and the uploaded mission (default: ~/.local/share/rov-sitl/sysid-N)")
    p.add_argument("--seed", type=int, default=0, help="random seed for every noise source")
    p.add_argument("--current", type=lambda s: _floats(s, 3, "--current"), default=(0.0, 0.0, 0.0),
                   metavar="N,E,D", help="water current, NED m/s")
    p.add_argument("--home", type=lambda s: _floats(s, 2, "--home"), default=(47.397742, 8.545594),
                   metavar="LAT,LON", help="home (NED origin) latitude and longitude, degrees")
    p.add_argument("--depth", type=float, default=0.0, help="initial depth [m, down, >= 0]")
    p.add_argument("--seafloor", type=float, default=50.0, help="sea-floor depth [m, below the vehicle] (0: none)")
    p.add_argument("-I", "--instance", type=int, default=0, metavar="N",
                   help="vehicle N of several (ArduPilot SITL -I): sysid N+1, MAVLink udpout port 14550+10N, "
                        "zenoh tcp port 7447+N, the store of its sysid (default 0)")
    p.add_argument("--sysid", type=int, default=None, help="MAVLink system id (sets MAV_SYSID; default instance+1)")
    p.add_argument("-w", "--wipe", action="store_true",
                   help="wipe the store first: every parameter at its default, no mission (ArduPilot SITL -w)")
    p.add_argument("--speedup", type=_speedup, default=1.0, help="simulated seconds per wall second, or 'max'")
    p.add_argument("--duration", type=float, default=math.inf, help="stop after this many simulated seconds")
    p.add_argument("--mavlink", action="append", default=None, metavar="URL",
                   help="udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT; repeatable "
                        "(default udpout:127.0.0.1:14550+10*instance)")
    p.add_argument("--signing-key", type=Path, help="MAVLink 2 signing key file (32 bytes, or 64 hex chars)")
    p.add_argument("--zenoh-listen", action="append", default=None, metavar="ENDPOINT",
                   help="zenoh endpoint to listen on (default tcp/127.0.0.1:7447+instance)")
    p.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh peer or router to connect to")
    p.add_argument("--zenoh-config", type=Path, help="zenoh JSON5 configuration file")
    p.add_argument("--no-zenoh", action="store_true", help="do not publish telemetry on zenoh")
    p.add_argument("--ardupilot-json", nargs="?", const="127.0.0.1:9002", default=None, metavar="HOST:PORT",
                   help="be the physics of a real ArduPilot SITL (its JSON interface, ArduSub --model JSON) on "
                        "this UDP address (default 127.0.0.1:9002): no autopilot or MAVLink endpoint of ours, "
                        "ArduPilot paces the lockstep (docs/ardupilot.md)")
    p.add_argument("--no-warmup", action="store_true",
                   help="skip running the compiled kernels once before the first heartbeat (a fresh install "
                        "then compiles them during the first seconds of flight and falls behind real time)")
    p.add_argument("-v", "--verbose", action="store_true")
    p.add_argument("--version", action=_Version, nargs=0, help="show program's version number and exit")
    p.add_argument("--print-completion", choices=("bash", "zsh"), default=None, action=_PrintCompletion,
                   help="print a bash or zsh completion script")
    return p


class _PrintCompletion(argparse.Action):
    """--print-completion bash|zsh: shtab's script generated from this parser, as shtab.add_argument_to gives;
    shtab is imported only when asked (it was 15 ms of every start, bench/startup.py)."""

    def __call__(self, parser, namespace, values, option_string=None):
        import shtab
        print(shtab.complete(parser, values))
        parser.exit(0)


class _Version(argparse.Action):
    """--version: the installed distribution's version, read only when asked (importlib.metadata and the lookup
    were 25 ms of every start)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib import metadata
        print(f"rov-vehicle {metadata.version('rov-sitl')}")
        parser.exit(0)


def default_store(sysid: int) -> Path:
    return Path.home() / ".local" / "share" / "rov-sitl" / f"sysid-{sysid}"


def check_world(args) -> str:
    """Why the options do not put a vehicle in the water ("" when they do), naming the option."""
    if not math.isfinite(args.depth) or args.depth < 0:
        return f"--depth {args.depth:g}: the vehicle would start above the surface (depth is metres down, 0 at the surface)"
    if not math.isfinite(args.seafloor) or args.seafloor < 0:
        return (f"--seafloor {args.seafloor:g}: the sea floor would be above the surface "
                "(give its depth in metres down, or 0 for none)")
    if args.seafloor > 0 and args.depth >= args.seafloor:
        return f"--seafloor {args.seafloor:g} is above the vehicle's --depth {args.depth:g}"
    if not 0 <= args.instance <= 100:
        return f"--instance {args.instance}: must be 0..100"
    if args.sysid is not None and not 1 <= args.sysid <= 255:
        return f"--sysid {args.sysid}: must be 1..255"
    return ""


def warm_up(vehicle_name: str, telemetry: bool = True) -> float:
    """Run every numba kernel a flight uses once, on a scratch vehicle in memory, before the first heartbeat;
    returns the wall seconds it took. The kernels are compiled on first call (cache=True keeps them on disk):
    on a fresh install that is 10-20 s, and done in flight it put the vehicle 13 s behind real time. Warm,
    it loads them from numba's cache (about 0.1 s). telemetry: also fill and encode one telemetry block (what a
    recorder makes the vehicle do each tick), which imports zenoh; False under --no-zenoh."""
    from sim.sitl import SimulatedVehicle
    t0 = time.monotonic()
    v = SimulatedVehicle(vehicle=vehicle_name, store=None, eta=[0.0, 0.0, 5.0, 0.0, 0.0, 0.0])
    try:
        v.run(1.0)                  # the EKF's prediction and each sensor's update
        v.step()                    # one plant step alone (Plant.step: a tick one step away, a varying current)
        v.arm(force=True)
        for mode in ("ALT_HOLD", "STABILIZE"):     # a mode change resets the PIDs (their own kernels)
            v.set_mode(mode)
            v.set_pilot(x=0.5, z=0.2)
            v.run(0.1)              # the control law, PIDs and allocation
        if telemetry:
            from sim.sitl import telemetry as tele
            tele.warm_up(v)         # what a recorder's bundle makes the vehicle fill at each tick
    finally:
        v.params.close()
    return time.monotonic() - t0




def busy_endpoint(urls: list[str], zenoh_listen: list[str]) -> str:
    """Which of our listening endpoints another process holds (after a bind failed): tried one by one."""
    tries = []
    for url in urls:
        scheme, host, port = url.split(":", 2)
        if scheme in ("udpin", "tcpin"):
            tries.append((f"MAVLink {url}", socket.SOCK_DGRAM if scheme == "udpin" else socket.SOCK_STREAM,
                          host, port))
    for endpoint in zenoh_listen:
        proto, _, address = endpoint.partition("/")
        host, _, port = address.rpartition(":")
        if proto in ("tcp", "udp") and host:
            tries.append((f"zenoh {endpoint}", socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM,
                          host.strip("[]"), port))
    for what, kind, host, port in tries:
        try:
            with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, kind) as s:
                if kind == socket.SOCK_STREAM:
                    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as a listener would
                s.bind((host, int(port)))
        except OSError as e:
            if e.errno == errno.EADDRINUSE:
                return what
        except ValueError:
            continue
    return ""


def start_error(e: BaseException, args, store: Path, urls: list[str], zenoh_listen: list[str]) -> str:
    """One line for a failed start: what is in use, and the option that fixes it."""
    from autopilot.params import StoreLockedError
    n = args.instance + 1
    fixes = f"--instance {n} (sysid {n + 1}, its own ports and store)"
    if isinstance(e, StoreLockedError):
        return f"parameter store {store} is in use by another vehicle; start this one with {fixes}, or --store DIR"
    in_use = isinstance(e, OSError) and (e.errno == errno.EADDRINUSE or "Address already in use" in str(e))
    if in_use:
        what = busy_endpoint(urls, zenoh_listen) or "an endpoint"
        fix = "--mavlink URL" if what.startswith("MAVLink") else "--zenoh-listen ENDPOINT or --no-zenoh"
        return f"{what} is in use by another process (another vehicle?); start this one with {fixes}, or {fix}"
    from autopilot.params import ParamFileError
    if isinstance(e, ParamFileError):         # every bad line of the file, on the one line
        return " ".join(line.strip() for line in str(e).splitlines())
    first = str(e).splitlines()[0] if str(e) else type(e).__name__    # a zenoh error: its first line only
    return first if len(first) <= 300 else first[:297] + "..."


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    problem = check_world(args)
    if problem:
        print(f"rov-vehicle: {problem}", file=sys.stderr)
        return 2
    try:
        key = args.signing_key.read_bytes() if args.signing_key else None
    except OSError as e:
        print(f"rov-vehicle: --signing-key {args.signing_key}: cannot read: {e.strerror or e}", file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.ardupilot_json is not None:
        return _serve_ardupilot(args)
    from sim.sitl import SimulatedVehicle  # imported late so --help stays fast
    from sim.sitl.console import Console, connect_lines

    sysid = args.sysid if args.sysid is not None else args.instance + 1
    store = args.store if args.store is not None else default_store(sysid)
    values = {"MAV_SYSID": sysid} if args.sysid is not None or args.instance else {}
    urls = args.mavlink or [f"udpout:127.0.0.1:{MAVLINK_PORT + 10 * args.instance}"]
    listen = [] if args.no_zenoh else (args.zenoh_listen or [f"tcp/127.0.0.1:{ZENOH_PORT + args.instance}"])
    try:
        if not args.no_warmup:
            log.debug("kernels warmed in %.2f s", warm_up(args.vehicle, telemetry=not args.no_zenoh))
        vehicle = SimulatedVehicle(vehicle=args.vehicle, seed=args.seed, store=store, current=args.current,
                                   params=args.params, eta=[0, 0, args.depth, 0, 0, 0], param_values=values,
                                   home=(args.home[0], args.home[1], 0.0), wipe=args.wipe,
                                   seafloor_depth=args.seafloor if args.seafloor > 0 else None,
                                   gcs_clock=time.monotonic)
    except (ValueError, OSError, RuntimeError) as e:
        print(f"rov-vehicle: {start_error(e, args, store, urls, listen)}", file=sys.stderr)
        return 2
    console = Console(vehicle)      # the boot's notes (a wiped store, a loaded file) come first
    console.attach()

    closers = []
    try:
        from autopilot.mavlink import MavlinkEndpoint
        if not args.no_zenoh:       # before MAVLink: a ground station that hears a heartbeat finds telemetry
            from sim.sitl.telemetry import attach_telemetry
            closers.append(attach_telemetry(vehicle, listen=listen, connect=args.zenoh_connect,
                                            config_file=args.zenoh_config))
        endpoint = MavlinkEndpoint(vehicle, urls, home=args.home, signing_key=key)
        vehicle.control_hooks.append(lambda v: endpoint.poll(v.time_s))
        closers.append(endpoint.close)
    except (ValueError, OSError) as e:
        print(f"rov-vehicle: {start_error(e, args, store, urls, listen)}", file=sys.stderr)
        for close in reversed(closers):
            close()
        vehicle.params.close()
        return 2
    log.info("vehicle %s, sysid %d, store %s", vehicle.model.name, vehicle.params["MAV_SYSID"], store)
    if compiled.mode() == "jit":    # numba imported: about 0.6 s more to the first heartbeat (bench/startup.py)
        log.warning("kernels: numba's JIT, not the ones compiled ahead of time: %s", compiled.reason)
    else:
        compiled.warn_on_switch()
    active = vehicle.faults.active()
    if active:
        log.warning("SITL faults set (kept in the store): %s; `rov-gcs param set NAME 0` or -w clears them",
                    ", ".join(f"{n} {v:g}" for n, v in active.items()))
    for line in connect_lines(urls, int(vehicle.params["MAV_SYSID"]), None if args.no_zenoh else listen):
        log.info(line)

    stop = _stop_on_signals()
    log.info("running at %s real time; FS_GCS_TIMEOUT %g s counts wall time (a GCS must beat)",
             "max" if math.isinf(args.speedup) else f"{args.speedup:g}x", vehicle.params["FS_GCS_TIMEOUT"])
    try:
        run_paced(vehicle, args.speedup, args.duration, stop, endpoint=endpoint)
    except Exception:
        log.exception("vehicle loop failed at t=%.3f s", vehicle.t)
        return 1
    finally:
        for close in reversed(closers):
            try:
                close()
            except Exception:
                log.exception("while closing")
        vehicle.params.close()
    log.info("stopped at t=%.1f s", vehicle.t)
    return 0


def _stop_on_signals() -> dict:
    stop = {"now": False}

    def on_signal(signum, _frame):
        stop["now"] = True
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return stop


def _serve_ardupilot(args) -> int:
    """--ardupilot-json: the plant as ArduPilot's physics (sim/sitl/ardupilot.py)."""
    from sim.sitl import ardupilot
    return ardupilot.run(args, _stop_on_signals())


STEPS_PER_CHECK = 10          # plant steps (5 ms each) between two looks at the wall clock


def run_paced(vehicle, speedup: float, duration: float, stop: dict, endpoint=None, lock=None) -> None:
    """Step the vehicle so simulated time runs `speedup` times faster than wall time (inf: as fast as possible).

    endpoint: a MavlinkEndpoint (or None); while the loop is ahead of wall time it waits on the endpoint's
    sockets and answers what arrives at the current simulated time, so a command is acknowledged within
    a wake-up instead of at the next batch of steps. lock: held around stepping and answering (a test
    thread reading the vehicle meanwhile); None for none.
    """
    lock = lock if lock is not None else contextlib.nullcontext()
    wall0, sim0 = time.monotonic(), vehicle.t
    while not stop["now"] and vehicle.t - sim0 < duration:
        with lock:
            # a few plant steps between clock checks, through run(): it takes the steps between two control
            # ticks in one compiled plant call where nothing needs to look in between
            vehicle.run(STEPS_PER_CHECK * vehicle.dt)
        if not math.isfinite(speedup):
            continue
        ahead = (vehicle.t - sim0) / speedup - (time.monotonic() - wall0)
        if ahead < -1.0:                          # fell behind by more than 1 s: do not try to catch up
            wall0 = time.monotonic() - (vehicle.t - sim0) / speedup
        while ahead > 0 and not stop["now"]:
            if endpoint is None:
                time.sleep(ahead)
                break
            if endpoint.wait(ahead):
                with lock:
                    endpoint.poll(vehicle.time_s)
            ahead = (vehicle.t - sim0) / speedup - (time.monotonic() - wall0)

if __name__ == "__main__":
    sys.exit(main())
