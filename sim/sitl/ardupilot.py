"""`rov-vehicle --ardupilot-json`: our plant as the physics of a real ArduPilot SITL, with the Zenoh truth topics.

sim/ardupilot_json.py is the physics and the protocol; this is the bridge that adds what needs the
autopilot package: the Zenoh telemetry of docs/telemetry.md (autopilot/telemetry). There is no autopilot
and no MAVLink endpoint of ours here: ArduPilot is the autopilot, its servo frames command the thrusters
and a ground station talks to ArduPilot (tcp:127.0.0.1:5760 on SITL).

Published under rov/<sysid>/ (sysid from --sysid, default 1), on simulated time: `truth` (pose, velocity,
acceleration, current), `thrusters` (command from the PWM, thrust, current), `sensors/battery` (our
battery model's voltage, current and charge: SITL models its own battery for ArduPilot) and `events`
(start, ArduPilot restarts).
"""
from __future__ import annotations

import logging
import sys

from autopilot.telemetry.publisher import TelemetryPublisher
from autopilot.telemetry.session_config import DEFAULT_LISTEN
from sim.ardupilot_json import FRAME_CONFIG, JsonServer, Lockstep, motor_map, parse_address
from sim.plant import Plant

log = logging.getLogger("rov-vehicle")
TRUTH_RATE_HZ = 50.0            # the truth and thrusters topics' rate (docs/telemetry.md)
MAV_SEVERITY_WARNING, MAV_SEVERITY_INFO = 4, 6


class JsonTelemetry:
    """Publishes the plant's truth after the lockstep's frames, at TRUTH_RATE_HZ of simulated time."""

    def __init__(self, lockstep: Lockstep, publisher: TelemetryPublisher):
        self.lockstep = lockstep
        self.pub = publisher
        self._next = 0.0
        lockstep.frame_hooks.append(self.on_frame)
        lockstep.reset_hooks.append(self.on_reset)
        lockstep.plant.truth()      # compile (or load) the truth kernel now, not at SITL's first frame

    def on_frame(self, lockstep: Lockstep) -> None:
        t = lockstep.t
        if t < self._next:
            return
        self._next = t + 1.0 / TRUTH_RATE_HZ
        pub, plant = self.pub, lockstep.plant
        s = plant.truth()
        pub.publish("truth", t, (*s.eta, *s.nu, *s.nu_dot, *s.current_ned))
        pub.publish("thrusters", t, (*lockstep.u, *s.thrust_n, *s.current_a))
        b = plant.battery
        pub.publish("sensors/battery", t, (b.voltage_v, b.current_a, b.consumed_ah))

    def on_reset(self, lockstep: Lockstep, reason: str) -> None:
        self._next = 0.0
        self.pub.publish_event(lockstep.t, MAV_SEVERITY_WARNING, f"vehicle reset: {reason}")


def build(args) -> tuple[Lockstep, str]:
    """The Lockstep for rov-vehicle's world options (--vehicle, --current, --seed, --seafloor, --depth);
    raises ValueError (a bad vehicle, one whose thrusters are not an ArduSub frame) with the reason."""
    plant = Plant(args.vehicle, seed=args.seed, current=args.current, sensors=False,
                  seafloor_depth=args.seafloor if args.seafloor > 0 else None)
    motors = motor_map(plant.vehicle)
    lockstep = Lockstep(plant, motors, eta0=(0.0, 0.0, args.depth, 0.0, 0.0, 0.0),
                        rangefinder=args.seafloor > 0)
    what = (f"vehicle {plant.vehicle.name} as ArduSub frame {motors.frame} (FRAME_CONFIG "
            f"{FRAME_CONFIG[motors.frame]}): {motors.describe(plant.vehicle)}")
    return lockstep, what


def run(args, stop: dict) -> int:
    """Serve ArduPilot's servo frames until stop["now"] or --duration of simulated time; the exit status."""
    for flag, given in (("--mavlink", args.mavlink), ("--params", args.params), ("--signing-key", args.signing_key)):
        if given:
            print(f"rov-vehicle: {flag} is for our autopilot; with --ardupilot-json ArduPilot is the autopilot "
                  f"(give it to ArduPilot or its ground station)", file=sys.stderr)
            return 2
    closers = []
    try:
        lockstep, what = build(args)
        server = JsonServer(lockstep, parse_address(args.ardupilot_json))
        closers.append(server.close)
        if not args.no_zenoh:
            sysid = args.sysid if args.sysid is not None else 1
            pub = TelemetryPublisher(sysid, listen=tuple(args.zenoh_listen or DEFAULT_LISTEN),
                                     connect=tuple(args.zenoh_connect), config_file=args.zenoh_config)
            closers.append(pub.close)
            JsonTelemetry(lockstep, pub)
            pub.publish_event(0.0, MAV_SEVERITY_INFO, f"ArduPilot JSON physics: {what}")
            log.info("Zenoh telemetry (truth) under rov/%d/", sysid)
    except (ValueError, OSError) as e:
        print(f"rov-vehicle: {e}", file=sys.stderr)
        for close in reversed(closers):
            close()
        return 2
    log.info("ArduPilot JSON physics on udp %s:%d: %s", *server.address, what)
    status = 0
    try:
        while not stop["now"] and lockstep.t < args.duration:
            server.poll(0.2)
    except FloatingPointError as e:
        log.error("stopped: %s", e)
        status = 1
    finally:
        for close in reversed(closers):
            close()
    s = lockstep.stats
    log.info("stopped at t=%.1f s: %d frames stepped, %d repeats answered, %d duplicates ignored, %d resets, "
             "%d malformed packets ignored", lockstep.t, s.stepped, s.repeated, s.duplicates, s.resets, s.malformed)
    return status

