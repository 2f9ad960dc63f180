"""rov-vehicle: run a simulated ROV with its autopilot, ready for a ground station.

Simulated time drives everything; wall time only paces it (`--speedup`). The MAVLink endpoint and the
Zenoh publisher are polled once per control tick, so they see simulated time too; between ticks, while the
loop would sleep, the endpoint answers what arrives at the current simulated time.
"""
from __future__ import annotations

import argparse
import contextlib
import logging
import math
import signal
import sys
import time
from pathlib import Path

log = logging.getLogger("rov-vehicle")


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
                   help="parameter store directory (default: ~/.local/share/rov-sitl/sysid-N)")
    p.add_argument("--seed", type=int, default=0, help="random seed for every noise source")
    p.add_argument("--current", type=lambda s: _floats(s, 3, "--current"), default=(0.0, 0.0, 0.0),
                   metavar="N,E,D", help="water current, NED m/s")
    p.add_argument("--home", type=lambda s: _floats(s, 2, "--home"), default=(47.397742, 8.545594),
                   metavar="LAT,LON", help="home (NED origin) latitude and longitude, degrees")
    p.add_argument("--depth", type=float, default=0.0, help="initial depth [m]")
    p.add_argument("--seafloor", type=float, default=50.0, help="sea-floor depth [m] (0: none)")
    p.add_argument("--sysid", type=int, default=None, help="MAVLink system id (sets MAV_SYSID)")
    p.add_argument("--speedup", type=_speedup, default=1.0, help="simulated seconds per wall second, or 'max'")
    p.add_argument("--duration", type=float, default=math.inf, help="stop after this many simulated seconds")
    p.add_argument("--mavlink", action="append", default=None, metavar="URL",
                   help="udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT; repeatable "
                        "(default udpout:127.0.0.1:14550)")
    p.add_argument("--signing-key", type=Path, help="MAVLink 2 signing key file (32 bytes, or 64 hex chars)")
    p.add_argument("--zenoh-listen", action="append", default=None, metavar="ENDPOINT",
                   help="zenoh endpoint to listen on (default tcp/127.0.0.1:7447)")
    p.add_argument("--zenoh-connect", action="append", default=[], metavar="ENDPOINT",
                   help="zenoh peer or router to connect to")
    p.add_argument("--zenoh-config", type=Path, help="zenoh JSON5 configuration file")
    p.add_argument("--no-zenoh", action="store_true", help="do not publish telemetry on zenoh")
    p.add_argument("--ardupilot-json", nargs="?", const="127.0.0.1:9002", default=None, metavar="HOST:PORT",
                   help="be the physics of a real ArduPilot SITL (its JSON interface, ArduSub --model JSON) on "
                        "this UDP address (default 127.0.0.1:9002): no autopilot or MAVLink endpoint of ours, "
                        "ArduPilot paces the lockstep (docs/ardupilot.md)")
    p.add_argument("-v", "--verbose", action="store_true")
    return p


def default_store(sysid: int) -> Path:
    return Path.home() / ".local" / "share" / "rov-sitl" / f"sysid-{sysid}"


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s")
    if args.ardupilot_json is not None:
        return _serve_ardupilot(args)
    from sim.sitl import SimulatedVehicle  # imported late so --help stays fast

    sysid = args.sysid if args.sysid is not None else 1
    store = args.store if args.store is not None else default_store(sysid)
    values = {"MAV_SYSID": sysid} if args.sysid is not None else {}
    try:
        vehicle = SimulatedVehicle(vehicle=args.vehicle, seed=args.seed, store=store, current=args.current,
                                   params=args.params, eta=[0, 0, args.depth, 0, 0, 0], param_values=values,
                                   home=(args.home[0], args.home[1], 0.0),
                                   seafloor_depth=args.seafloor if args.seafloor > 0 else None)
    except (ValueError, OSError) as e:
        print(f"rov-vehicle: {e}", file=sys.stderr)
        return 2

    closers = []
    try:
        from autopilot.mavlink import MavlinkEndpoint
        urls = args.mavlink or ["udpout:127.0.0.1:14550"]
        key = args.signing_key.read_bytes() if args.signing_key else None
        endpoint = MavlinkEndpoint(vehicle, urls, home=args.home, signing_key=key)
        vehicle.control_hooks.append(lambda v: endpoint.poll(v.time_s))
        closers.append(endpoint.close)
        log.info("MAVLink on %s (sysid %d)", ", ".join(urls), vehicle.params["MAV_SYSID"])
        if not args.no_zenoh:
            from sim.sitl.telemetry import attach_telemetry
            listen = args.zenoh_listen or ["tcp/127.0.0.1:7447"]
            closers.append(attach_telemetry(vehicle, listen=listen, connect=args.zenoh_connect,
                                            config_file=args.zenoh_config))
            log.info("Zenoh telemetry under rov/%d/ listening on %s", vehicle.params["MAV_SYSID"], ", ".join(listen))
    except (ValueError, OSError) as e:
        print(f"rov-vehicle: {e}", file=sys.stderr)
        for close in reversed(closers):
            close()
        return 2

    stop = _stop_on_signals()
    log.info("vehicle %s running at %s real time", vehicle.model.name,
             "max" if math.isinf(args.speedup) else f"{args.speedup:g}x")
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
