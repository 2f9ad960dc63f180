"""End to end with pymavlink as the ground station: a SimulatedVehicle and its MavlinkEndpoint run in a
thread at a speedup; the tests talk to it over real sockets on 127.0.0.1 ephemeral ports."""
from __future__ import annotations

import hashlib
import math
import statistics
import socket
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v10 import ardupilotmega as mavlink1

from tests.mavlink_fixtures import command, fetch_params, gcs, hello, running_vehicle, wait_for

M = mavutil.mavlink
KEY = hashlib.sha256(b"rov signing test").digest()
# Flights run fast but not at the CPU's limit: the GCS heartbeat comes every ~20 ms of wall time, 1 s simulated at
# 50x, well inside FS_GCS_TIMEOUT (5 s); at full speed (over 200x) a busy machine would let it lapse.
FLIGHT_SPEEDUP = 50.0


def udp_gcs(rv, i=0):
    return gcs(f"udpout:127.0.0.1:{rv.port(i)}")


def ready(conn):
    """Wait until the EKF reports attitude, depth and horizontal position (arming and GUIDED need them)."""
    healthy = M.EKF_ATTITUDE | M.EKF_POS_VERT_ABS | M.EKF_POS_HORIZ_ABS
    assert wait_for(conn, "EKF_STATUS_REPORT", lambda m: m.flags & healthy == healthy, timeout=20)


def test_identity_heartbeat_modes_autopilot_version_and_timesync():
    with running_vehicle() as rv, udp_gcs(rv) as conn:
        hb = hello(conn)
        assert (hb.type, hb.autopilot) == (M.MAV_TYPE_SUBMARINE, M.MAV_AUTOPILOT_ARDUPILOTMEGA)
        assert hb.base_mode & M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and not hb.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED
        assert conn.flightmode == "MANUAL" and conn.mode_mapping()["ALT_HOLD"] == 2
        ack = command(conn, M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        assert ack.result == M.MAV_RESULT_ACCEPTED
        version = wait_for(conn, "AUTOPILOT_VERSION")
        for cap in (M.MAV_PROTOCOL_CAPABILITY_MISSION_INT, M.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
                    M.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT, M.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
                    M.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                    M.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED):
            assert version.capabilities & cap
        assert version.flight_sw_version >> 24 == 4
        assert command(conn, 31337).result == M.MAV_RESULT_UNSUPPORTED
        conn.mav.timesync_send(0, 123456789)
        ts = wait_for(conn, "TIMESYNC", lambda m: m.ts1 == 123456789)
        assert ts.tc1 > 0
        # timestamps are simulated time since boot
        while conn.recv_match(blocking=False) is not None:
            pass
        a = wait_for(conn, "ATTITUDE")
        assert abs(a.time_boot_ms / 1000.0 - rv.vehicle.time_s) < 2.0


def test_every_mode_and_arming_with_refusal_reasons():
    with running_vehicle(eta=[0, 0, 2.0, 0, 0, 0]) as rv, udp_gcs(rv) as conn:
        hello(conn)
        ready(conn)
        ack = command(conn, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3)   # AUTO, no mission
        assert ack.result == M.MAV_RESULT_FAILED
        assert wait_for(conn, "STATUSTEXT", lambda m: "AUTO" in m.text and m.severity <= M.MAV_SEVERITY_WARNING)
        assert command(conn, M.MAV_CMD_DO_SET_MODE, 0, 2).result == M.MAV_RESULT_UNSUPPORTED
        assert command(conn, M.MAV_CMD_DO_SET_MODE, 1, 55).result == M.MAV_RESULT_FAILED
        assert command(conn, M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_FAILED
        with rv.lock:
            rv.vehicle.plant.sensors["pressure"].inject("stop")
        assert wait_for(conn, "STATUSTEXT", lambda m: "Depth sensor error" in m.text)   # reading, not sleeping
        ack = command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == M.MAV_RESULT_FAILED
        assert wait_for(conn, "STATUSTEXT", lambda m: m.text.startswith("PreArm"))
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989).result == M.MAV_RESULT_ACCEPTED   # forced
        assert wait_for(conn, "HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
        with rv.lock:
            rv.vehicle.plant.sensors["pressure"].clear_fault()
        ready(conn)
        for name, number in conn.mode_mapping().items():
            if name == "AUTO":
                continue
            conn.set_mode(number)           # pymavlink sends DO_SET_MODE
            ack = wait_for(conn, "COMMAND_ACK", lambda m: m.command == M.MAV_CMD_DO_SET_MODE)
            assert ack.result == M.MAV_RESULT_ACCEPTED, (name, wait_for(conn, "STATUSTEXT", timeout=1))
            assert wait_for(conn, "HEARTBEAT", lambda m: m.custom_mode == number), name
        # the SET_MODE message works too, acknowledged as command 11 like ArduPilot
        conn.mav.set_mode_send(conn.target_system, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0)
        assert wait_for(conn, "COMMAND_ACK", lambda m: m.command == M.MAVLINK_MSG_ID_SET_MODE).result == 0
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == M.MAV_RESULT_ACCEPTED
        assert wait_for(conn, "HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)


def test_parameters_complete_echoed_on_every_link_and_persisted_across_reboot(tmp_path):
    urls = ["udpin:127.0.0.1:0", "tcpin:127.0.0.1:0"]
    with running_vehicle(urls, store=tmp_path / "store") as rv, udp_gcs(rv, 0) as a, \
            gcs(f"tcp:127.0.0.1:{rv.port(1)}") as b:
        hello(a), hello(b)
        got = fetch_params(a)
        n = len(rv.vehicle.params)
        assert sorted(got) == list(range(n)) and {m.param_count for m in got.values()} == {n}
        names = {m.param_id: m for m in got.values()}
        assert names["FS_GCS_ENABLE"].param_type == M.MAV_PARAM_TYPE_INT8
        boots = names["STAT_BOOTCNT"].param_value
        sw_type = names["SYSID_SW_TYPE"].param_value
        a.param_set_send("FS_GCS_TIMEOUT", 7.0)
        for conn in (a, b):        # the echo reaches every link
            assert wait_for(conn, "PARAM_VALUE", lambda m: m.param_id == "FS_GCS_TIMEOUT" and m.param_value == 7.0)
        a.param_set_send("SYSID_SW_TYPE", 1.0, M.MAV_PARAM_TYPE_INT8)     # read-only
        assert wait_for(a, "STATUSTEXT", lambda m: "SYSID_SW_TYPE" in m.text)
        a.param_set_send("FS_GCS_TIMEOUT", float("nan"))
        a.param_set_send("NO_SUCH_PARAM", 1.0)
        assert command(a, M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1).result == M.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 10
        while rv.vehicle.params["STAT_BOOTCNT"] == boots and time.monotonic() < deadline:
            time.sleep(0.05)
        hello(a)
        a.param_fetch_one("FS_GCS_TIMEOUT")
        assert wait_for(a, "PARAM_VALUE", lambda m: m.param_id == "FS_GCS_TIMEOUT").param_value == 7.0
        a.param_fetch_one("STAT_BOOTCNT")
        assert wait_for(a, "PARAM_VALUE", lambda m: m.param_id == "STAT_BOOTCNT").param_value == boots + 1
        assert rv.vehicle.params["SYSID_SW_TYPE"] == sw_type


def upload(conn, items, timeout=10.0):
    """Answer the vehicle's MISSION_REQUEST_INTs; return the final MISSION_ACK."""
    conn.mav.mission_count_send(conn.target_system, conn.target_component, len(items), 0)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        m = conn.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.get_type() == "MISSION_ACK":
            return m
        conn.mav.send(items[m.seq])
    return None


def download(conn, timeout=10.0):
    conn.mav.mission_request_list_send(conn.target_system, conn.target_component, 0)
    count = wait_for(conn, "MISSION_COUNT", timeout=timeout).count
    out = []
    for seq in range(count):
        conn.mav.mission_request_int_send(conn.target_system, conn.target_component, seq, 0)
        out.append(wait_for(conn, "MISSION_ITEM_INT", lambda m, s=seq: m.seq == s, timeout=timeout))
    conn.mav.mission_ack_send(conn.target_system, conn.target_component, 0, 0)
    return out


def nav(seq, frame, cmd, x, y, z, p1=0.0, p2=0.0, p3=0.0, p4=0.0):
    return M.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, p1, p2, p3, p4, x, y, z)


def test_mission_round_trip_then_auto_waypoints_and_helix_flown_to_completion():
    home = nav(0, M.MAV_FRAME_GLOBAL_INT, M.MAV_CMD_NAV_WAYPOINT, 0, 0, 0.0)
    local = M.MAV_FRAME_LOCAL_NED
    items = [home,
             nav(1, local, M.MAV_CMD_NAV_WAYPOINT, 15000, 0, 1.5),              # 1.5 m north, 1.5 m deep
             nav(2, local, M.MAV_CMD_NAV_WAYPOINT, 15000, 10000, 1.5),
             nav(3, local, M.MAV_CMD_NAV_LOITER_TURNS, 15000, 20000, 2.5, p1=1.0, p3=1.0)]  # helix r=1 m
    with running_vehicle(speedup=FLIGHT_SPEEDUP, eta=[0, 0, 1.0, 0, 0, 0]) as rv, udp_gcs(rv) as conn:
        hello(conn)
        ready(conn)
        ack = upload(conn, items)
        assert ack is not None and ack.type == M.MAV_MISSION_ACCEPTED
        back = download(conn)
        for sent, got in zip(items[1:], back[1:]):
            assert (got.seq, got.frame, got.command, got.x, got.y, got.z, got.param1, got.param3) == \
                (sent.seq, sent.frame, sent.command, sent.x, sent.y, sent.z, sent.param1, sent.param3)
        assert len(back) == len(items)
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        assert command(conn, M.MAV_CMD_MISSION_START).result == M.MAV_RESULT_ACCEPTED
        reached = set()
        texts = set()
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and 3 not in reached:
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            m = conn.recv_match(type=["MISSION_ITEM_REACHED", "STATUSTEXT"], blocking=True, timeout=0.02)
            if m is None:
                continue
            if m.get_type() == "MISSION_ITEM_REACHED":
                reached.add(m.seq)
            else:
                texts.add(m.text)
        assert reached >= {1, 2, 3}, (texts, rv.vehicle.mode, rv.vehicle.time_s, rv.vehicle.mission.current)
        assert {"Reached command #1", "Reached command #2", "Reached command #3"} <= texts
        pos = wait_for(conn, "LOCAL_POSITION_NED")
        assert math.hypot(pos.x - 1.5, pos.y - 2.0) < 1.6 and abs(pos.z - 2.5) < 0.5


def test_guided_position_and_attitude_targets_are_reached():
    with running_vehicle(speedup=FLIGHT_SPEEDUP, eta=[0, 0, 2.0, 0, 0, 0]) as rv, udp_gcs(rv) as conn:
        hello(conn)
        ready(conn)
        conn.set_mode("GUIDED")
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        pos_only = 0b110111111000
        target = (2.0, 1.0, 3.0)

        def near(m):
            conn.mav.set_position_target_local_ned_send(0, 1, 1, M.MAV_FRAME_LOCAL_NED, pos_only, *target,
                                                        0, 0, 0, 0, 0, 0, 0, 0)
            return math.dist((m.x, m.y, m.z), target) < 0.3
        assert wait_for(conn, "LOCAL_POSITION_NED", near, timeout=60)
        q = [math.cos(0.4), 0.0, 0.0, math.sin(0.4)]        # yaw 0.8 rad
        conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, q, 0, 0, 0, 0.5)

        def turned(m):
            conn.mav.set_attitude_target_send(0, 1, 1, 0b00000111, q, 0, 0, 0, 0.5)
            return abs(m.yaw - 0.8) < 0.05
        assert wait_for(conn, "ATTITUDE", turned, timeout=60)


def test_alt_hold_holds_depth_and_gcs_loss_failsafe_disarms():
    with running_vehicle(speedup=FLIGHT_SPEEDUP, eta=[0, 0, 3.0, 0, 0, 0]) as rv, udp_gcs(rv) as conn:
        hello(conn)
        ready(conn)
        conn.set_mode("ALT_HOLD")
        assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == M.MAV_RESULT_ACCEPTED
        start = wait_for(conn, "GLOBAL_POSITION_INT").time_boot_ms
        depths = []
        while True:
            m = wait_for(conn, "GLOBAL_POSITION_INT")
            depths.append(-m.relative_alt / 1000.0)
            if m.time_boot_ms - start > 20_000:
                break
        # held near the depth it had when armed: it drifts while disarmed, for as long as the GCS took to arm it
        held = depths[len(depths) // 4:]
        assert abs(statistics.median(held) - 3.0) < 0.5 and max(held) - min(held) < 0.1
        # stop the GCS heartbeat: after FS_GCS_TIMEOUT (simulated) the vehicle disarms (FS_GCS_ENABLE 2)
        text = wait_for(conn, "STATUSTEXT", lambda m: "GCS" in m.text.upper(), timeout=30, heartbeat=False)
        assert text is not None
        assert wait_for(conn, "HEARTBEAT", lambda m: not m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED,
                        timeout=10, heartbeat=False)


def test_message_intervals_and_data_stream_requests_on_simulated_time():
    with running_vehicle() as rv, udp_gcs(rv) as conn:
        hello(conn)
        assert command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, 40_000).result == 0
        command(conn, M.MAV_CMD_GET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE)
        assert wait_for(conn, "MESSAGE_INTERVAL", lambda m: m.message_id == M.MAVLINK_MSG_ID_ATTITUDE).interval_us == 40_000
        times = [wait_for(conn, "ATTITUDE").time_boot_ms for _ in range(3)]
        while times[-1] - times[2] < 20_000:
            times.append(wait_for(conn, "ATTITUDE").time_boot_ms)
        rate = (len(times) - 3) / ((times[-1] - times[2]) / 1000.0)
        assert rate == pytest.approx(25.0, rel=0.02)
        assert command(conn, M.MAV_CMD_SET_MESSAGE_INTERVAL, M.MAVLINK_MSG_ID_ATTITUDE, float("nan")).result \
            == M.MAV_RESULT_DENIED
        conn.mav.request_data_stream_send(conn.target_system, 1, M.MAV_DATA_STREAM_ALL, 0, 0)
        time.sleep(0.3)
        while conn.recv_match(blocking=False) is not None:
            pass
        assert wait_for(conn, "ATTITUDE", timeout=1.0) is None
        assert wait_for(conn, "HEARTBEAT", timeout=3.0) is not None      # the heartbeat is in no group


def test_several_links_at_once_and_a_mavlink1_peer_answered_in_mavlink1():
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", 0))
    listener.settimeout(5)
    v1 = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    v1.bind(("127.0.0.1", 0))
    v1.settimeout(5)
    urls = ["udpin:127.0.0.1:0", f"udpout:127.0.0.1:{listener.getsockname()[1]}", "tcpin:127.0.0.1:0"]
    try:
        with running_vehicle(urls) as rv, udp_gcs(rv, 0) as a, gcs(f"tcp:127.0.0.1:{rv.port(2)}") as c:
            hello(a), hello(c)
            ready(a)
            data = listener.recv(65535)                 # udpout sends without being spoken to
            assert data[0] == 0xFD
            class Out:
                def write(self, b):
                    self.b = bytes(b)
            out = Out()
            mav = mavlink1.MAVLink(out, 254, 190)
            mav.heartbeat_send(6, 8, 0, 0, 0)
            v1.sendto(out.b, ("127.0.0.1", rv.port(0)))
            reply = v1.recv(65535)
            assert reply[0] == 0xFE
            assert command(a, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == M.MAV_RESULT_ACCEPTED
            assert wait_for(c, "HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
    finally:
        listener.close(), v1.close()


def test_signing_refuses_unsigned_and_replayed_commands_while_telemetry_flows():
    with running_vehicle(signing_key=KEY.hex().encode()) as rv, udp_gcs(rv) as plain, udp_gcs(rv) as signed:
        hello(plain)                                    # telemetry reaches an unsigned GCS
        ready(plain)
        signed.setup_signing(KEY, sign_outgoing=True)
        hello(signed)
        ack = command(plain, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
        assert ack.result == M.MAV_RESULT_DENIED and not rv.vehicle.armed
        plain.param_set_send("FS_GCS_TIMEOUT", 9.0)
        time.sleep(0.3)
        assert rv.vehicle.params["FS_GCS_TIMEOUT"] == 5.0
        captured = []
        signed.mav.send_callback = None
        orig = signed.write

        def tap(buf):
            captured.append(bytes(buf))
            orig(buf)
        signed.write = tap
        signed.param_set_send("FS_GCS_TIMEOUT", 8.0)
        signed.write = orig
        assert wait_for(signed, "PARAM_VALUE", lambda m: m.param_id == "FS_GCS_TIMEOUT" and m.param_value == 8.0)
        signed.param_set_send("FS_GCS_TIMEOUT", 6.0)
        assert wait_for(signed, "PARAM_VALUE", lambda m: m.param_value == 6.0)
        signed.write(captured[-1])                      # replay the 8.0 frame
        time.sleep(0.3)
        assert rv.vehicle.params["FS_GCS_TIMEOUT"] == 6.0
        assert command(signed, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196).result == M.MAV_RESULT_ACCEPTED
        assert sum(link.stats.replays for link in rv.endpoint.links) >= 1
