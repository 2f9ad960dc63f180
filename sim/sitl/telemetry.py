"""Fills the Zenoh telemetry topics (docs/telemetry.md) from a SimulatedVehicle, once per control tick.

This is bridge code: it is the one place that sees both the plant's truth and the autopilot's insides,
so it lives beside sim/sitl/vehicle.py. The publisher rate-limits each topic on simulated time.

A topic nobody subscribes to is not even assembled: which topics have subscribers is asked of the publisher again
when zenoh's matching listeners say they changed (TelemetryPublisher.matching_changes), so a new subscriber starts
receiving at the next control tick (events are always published). The per-tick topics are filled by a control hook
(at the tick, before the plant moves: truth and estimate of the same instant, and no extra plant call). The sensor
topics are filled by a sample *batch* hook (SimulatedVehicle.sample_batch_hooks), attached only while some sensor
topic has a subscriber: it gets the samples of the steps up to each tick together, so a sensor subscriber does not
make the plant stop at every sensor sample (a per-sample hook would: it looks between the steps) and the run is the
same with or without one. With nobody listening the telemetry costs almost nothing at --speedup max.

A subscriber to the bundle key (rov-bundle/<sysid>: rov-gcs record and view) makes every topic wanted, collected
into bundles (TelemetryPublisher.route, flush): on_tick calls flush() every tick, and the publisher puts a bundle
once per BUNDLE_PERIOD_S (0.1 s) of simulated time but at most once per BUNDLE_MIN_WALL_S (20 ms) of wall time
unless BUNDLE_MAX_S (1 s) of simulated time has gathered (docs/telemetry.md, "The bundle"). The tick's 50 Hz topics
are written as a row of a FrameBlock (fill_block, one compiled call) that the publisher keeps until the put and then
encodes with the other kept rows; topics whose own keys have subscribers are put there too. What a recorder still
costs the vehicle is counted by bench/telemetry_instructions.py (docs/view.md).
"""
from __future__ import annotations

import math
import operator
import struct
from collections.abc import Callable, Sequence

import numpy as np

from autopilot import hal
from autopilot.telemetry.block import FrameBlock
from autopilot.telemetry.publisher import KEPT_ROWS, TelemetryPublisher
from autopilot.telemetry.rate_limit import advance_all
from autopilot.telemetry.session_config import DEFAULT_LISTEN
from autopilot.telemetry.topics import BY_NAME, DOFS, ESTIMATE_FLAGS, FAILSAFE_BITS
from sim.sitl._tick_fill import OFFSETS, fill_tick
from sim.truth import THRUST

# Failsafe names of autopilot/failsafe.py for each status.failsafe bit of the telemetry schema.
_FAILSAFE_SOURCES = {"gcs": "gcs", "ekf": "ekf", "depth_sensor": "depth", "leak": "leak", "battery": "battery"}
_TICK_TOPICS = ("truth", "estimate", "innovations", *(f"control/{dof}" for dof in DOFS), "control/tau", "thrusters",
                "status")
_CONTROL_TOPICS = tuple(f"control/{dof}" for dof in DOFS)
_BLOCK_TOPICS = ("truth", "estimate", "innovations", *_CONTROL_TOPICS, "control/tau", "thrusters")   # 50 Hz
# (the arrays as lists: a list's floats pack faster than a numpy array's scalars, the same values)
_SENSOR_TOPICS = {hal.ImuSample: ("sensors/imu", lambda s: (*s.gyro.tolist(), *s.accel.tolist(), s.dt)),
                  hal.MagSample: ("sensors/mag", lambda s: s.field.tolist()),
                  hal.PressureSample: ("sensors/pressure", lambda s: (s.pressure_pa, s.temperature_c)),
                  hal.DvlSample: ("sensors/dvl", lambda s: (*s.velocity.tolist(), s.altitude_m, float(s.valid))),
                  hal.PositionFix: ("sensors/position", lambda s: (*s.position_ned.tolist(), s.std_m)),
                  hal.BatterySample: ("sensors/battery", lambda s: (s.voltage_v, s.current_a, s.consumed_ah)),
                  hal.LeakSample: ("sensors/leak", lambda s: (float(s.leak),))}
_SENSOR_TOPIC_NAMES = frozenset(topic for topic, _ in _SENSOR_TOPICS.values())


_flags_of = operator.attrgetter(*ESTIMATE_FLAGS)
_SCALARS = struct.Struct("<15d")     # fill_tick's scalars: 4 test ratios, 4 flags, 7 innovations


def _estimate_flags(est) -> int:
    """The estimate topic's flags field: bit i set where ESTIMATE_FLAGS[i] holds (docs/telemetry.md)."""
    return sum(1 << i for i, on in enumerate(_flags_of(est)) if on)


class VehicleTelemetry:
    """Publishes one vehicle's signals; `on_samples` and `on_tick` are the vehicle's hooks."""

    def __init__(self, vehicle, publisher: TelemetryPublisher) -> None:
        self.vehicle = vehicle
        self.pub = publisher
        self._event_cursor = 0
        self._wanted: set[str] = set()
        self._all_block = False           # every topic of the block wanted (publish_block's path)
        self._matching_seen = -1          # publisher.matching_changes when the subscribers were last asked
        self.fast = True            # False: always the readable per-topic path (the test's reference)
        self._block: FrameBlock | None = None
        self._scalars_raw = bytearray(_SCALARS.size)             # fill_tick's scalars, as float64 (fill_block)
        self._scalars = np.frombuffer(self._scalars_raw, np.float64)

    def _refresh(self) -> None:
        """Which topics have a subscriber now (on_tick asks when zenoh says they changed), and the sample batch
        hook attached only while a sensor topic has one."""
        self._matching_seen = self.pub.matching_changes    # (first: a change while asking is seen at the next tick)
        has = self.pub.has_subscribers
        direct = {name for name in (*_TICK_TOPICS, *_SENSOR_TOPIC_NAMES) if has(name)}
        bundle = self.pub.bundle_has_subscribers()
        self.pub.route(direct, bundle)
        self._wanted = {*_TICK_TOPICS, *_SENSOR_TOPIC_NAMES} if bundle else direct
        self._all_block = self._wanted.issuperset(_BLOCK_TOPICS)
        hooks = self.vehicle.sample_batch_hooks
        attached = self.on_samples in hooks
        wanted = not self._wanted.isdisjoint(_SENSOR_TOPIC_NAMES)
        if wanted and not attached:
            hooks.append(self.on_samples)
        elif attached and not wanted:
            hooks.remove(self.on_samples)

    def on_samples(self, vehicle, samples) -> None:
        """The HAL samples delivered since the last batch, each on its topic at its own time."""
        wanted, frames = self._wanted, []
        for sample in samples:
            topic, values = _SENSOR_TOPICS[type(sample)]
            if topic in wanted:
                frames.append((topic, sample.t, values(sample)))
        self.pub.publish_many(frames)

    def on_tick(self, vehicle) -> None:
        t, pub = vehicle.time_s, self.pub
        if pub.matching_changes != self._matching_seen:
            self._refresh()
        wanted, ap = self._wanted, vehicle.autopilot
        if self.fast and self._all_block:
            pub.publish_block(self.fill_block(vehicle, ap), t)
            if "status" in wanted and pub.due("status", t):
                self._publish_status(t, ap, pub)
        elif wanted:
            self._publish_state(t, vehicle, ap, wanted, pub)
        events, self._event_cursor = ap.events_since(self._event_cursor)
        for ev in events:
            pub.publish_event(ev.t, ev.severity, ev.text)
        pub.flush(t)          # the bundle: the samples and frames of the last BUNDLE_PERIOD_S in one put

    @staticmethod
    def _publish_state(t, vehicle, ap, wanted, pub) -> None:
        truth = vehicle.truth
        if "truth" in wanted:
            pub.publish("truth", t, (*truth.eta, *truth.nu, *truth.nu_dot, *truth.current_ned))
        est = ap.estimate
        eta = est.eta.tolist()         # once: Estimate.eta concatenates on every access
        if "estimate" in wanted:
            pub.publish("estimate", t, (*eta, *est.nu, *est.gyro_bias, *est.accel_bias, *est.position_std,
                                        *est.velocity_std, *est.attitude_std, est.velocity_test_ratio,
                                        est.position_test_ratio, est.height_test_ratio, est.mag_test_ratio,
                                        _estimate_flags(est)))
        if "innovations" in wanted:
            pub.publish("innovations", t, ap.estimator.innovation_values)
        if not wanted.isdisjoint(_CONTROL_TOPICS):
            out = ap.controller.outputs
            rows = zip(out.target.tolist(), eta, out.error.tolist(), out.p.tolist(), out.i.tolist(), out.d.tolist(),
                       out.ff.tolist(), list(ap.tau))
            for name, row in zip(_CONTROL_TOPICS, rows):
                pub.publish(name, t, row)
        if "control/tau" in wanted:
            pub.publish("control/tau", t, (*ap.tau, *ap.allocator.delivered))
        if "thrusters" in wanted:
            pub.publish("thrusters", t, (*ap.last_command.u, *truth.thrust_n, *truth.current_a))
        if "status" in wanted and pub.due("status", t):      # 10 Hz: not assembled at the other ticks
            VehicleTelemetry._publish_status(t, ap, pub)

    @staticmethod
    def _publish_status(t, ap, pub) -> None:
        bits = sum(1 << i for i, name in enumerate(FAILSAFE_BITS) if ap.failsafes.active[_FAILSAFE_SOURCES[name]])
        capacity_ah = ap.params["BATT_CAPACITY"] / 1000.0
        remaining = (100.0 * max(0.0, 1.0 - ap.battery.consumed_ah / capacity_ah)
                     if capacity_ah > 0 and math.isfinite(ap.battery.voltage_v) else math.nan)
        pub.publish("status", t, (ap.mode.number, float(ap.armed), ap.system_status, bits,
                                  ap.battery.voltage_v, ap.battery.current_a, remaining))

    def fill_block(self, vehicle, ap) -> FrameBlock:
        """The block of _BLOCK_TOPICS with the vehicle's values now, written by one compiled call
        (sim/sitl/_tick_fill.py) from the arrays they live in."""
        block = self._block
        tv = vehicle.plant.truth_vector()
        if block is None:
            n = (len(tv) - THRUST) // 2
            block = FrameBlock([(BY_NAME[name], BY_NAME[name].n_values(n)) for name in _BLOCK_TOPICS], KEPT_ROWS)
            if tuple(block.offset(name) for name in _BLOCK_TOPICS) != OFFSETS:
                raise RuntimeError("sim/sitl/_tick_fill.py's OFFSETS do not match the telemetry topics")
            self._block = block
        est = ap.estimate
        # the 15 scalars packed into their buffer by one struct call (np.array of the tuple took ~13,000 instructions)
        _SCALARS.pack_into(self._scalars_raw, 0, est.velocity_test_ratio, est.position_test_ratio,
                           est.height_test_ratio, est.mag_test_ratio, *_flags_of(est), *ap.estimator.innovation_values)
        fill_tick(block.values, tv, est.position_ned, est.euler, est.quaternion, est.velocity_ned, est.omega_body,
                  est.biases, est.std, self._scalars, *ap.controller.output_arrays, ap.tau, ap.allocator.delivered,
                  ap.last_command.u)
        return block

    def reboot(self) -> None:
        """The autopilot was replaced: its event counter starts again."""
        self._event_cursor = 0


def attach_telemetry(vehicle, listen: Sequence[str] = DEFAULT_LISTEN, connect: Sequence[str] = (),
                     config_file=None) -> Callable[[], None]:
    """Open a publisher for the vehicle's MAV_SYSID, hook it into the vehicle, and return the function that
    detaches and closes it."""
    pub = TelemetryPublisher(int(vehicle.params["MAV_SYSID"]), listen=tuple(listen), connect=tuple(connect),
                             config_file=config_file)
    tele = VehicleTelemetry(vehicle, pub)
    vehicle.control_hooks.append(tele.on_tick)          # it attaches its sample hook itself (_refresh)
    vehicle.reboot_hooks.append(lambda v: tele.reboot())

    def close() -> None:
        for hooks, fn in ((vehicle.control_hooks, tele.on_tick), (vehicle.sample_batch_hooks, tele.on_samples)):
            if fn in hooks:
                hooks.remove(fn)
        pub.close()
    return close


def warm_up(vehicle) -> None:
    """Fill one block of the vehicle's present tick and encode it, then keep it as a row the way a bundle does and
    encode that, without a publisher: the compiled kernels' first calls (sim/sitl/main.py's warm-up, from which
    compiled/ builds them ahead of time)."""
    block = VehicleTelemetry(vehicle, TelemetryPublisher(1, enabled=False)).fill_block(vehicle, vehicle.autopilot)
    t, n = vehicle.time_s, len(block.names)
    block.encode(t, [0] * n)
    advance_all(t, np.full(n, 0.02), np.full(n, -math.inf), np.full(n, -math.inf), np.zeros(n, np.int64),
                block.row_seqs)
    block.commit(t)
    block.encode_rows()
