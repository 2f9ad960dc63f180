"""Zenoh telemetry (issue 5): the wire format, the topic table and its document, the publisher on real sessions.

Every session is a real zenoh peer on 127.0.0.1 with multicast scouting off, on a free ephemeral port,
and is always closed. The stream is checked in a separate process (tests/zenoh_listener.py) that decodes
from the documented layout alone.
"""
from __future__ import annotations

import json
import math
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autopilot.telemetry import (TOPICS, TelemetryError, TelemetryPublisher, VersionMismatchError, build_config,
                                 decode, topic)
from autopilot.telemetry.encoding import HEADER, FrameWriter, TelemetryFormatError
from autopilot.telemetry.topics import VARIABLE, markdown
from gcs_tools import telemetry as gcs

ROOT = Path(__file__).resolve().parents[1]
LISTENER = ROOT / "tests" / "zenoh_listener.py"
N_THRUSTERS = 8


def _get(config, path):
    return json.loads(config.get_json(path))


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def sample_values(t, rng: np.random.Generator) -> list:
    """A frame's values for topic t: random floats, exact integers/booleans where the table says so."""
    values = []
    for f in t.fields:
        size = N_THRUSTERS if f.size == VARIABLE else f.size
        if f.kind == "float":
            values += rng.normal(0.0, 10.0, size).tolist()
        else:
            values += rng.integers(0, 2 if f.kind == "bool" else 8, size).astype(float).tolist()
    return values + (["Leak detected in main tube ü"] if t.text else [])


def wait_for(condition, timeout=10.0, what="condition"):
    """Poll a real condition (a subscriber matched) with a generous timeout; not a timing assertion."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


def start_listener(endpoint: str, key: str, count: int) -> subprocess.Popen:
    proc = subprocess.Popen([sys.executable, str(LISTENER), "--connect", endpoint, "--key", key, "--count",
                             str(count)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    line = proc.stdout.readline()
    if line.strip() != "READY":
        proc.kill()
        raise AssertionError(f"listener did not start: {line!r} {proc.stderr.read()}")
    return proc


def finish_listener(proc: subprocess.Popen) -> list[dict]:
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, f"listener exit {proc.returncode}: {err}\n{out}"
    return [json.loads(line) for line in out.splitlines() if line.strip()]


# -- the table, the document and the two decoders agree ---------------------------------------------

def test_document_embeds_the_topic_table():
    doc = (ROOT / "docs" / "telemetry.md").read_text()
    block = re.search(r"<!-- topics:begin[^\n]*-->\n(.*)<!-- topics:end -->", doc, re.S)
    assert block, "docs/telemetry.md lost its topics block"
    assert block.group(1) == markdown(), "docs/telemetry.md is out of date: paste topics.markdown() in"


def test_ground_decoder_table_matches_the_vehicle_table():
    assert set(gcs.SCHEMAS) == {t.name for t in TOPICS}
    for t in TOPICS:
        schema_id, layout = gcs.SCHEMAS[t.name]
        assert schema_id == t.schema_id, t.name
        expected = [(f.name, "N" if f.size == VARIABLE else str(f.size) if f.size > 1 else f.kind) for f in t.fields]
        assert list(layout) == expected, t.name
    assert gcs.TEXT_TOPICS == {t.name for t in TOPICS if t.text}
    assert gcs.HEADER.format == HEADER.format


def test_every_topic_round_trips_through_both_decoders():
    rng = np.random.default_rng(5)
    for t in TOPICS:
        values = sample_values(t, rng)
        numbers, text = (values[:-1], values[-1]) if t.text else (values, None)
        numbers[0] = math.nan if t.fields[0].kind == "float" else numbers[0]
        payload = FrameWriter(t).encode(12.5, 7, numbers, text)
        assert len(payload) == 24 + 8 * len(numbers) + (len(text.encode()) if text else 0)
        frame = decode(payload)
        assert (frame.topic.name, frame.time_s, frame.seq) == (t.name, 12.5, 7)
        np.testing.assert_array_equal(frame.values, numbers)
        message = gcs.decode(f"rov/3/{t.name}", payload)
        assert (message.topic, message.time_s, message.seq) == (t.name, 12.5, 7)
        ours = frame.fields()
        assert ours.keys() == message.fields.keys()
        for name, value in ours.items():
            np.testing.assert_array_equal(message.fields[name], value, err_msg=f"{t.name}.{name}")
            assert type(message.fields[name]) is type(value)
    assert gcs.decode("rov/1/events", FrameWriter(topic("events")).encode(1.0, 0, [4], "ü")).fields["text"] == "ü"


def test_variable_length_thrusters_follow_the_frame():
    t = topic("thrusters")
    for n in (6, 8):
        values = np.arange(3.0 * n)
        fields = gcs.decode("rov/1/thrusters", FrameWriter(t).encode(0.0, 0, values)).fields
        np.testing.assert_array_equal(fields["thrust_n"], values[n:2 * n])


def test_version_mismatch_is_refused_by_both_decoders():
    payload = bytearray(FrameWriter(topic("estimate")).encode(1.0, 0, np.zeros(32)))
    payload[4] = 2
    with pytest.raises(VersionMismatchError, match="version 2.*version 1"):
        decode(bytes(payload))
    with pytest.raises(gcs.TelemetryDecodeError, match="version 2.*version 1"):
        gcs.decode("rov/1/estimate", bytes(payload))


@pytest.mark.parametrize("mangle, message", [
    (lambda p: p[:10], "short"),
    (lambda p: b"XXXX" + p[4:], "magic"),
    (lambda p: p[:-8], "do not hold"),
    (lambda p: p + b"\0" * 8, "do not hold"),
])
def test_malformed_frames_are_refused(mangle, message):
    payload = mangle(FrameWriter(topic("sensors/pressure")).encode(1.0, 0, [101325.0, 10.0]))
    with pytest.raises(TelemetryFormatError):
        decode(payload)
    with pytest.raises(gcs.TelemetryDecodeError, match=message):
        gcs.decode("rov/1/sensors/pressure", payload)


def test_ground_decoder_checks_key_and_schema():
    payload = FrameWriter(topic("sensors/pressure")).encode(1.0, 0, [101325.0, 10.0])
    with pytest.raises(gcs.TelemetryDecodeError, match="schema id 4"):
        gcs.decode("rov/1/sensors/battery", payload)
    for bad in ("rov/x/sensors/pressure", "rov/1/nonsense", "other/1/sensors/pressure"):
        with pytest.raises(gcs.TelemetryDecodeError, match="not a telemetry key"):
            gcs.decode(bad, payload)


# -- the publisher on a real session -----------------------------------------------------------------

@pytest.fixture
def publisher():
    with TelemetryPublisher(1, listen=(free_endpoint(),)) as pub:
        yield pub
    assert pub.closed


def test_default_config_is_a_loopback_peer_without_multicast():
    config = build_config()
    assert _get(config, "mode") == "peer"
    assert _get(config, "scouting/multicast/enabled") is False
    assert _get(config, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _get(config, "connect/endpoints") == []


def test_config_file_is_the_base_and_arguments_override_it(tmp_path):
    endpoint = free_endpoint()
    path = tmp_path / "zenoh.json5"
    path.write_text('{ // standard zenoh JSON5\n  listen: { endpoints: ["%s"] },\n}\n' % endpoint)
    config = build_config(config_file=path)
    assert _get(config, "listen/endpoints") == [endpoint]
    assert _get(config, "mode") == "peer" and _get(config, "scouting/multicast/enabled") is False
    other = free_endpoint()
    assert _get(build_config(listen=(other,), config_file=path), "listen/endpoints") == [other]
    path.write_text("{ listen: ")
    with pytest.raises(TelemetryError, match="zenoh.json5"):
        build_config(config_file=path)
    with pytest.raises(ValueError, match="endpoints"):
        build_config(listen=("127.0.0.1:7447",))


def test_bad_input_raises_clearly_and_changes_nothing(publisher):
    with pytest.raises(ValueError, match="unknown telemetry topic 'sensors/sonar'"):
        publisher.publish("sensors/sonar", 0.0, [1.0])
    with pytest.raises(ValueError, match="takes 2 values, got 3"):
        publisher.publish("sensors/pressure", 0.0, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="time must be finite"):
        publisher.publish("sensors/pressure", math.nan, [1.0, 2.0])
    with pytest.raises(ValueError, match="2 numbers"):
        publisher.publish("sensors/pressure", 0.0, [1.0, "deep"])
    with pytest.raises(ValueError, match="severity"):
        publisher.publish_event(0.0, 9, "no such severity")
    for bad in (0, 256, 1.0, True):
        with pytest.raises(ValueError, match="sysid"):
            TelemetryPublisher(bad, enabled=False)
    stats = publisher.stats["sensors/pressure"]
    assert (stats.sent, stats.skipped, stats.errors) == (0, 0, 0)
    assert publisher.publish("sensors/pressure", 0.0, [1.0, 2.0])  # the rate limiter was not advanced


def test_rate_limit_runs_on_simulated_time(publisher):
    # 200 Hz samples on a 50 Hz topic for 2 s of simulated time: every fourth goes out.
    due, sent = [], []
    for k in range(400):
        due.append(publisher.due("truth", k * 0.005))         # asks, changes nothing: publish() agrees
        sent.append(publisher.publish("truth", k * 0.005, np.zeros(21)))
    assert sum(sent) == 100 and sent[0] and sent[4] and not any(sent[1:4]) and due == sent
    # 26 Hz DVL samples under the 30 Hz limit are all sent.
    assert all(publisher.publish("sensors/dvl", k / 26.0, [0, 0, 0, 1.0, 1]) for k in range(52))
    # Time going backwards (a simulation reset) restarts the schedule instead of muting the topic.
    assert publisher.publish("truth", 0.0, np.zeros(21))
    # Events are never rate-limited.
    assert all(publisher.publish_event(1.0, 6, f"event {k}") for k in range(20))
    assert publisher.stats["truth"].skipped == 300


def test_a_failed_put_is_logged_and_the_loop_goes_on(publisher, caplog):
    channel = publisher._channels["status"]
    channel.publisher.undeclare()  # a real failure: the declared publisher is gone under the channel
    assert publisher.publish("status", 1.0, [2, 1, 4, 0, 15.8, 3.0, 90.0]) is False
    assert publisher.stats["status"].errors == 1
    assert "rov/1/status" in caplog.text and "t=1.000" in caplog.text
    assert publisher.publish("estimate", 1.0, np.zeros(32))  # other topics carry on


def test_disabled_publisher_opens_nothing():
    pub = TelemetryPublisher(1, enabled=False)
    assert pub.closed and pub.publish("truth", 0.0, np.zeros(21)) is False
    with pytest.raises(ValueError, match="unknown telemetry topic"):
        pub.publish("truht", 0.0, [])
    pub.close()


def test_endpoint_in_use_is_a_clear_error():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        taken = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        with pytest.raises(TelemetryError, match=f"cannot open the zenoh session.*{taken}"):
            TelemetryPublisher(2, listen=(taken,))


# -- across processes ----------------------------------------------------------------------------------

@pytest.mark.slow    # a zenoh listener process
def test_stream_received_by_another_process_matches_what_was_published():
    endpoint = free_endpoint()
    rng = np.random.default_rng(42)
    published: dict[tuple[str, int], tuple[float, list]] = {}
    frames_per_topic = 3
    with TelemetryPublisher(1, listen=(endpoint,)) as pub:
        listener = start_listener(endpoint, "rov/1/**", frames_per_topic * len(TOPICS))
        try:
            wait_for(lambda: all(pub.has_subscribers(t.name) for t in TOPICS), what="the listener's subscription")
            for k in range(frames_per_topic):
                for t in TOPICS:
                    time_s = 10.0 + k  # one second apart: no topic's rate limit drops any
                    values = sample_values(t, rng)
                    assert pub.publish(t.name, time_s, values)
                    published[(pub.key(t.name), k)] = (time_s, values)
        finally:
            received = finish_listener(listener)
    assert len(received) == len(published)
    for record in received:
        assert "error" not in record, record
        time_s, values = published[(record["key"], record["seq"])]
        t = topic(record["key"].split("/", 2)[2])
        assert record["version"] == 1 and record["schema_id"] == t.schema_id
        assert record["time_s"] == time_s
        numbers = values[:-1] if t.text else values
        assert record["values"] == numbers  # bit-exact float64, through JSON's repr
        assert record["text"] == (values[-1] if t.text else "")
        i = 0
        for f in t.fields:  # the ground decoder's names land on the right values
            size = N_THRUSTERS if f.size == VARIABLE else f.size
            got = record["fields"][f.name]
            assert (got if size > 1 else [got]) == numbers[i:i + size], f"{t.name}.{f.name}"
            i += size


def test_two_vehicles_on_one_network_do_not_mix():
    endpoint = free_endpoint()
    n = 5
    with TelemetryPublisher(1, listen=(endpoint,)) as one, \
            TelemetryPublisher(2, listen=(), connect=(endpoint,)) as two:
        listeners = {sysid: start_listener(endpoint, f"rov/{sysid}/**", n) for sysid in (1, 2)}
        try:
            for pub in (one, two):
                wait_for(lambda: pub.has_subscribers("sensors/pressure"), what=f"subscriber of sysid {pub.sysid}")
            for k in range(n):
                one.publish("sensors/pressure", k, [100_000.0 + k, 1.0])
                two.publish("sensors/pressure", k, [200_000.0 + k, 2.0])
        finally:
            received = {sysid: finish_listener(proc) for sysid, proc in listeners.items()}
    for sysid, records in received.items():
        assert [r["key"] for r in records] == [f"rov/{sysid}/sensors/pressure"] * n
        assert [r["values"] for r in records] == [[sysid * 100_000.0 + k, float(sysid)] for k in range(n)]
        assert [r["seq"] for r in records] == list(range(n))


@pytest.mark.slow    # a zenoh listener process
def test_listener_process_refuses_another_version():
    endpoint = free_endpoint()
    with TelemetryPublisher(1, listen=(endpoint,)) as pub:
        listener = start_listener(endpoint, "rov/1/**", 1)
        try:
            wait_for(lambda: pub.has_subscribers("estimate"), what="the listener's subscription")
            payload = bytearray(FrameWriter(topic("estimate")).encode(1.0, 0, np.zeros(32)))
            payload[4] = 2  # a frame from a future vehicle, put on the vehicle's own session
            pub._session.put(pub.key("estimate"), bytes(payload))
        finally:
            received = finish_listener(listener)
    assert received == [{"key": "rov/1/estimate", "error": "telemetry version 2, this decoder reads version 1"}]


def test_ground_subscribe_helper_delivers_named_fields():
    endpoint = free_endpoint()
    got: list[gcs.Message] = []
    with TelemetryPublisher(7, listen=(endpoint,)) as pub:
        with gcs.subscribe(7, endpoint, got.append, topics="status") as sub:
            wait_for(lambda: pub.has_subscribers("status"), what="the helper's subscription")
            assert pub.publish("status", 3.0, [4, 1, 4, 0b10001, 15.2, 6.5, 80.0])
            assert not pub.has_subscribers("estimate")  # the helper only asked for status
            wait_for(lambda: got, what="the status frame")
        assert sub.received == 1 and sub.errors == 0
    message = got[0]
    assert message.topic == "status" and message.time_s == 3.0 and message.seq == 0
    assert message.fields == {"mode": 4, "armed": True, "system_status": 4, "failsafe": 17,
                              "battery_voltage_v": 15.2, "battery_current_a": 6.5, "battery_remaining": 80.0}


_EXIT_SCRIPT = """
import sys
from autopilot.telemetry import TelemetryPublisher
from gcs_tools.telemetry import subscribe
pub = TelemetryPublisher(1, listen=({endpoint!r},))
sub = subscribe(1, {endpoint!r}, lambda m: None)
pub.publish("sensors/leak", 0.0, [0])
if {close}:
    sub.close()
    pub.close()
print("done", flush=True)
"""


@pytest.mark.slow    # a Python subprocess with a zenoh session
@pytest.mark.parametrize("close", [True, False], ids=["closed", "forgotten"])
def test_sessions_let_the_interpreter_exit(close):
    # A zenoh subscriber left open keeps the interpreter alive at exit; close() (or the atexit hook
    # when the caller forgot) must release it.
    script = _EXIT_SCRIPT.format(endpoint=free_endpoint(), close=close)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=30, cwd=ROOT)
    assert proc.returncode == 0 and proc.stdout.strip() == "done", proc.stderr


_BACKLOG_SCRIPT = """
import time
from autopilot.telemetry import TelemetryPublisher
from gcs_tools.telemetry import subscribe
pub = TelemetryPublisher(1, listen=({endpoint!r},))
seen = [0]
def slow(m):                       # ~1 ms of work per frame, as a loaded recorder: a backlog of seconds
    end = time.perf_counter() + 1e-3
    while time.perf_counter() < end:
        pass
    seen[0] += 1
sub = subscribe(1, {endpoint!r}, slow, topics="sensors/leak")
deadline = time.monotonic() + 20
while not pub.has_subscribers("sensors/leak") and time.monotonic() < deadline:
    time.sleep(0.05)
sent = sum(pub.publish("sensors/leak", 0.2 * k, [0]) for k in range(4000))
time.sleep(0.3)
sub.close()
at_close = seen[0]
time.sleep(0.5)
print(sent, at_close, seen[0], flush=True)
pub.close()
"""


@pytest.mark.slow    # a Python subprocess with two zenoh sessions
def test_closing_with_a_backlog_delivers_it_and_the_process_exits_cleanly():
    # close() lets the callback finish the frames already queued before it returns: a drain thread still at
    # work when the interpreter finalizes is killed inside zenoh's receive and the process aborts (SIGABRT,
    # "FATAL: exception not rethrown"), as `rov-gcs record` once did on SIGINT under load.
    proc = subprocess.run([sys.executable, "-c", _BACKLOG_SCRIPT.format(endpoint=free_endpoint())],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    sent, at_close, later = (int(x) for x in proc.stdout.split())
    assert later == at_close                      # no callback after close() returned
    assert at_close >= 0.95 * sent and sent > 3000, (sent, at_close)


def test_sample_batch_hook_attached_only_while_a_sensor_topic_has_a_subscriber():
    """The sensor topics are fed by a sample *batch* hook (the samples of the steps up to each tick together),
    attached only while someone listens to a sensors/ topic; never a per-sample hook, which would make the
    vehicle stop its plant at every sensor sample. The listener then receives the samples."""
    from sim.sitl import SimulatedVehicle
    from sim.sitl.telemetry import attach_telemetry
    endpoint = free_endpoint()
    v = SimulatedVehicle()
    close = attach_telemetry(v, listen=(endpoint,))
    try:
        v.run(2.0)
        assert v.sample_batch_hooks == [] and v.sample_hooks == [] and len(v.control_hooks) == 1   # nobody listens
        listener = start_listener(endpoint, "rov/1/sensors/pressure", 5)
        attached = []
        try:
            deadline = time.monotonic() + 20.0
            while listener.poll() is None and time.monotonic() < deadline:
                v.run(0.02)           # a tick at a time: it attaches at the tick after zenoh reports the subscriber
                attached.append(len(v.sample_batch_hooks))
                assert v.sample_hooks == []
        finally:
            received = finish_listener(listener)     # it leaves after 5 samples (20 Hz: within 0.25 s of attaching)
        assert 1 in attached and set(attached) <= {0, 1}
        assert len(received) >= 5 and all(r["key"] == "rov/1/sensors/pressure" for r in received)
        assert all(r["time_s"] > 2.0 for r in received)
        times = [r["time_s"] for r in received]
        assert times == sorted(times) and len(set(times)) == len(times)     # each sample once, in time order
        deadline = time.monotonic() + 20.0
        while v.sample_batch_hooks and time.monotonic() < deadline:
            v.run(0.02)                                           # the listener has gone: the hook comes off
        assert v.sample_batch_hooks == [] and v.sample_hooks == []
    finally:
        close()
    assert v.sample_batch_hooks == [] and v.sample_hooks == [] and v.control_hooks == []


def test_a_sample_batch_hook_changes_nothing_in_the_run():
    """Watching the samples in batches leaves the plant's stepping as it is: the same seed gives the same
    truth with and without a batch hook, bit for bit, and the hook sees every sample the autopilot got once."""
    from sim.sitl import SimulatedVehicle
    plain, watched = SimulatedVehicle(seed=3), SimulatedVehicle(seed=3)
    seen = []
    watched.sample_batch_hooks.append(lambda veh, batch: seen.extend(batch))
    for v in (plain, watched):
        v.run(3.0)
        v.arm()
        v.set_mode("GUIDED")
        v.set_target(position=(1.0, 0.5, 1.0), yaw=0.3)
        v.run(4.0)
    np.testing.assert_array_equal(plain.truth.eta, watched.truth.eta)
    np.testing.assert_array_equal(plain.estimate.eta, watched.estimate.eta)
    imu = [s.t for s in seen if type(s).__name__ == "ImuSample"]
    assert len(imu) == pytest.approx(7.0 * 50, abs=2) and imu == sorted(imu)


@pytest.mark.parametrize("speedup, bundles", [(1.0, 20), (10.0, 10), (math.inf, 2)])
def test_bundles_are_put_per_simulated_period_and_at_most_every_20_ms_of_wall_time(speedup, bundles):
    """2 s of 50 Hz frames flushed at each tick, on a clock the test moves as a vehicle at `speedup` would: a bundle
    per 0.1 s of simulated time at real time, per 20 ms of wall time (0.2 s simulated) at 10x, per simulated second
    when the wall clock stands still (--speedup max); every frame put, in order."""
    from autopilot.telemetry.encoding import decode, split_bundle
    from autopilot.telemetry.publisher import BUNDLE_MAX_S, BUNDLE_MIN_WALL_S, BUNDLE_PERIOD_S
    assert (BUNDLE_PERIOD_S, BUNDLE_MIN_WALL_S, BUNDLE_MAX_S) == (0.1, 0.02, 1.0)     # the cases' arithmetic
    now = [0.0]
    with TelemetryPublisher(1, listen=(free_endpoint(),), clock=lambda: now[0]) as pub:
        pub.route(set(), True)
        bundle_pub, payloads = pub._bundle_pub, []
        pub._bundle_pub = type("Tap", (), {"put": lambda self, b: (payloads.append(b), bundle_pub.put(b))})()
        for k in range(101):
            t = 0.02 * k
            now[0] = 0.0 if math.isinf(speedup) else t / speedup
            pub.publish("sensors/pressure", t, [float(k), 0.0])
            pub.flush(t)
        assert pub.bundles_sent == bundles
        pub.flush()                                     # what close() puts: the frames since the last bundle
        pub._bundle_pub = bundle_pub
    seqs = [decode(f).seq for b in payloads for f in split_bundle(b)]
    assert seqs == list(range(101))


def test_a_bundle_subscriber_gets_every_topic_in_one_put_per_bundle_period():
    """rov-gcs record and view subscribe to the bundle key: the vehicle then puts one bundle per BUNDLE_PERIOD_S of
    simulated time or more (five control ticks or more; plus the events on their key) instead of one frame per
    topic, and the frames in it are the topics' own, every sequence number in order."""
    from autopilot.telemetry.publisher import BUNDLE_MAX_S, BUNDLE_PERIOD_S
    from sim.sitl import SimulatedVehicle
    from sim.sitl.telemetry import attach_telemetry
    endpoint = free_endpoint()
    v = SimulatedVehicle()
    close = attach_telemetry(v, listen=(endpoint,))
    got: list = []
    sub = gcs.subscribe(1, endpoint, got.append, bundle=True)
    try:
        pub = next(h.__self__.pub for h in v.control_hooks)
        deadline = time.monotonic() + 20.0
        while not pub.bundle_has_subscribers() and time.monotonic() < deadline:
            time.sleep(0.05)
        v.run(1.0)                                          # the vehicle notices the bundle subscriber
        puts0, bundles0, frames0 = pub.puts, pub.bundles_sent, sum(st.sent for st in pub.stats.values())
        v.run(4.0)                                          # 200 ticks
        puts, bundles = pub.puts - puts0, pub.bundles_sent - bundles0
        frames = sum(st.sent for st in pub.stats.values()) - frames0
        pub.flush()             # the frames since the last bundle (a running vehicle puts them within 20 ms)
        deadline = time.monotonic() + 20.0
        while not any(m.topic == "truth" and m.time_s >= v.time_s - 0.05 for m in got[-40:]) \
                and time.monotonic() < deadline:
            time.sleep(0.1)                                 # the last bundle has arrived
    finally:
        sub.close()
        close()
    # in process, unpaced: a bundle per BUNDLE_PERIOD_S of simulated time at the least, per BUNDLE_MAX_S at the most
    assert 4.0 / BUNDLE_MAX_S - 1 <= bundles <= 4.0 / BUNDLE_PERIOD_S + 1 and puts <= bundles + 10   # events: own key
    assert frames > 12 * 200                                                   # ~14 frames a tick, 200 ticks
    by_topic: dict = {}
    for m in got:
        by_topic.setdefault(m.topic, []).append(m.seq)
    assert set(by_topic) >= {"truth", "estimate", "innovations", "control/z", "thrusters", "status", "sensors/imu",
                             "sensors/pressure"}
    for topic, seqs in by_topic.items():
        assert seqs == list(range(seqs[0], seqs[0] + len(seqs))), topic       # none lost, none twice, in order
    assert sub.errors == 0 and not sub.fell_back


def test_a_bundle_subscriber_falls_back_to_every_key_for_a_vehicle_without_bundles():
    endpoint = free_endpoint()
    got: list = []
    with TelemetryPublisher(1, listen=(endpoint,)) as pub:
        sub = gcs.subscribe(1, endpoint, got.append, bundle=True)
        try:
            deadline = time.monotonic() + 30.0
            k = 0
            while not any(m.topic == "sensors/leak" for m in got) and time.monotonic() < deadline:
                pub.publish("status", 0.1 * k, [0, 0, 3, 0, 16.0, 0.5, 90.0])     # status, never a bundle
                pub.publish("sensors/leak", 0.1 * k, [0])
                k += 1
                time.sleep(0.1)
        finally:
            sub.close()
    assert sub.fell_back and any(m.topic == "sensors/leak" for m in got)


def test_bundles_round_trip_through_both_decoders_and_bad_ones_are_refused():
    from autopilot.telemetry.encoding import encode_bundle, split_bundle
    rng = np.random.default_rng(2)
    frames = []
    for t in TOPICS:
        values = sample_values(t, rng)
        frames.append(FrameWriter(t).encode(1.5, 7, values[:-1], values[-1]) if t.text
                      else FrameWriter(t).encode(1.5, 7, values))
    payload = encode_bundle(frames)
    assert split_bundle(payload) == frames == gcs.split_bundle(payload)
    for bad in (payload[:-1], payload + b"x", b"ROVX" + payload[4:], payload[:4] + b"\x02" + payload[5:], b"RO"):
        with pytest.raises(TelemetryFormatError):
            split_bundle(bad)
        with pytest.raises(gcs.TelemetryDecodeError):
            gcs.split_bundle(bad)
