"""Two vehicles side by side (different sysids and ports), and PREFLIGHT_STORAGE with ArduSub's rule."""
from __future__ import annotations

from pymavlink import mavutil

from tests.mavlink_fixtures import command, gcs, hello, running_vehicle, wait_for

M = mavutil.mavlink


def test_two_vehicles_with_their_own_sysids_and_ports_stay_apart(tmp_path):
    with running_vehicle(store=tmp_path / "a", param_values={"MAV_SYSID": 1, "FS_GCS_ENABLE": 0}) as a, \
            running_vehicle(store=tmp_path / "b", param_values={"MAV_SYSID": 2, "FS_GCS_ENABLE": 0}) as b:
        with gcs(f"udpout:127.0.0.1:{a.port()}") as ga, gcs(f"udpout:127.0.0.1:{b.port()}") as gb:
            assert hello(ga).get_srcSystem() == 1
            assert hello(gb).get_srcSystem() == 2
            assert wait_for(gb, "EKF_STATUS_REPORT", lambda m: m.flags & M.EKF_ATTITUDE, timeout=20)
            assert command(gb, M.MAV_CMD_COMPONENT_ARM_DISARM, 1, 2989).result == M.MAV_RESULT_ACCEPTED
            # A command for system 2 sent to vehicle 1's port is not for it: ignored, nothing armed.
            ga.mav.command_long_send(2, 1, M.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 2989, 0, 0, 0, 0, 0)
            assert wait_for(ga, "COMMAND_ACK", timeout=1.0) is None
            assert wait_for(gb, "HEARTBEAT", lambda m: m.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
            with a.lock, b.lock:
                assert not a.vehicle.armed and b.vehicle.armed


def test_preflight_storage_follows_ardusub(tmp_path):
    with running_vehicle(store=tmp_path / "s") as rv:
        with gcs(f"udpout:127.0.0.1:{rv.port()}") as conn:
            hello(conn)
            with rv.lock:
                rv.vehicle.params["FS_GCS_TIMEOUT"] = 9.0
            assert command(conn, M.MAV_CMD_PREFLIGHT_STORAGE, 1).result == M.MAV_RESULT_FAILED   # write: implicit
            with rv.lock:
                assert rv.vehicle.params["FS_GCS_TIMEOUT"] == 9.0
            assert command(conn, M.MAV_CMD_PREFLIGHT_STORAGE, 2).result == M.MAV_RESULT_ACCEPTED  # reset defaults
            with rv.lock:
                assert rv.vehicle.params["FS_GCS_TIMEOUT"] == rv.vehicle.params.definition("FS_GCS_TIMEOUT").default
