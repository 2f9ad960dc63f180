"""ALT_HOLD takes a depth from SET_POSITION_TARGET_GLOBAL_INT with only z, as ArduSub (BlueOS sends it this way)."""
from __future__ import annotations

from pymavlink import mavutil

from tests.mavlink_fixtures import command, gcs, hello, running_vehicle, wait_for

M = mavutil.mavlink
ONLY_Z = 0b0000_1101_1111_1011 | (1 << 10) | (1 << 11)      # x, y, velocities, accelerations, yaw ignored


def test_alt_hold_depth_target_over_mavlink():
    with running_vehicle(speedup=20.0, eta=[0, 0, 2.0, 0, 0, 0]) as rv:
        url = f"udpout:127.0.0.1:{rv.port()}"
        with gcs(url) as conn:
            hello(conn)
            assert wait_for(conn, "EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_ATTITUDE, timeout=20)
            assert command(conn, M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 2).result == 0
            assert command(conn, M.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == 0
            for alt in (1.0, -3.5):                       # above the surface: refused; 3.5 m down: taken
                conn.mav.set_position_target_global_int_send(0, conn.target_system, 1,
                                                             M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, ONLY_Z,
                                                             0, 0, alt, 0, 0, 0, 0, 0, 0, 0, 0)
            held = wait_for(conn, "POSITION_TARGET_LOCAL_NED", lambda m: abs(m.z - 3.5) < 1e-3, timeout=5)
            assert held is not None
            arrived = wait_for(conn, "GLOBAL_POSITION_INT", lambda m: abs(m.relative_alt / 1000.0 + 3.5) < 0.1,
                               timeout=30)
            assert arrived is not None
            with rv.lock:
                assert rv.vehicle.mode == "ALT_HOLD"
                assert abs(rv.vehicle.truth.eta[2] - 3.5) < 0.15


def test_a_depth_alone_outside_alt_hold_is_refused_naming_the_mode():
    with running_vehicle(speedup=20.0, eta=[0, 0, 2.0, 0, 0, 0]) as rv:
        with gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
            hello(conn)
            conn.mav.set_position_target_global_int_send(0, conn.target_system, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                                         ONLY_Z, 0, 0, -3.0, 0, 0, 0, 0, 0, 0, 0, 0)
            said = wait_for(conn, "STATUSTEXT", lambda m: "position target refused" in m.text, timeout=10)
            assert said is not None and said.text == "position target refused: depth needs ALT_HOLD", said
            with rv.lock:
                assert rv.vehicle.mode == "MANUAL"
