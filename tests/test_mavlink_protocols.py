"""The endpoint's protocol pieces on real Params and a real Mission, without sockets: stream intervals on
simulated time, the parameter protocol, MAVFTP's param.pck (decoded by MAVProxy's own decoder), and the
mission protocol's upload / download / retry / timeout."""
from __future__ import annotations

import math
import struct

import pytest
from MAVProxy.modules.lib import param_ftp
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink import ftp
from autopilot.mavlink.mission_protocol import MissionProtocol, item_from_message, message_from_item
from autopilot.mavlink.param_protocol import ParamProtocol
from autopilot.mavlink.streams import StreamScheduler
from autopilot.autopilot import Autopilot
from autopilot.mavlink import messages
from autopilot.mavlink.messages import BUILDERS
from autopilot.mission import Mission, MissionItem
from autopilot.params import Params, registry

M = mavlink
ATT, BATT, HB = M.MAVLINK_MSG_ID_ATTITUDE, M.MAVLINK_MSG_ID_BATTERY_STATUS, M.MAVLINK_MSG_ID_HEARTBEAT


def count_due(sched, t0, t1, dt):
    counts: dict[int, int] = {}
    n = int(round((t1 - t0) / dt))
    for i in range(n):
        for mid in sched.due(t0 + i * dt):
            counts[mid] = counts.get(mid, 0) + 1
    return counts


# ---- streams -----------------------------------------------------------------------------------------
def test_default_rates_are_ardusubs_on_simulated_time_whatever_the_poll_period():
    for dt in (0.02, 0.0071, 0.05):
        counts = count_due(StreamScheduler(BUILDERS), 0.0, 100.0, dt)
        assert counts[HB] == pytest.approx(100, abs=1)
        assert counts[ATT] == pytest.approx(1000, abs=1)
        assert counts[BATT] == pytest.approx(300, abs=1)
        assert counts[M.MAVLINK_MSG_ID_SYS_STATUS] == pytest.approx(200, abs=1)


def test_set_message_interval_default_stop_and_refusals():
    s = StreamScheduler(BUILDERS)
    assert s.interval_us(ATT) == 100_000
    assert s.set_interval_us(ATT, 40_000, 0.0)           # 25 Hz
    assert count_due(s, 0.0, 10.0, 0.005)[ATT] == pytest.approx(250, abs=1)
    assert s.set_interval_us(ATT, -1, 10.0) and s.interval_us(ATT) == -1
    assert ATT not in count_due(s, 10.0, 12.0, 0.01)
    assert s.set_interval_us(ATT, 0, 12.0) and s.interval_us(ATT) == 100_000
    before = s.interval_us(BATT)
    for bad in (math.nan, math.inf, -5):
        assert not s.set_interval_us(BATT, bad, 0.0)
    assert not s.set_interval_us(9999, 1000, 0.0)        # a message we cannot build
    assert s.interval_us(BATT) == before


def test_request_data_stream_groups():
    s = StreamScheduler(BUILDERS)
    assert s.set_group_rate(M.MAV_DATA_STREAM_EXTRA1, 4.0, True, 0.0)
    assert s.interval_us(ATT) == 250_000 and s.interval_us(M.MAVLINK_MSG_ID_ATTITUDE_QUATERNION) == 250_000
    assert s.set_group_rate(M.MAV_DATA_STREAM_ALL, 0.0, False, 0.0)
    assert s.interval_us(BATT) == -1 and s.interval_us(ATT) == -1
    assert s.interval_us(HB) == 1_000_000                # the heartbeat is in no group
    assert not s.set_group_rate(77, 1.0, True, 0.0) and not s.set_group_rate(0, math.nan, True, 0.0)


def test_a_clock_that_goes_back_rebases_instead_of_going_silent():
    s = StreamScheduler(BUILDERS)
    count_due(s, 0.0, 50.0, 0.02)
    assert count_due(s, 0.0, 10.0, 0.02)[HB] == pytest.approx(10, abs=1)   # after a reboot


# ---- parameters ---------------------------------------------------------------------------------------
class Peer:
    closed = False


def param_set(name: str, value: float, ptype=M.MAV_PARAM_TYPE_REAL32):
    return M.MAVLink_param_set_message(1, 1, name.encode(), value, ptype)


def test_param_list_streams_every_index_in_bounded_batches():
    params, proto, peer = Params(), ParamProtocol(), Peer()
    proto.request_list(peer)
    batches = []
    while proto.streaming:
        batches.append(proto.pump(params, budget=50))
    got = [m for batch in batches for _, m in batch]
    assert max(len(b) for b in batches) <= 50
    assert [m.param_index for m in got] == list(range(len(params)))
    assert {m.param_count for m in got} == {len(params)}
    assert got[0].param_id == params.names()[0]


def test_param_set_conventions():
    params, proto = Params(), ParamProtocol()
    value, text = proto.set(params, param_set("FS_GCS_TIMEOUT", 7.5))
    assert text is None and value.param_value == 7.5 and params["FS_GCS_TIMEOUT"] == 7.5
    # integers keep their type and travel float-cast
    value, text = proto.set(params, param_set("FS_GCS_ENABLE", 3.0, M.MAV_PARAM_TYPE_INT8))
    assert params["FS_GCS_ENABLE"] == 3 and value.param_type == M.MAV_PARAM_TYPE_INT8 and value.param_value == 3.0
    # unknown names and NaN / inf: no reply, no change
    assert proto.set(params, param_set("NO_SUCH_PARAM", 1.0)) == (None, None)
    for bad in (math.nan, math.inf):
        assert proto.set(params, param_set("FS_GCS_TIMEOUT", bad)) == (None, None)
    assert params["FS_GCS_TIMEOUT"] == 7.5
    # read-only: unchanged value and a reason
    before = params["SYSID_SW_TYPE"]
    value, text = proto.set(params, param_set("SYSID_SW_TYPE", 3.0, M.MAV_PARAM_TYPE_INT8))
    assert value.param_value == before and "denied" in text[1] and params["SYSID_SW_TYPE"] == before
    # out of range and fractional integers: refused with the store's reason
    value, text = proto.set(params, param_set("FS_GCS_TIMEOUT", 1e6))
    assert value.param_value == 7.5 and "range" in text[1]
    value, text = proto.set(params, param_set("FS_GCS_ENABLE", 2.5))
    assert params["FS_GCS_ENABLE"] == 3 and text is not None


def test_param_read_by_index_and_name():
    params, proto = Params(), ParamProtocol()
    by_index = proto.request_read(params, M.MAVLink_param_request_read_message(1, 1, b"", 3))
    assert by_index.param_index == 3 and by_index.param_id == params.names()[3]
    by_name = proto.request_read(params, M.MAVLink_param_request_read_message(1, 1, b"MAV_SYSID", -1))
    assert by_name.param_value == 1.0 and by_name.param_index == params.index("MAV_SYSID")
    assert proto.request_read(params, M.MAVLink_param_request_read_message(1, 1, b"", 10**4)) is None
    assert proto.request_read(params, M.MAVLink_param_request_read_message(1, 1, b"NOPE", -1)) is None


# ---- MAVFTP -------------------------------------------------------------------------------------------
def ftp_request(opcode, seq=1, session=0, size=0, offset=0, data=b""):
    return ftp.HEADER.pack(seq, session, opcode, size or len(data), 0, 0, 0, offset) + data


def decode(reply):
    seq, session, opcode, size, req, burst, _, offset = ftp.HEADER.unpack_from(reply)
    return dict(seq=seq, opcode=opcode, size=size, req=req, burst=burst, offset=offset,
                data=reply[ftp.HEADER.size:ftp.HEADER.size + size])


def download(server, params, path=b"@PARAM/param.pck?withdefaults=1", burst_size=239):
    opened = decode(server.handle(ftp_request(ftp.OP_OPEN_FILE_RO, data=path), params)[0])
    assert opened["opcode"] == ftp.OP_ACK
    size = struct.unpack("<I", opened["data"])[0]
    content = bytearray()
    while True:
        replies = [decode(r) for r in server.handle(ftp_request(ftp.OP_BURST_READ_FILE, seq=2, size=burst_size,
                                                                offset=len(content)), params)]
        for r in replies:
            if r["opcode"] == ftp.OP_ACK:
                assert r["offset"] == len(content)
                content += r["data"]
        last = replies[-1]
        if last["opcode"] == ftp.OP_NAK or (last["burst"] and last["size"] < burst_size):
            break
    assert len(content) == size
    return bytes(content)


@pytest.mark.parametrize("burst_size", [239, 80, 7])
def test_param_pck_decodes_with_mavproxys_decoder(burst_size):
    params = Params()
    params["FS_GCS_TIMEOUT"] = 9.0
    data = download(ftp.FtpServer(), params, burst_size=burst_size)
    pdata = param_ftp.ftp_param_decode(data)
    assert pdata is not None and len(pdata.params) == len(params)
    values = {name.decode(): v for name, v, _ in pdata.params}
    defaults = {name.decode(): v for name, v, _ in pdata.defaults}
    for name in params.names():
        assert values[name] == pytest.approx(params[name], rel=1e-6)
        assert defaults[name] == pytest.approx(params.definition(name).default, rel=1e-6)
    assert values["FS_GCS_TIMEOUT"] == 9.0 and defaults["FS_GCS_TIMEOUT"] == 5.0


def test_ftp_refuses_everything_else_at_once():
    server, params = ftp.FtpServer(), Params()
    for request, error in ((ftp_request(ftp.OP_OPEN_FILE_RO, data=b"/etc/passwd"), ftp.ERR_FILE_NOT_FOUND),
                           (ftp_request(3, data=b"/"), ftp.ERR_UNKNOWN_COMMAND),          # list directory
                           (ftp_request(6, data=b"x"), ftp.ERR_UNKNOWN_COMMAND),          # create file
                           (ftp_request(ftp.OP_READ_FILE, session=9, size=10), ftp.ERR_INVALID_SESSION)):
        (reply,) = server.handle(request, params)
        r = decode(reply)
        assert r["opcode"] == ftp.OP_NAK and r["data"] == bytes([error]) and r["seq"] == 2
    assert server.handle(b"\x01\x02", params) == []


# ---- missions -----------------------------------------------------------------------------------------
class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def item_int(seq, north, east, down, gcs=(255, 190)):
    msg = message_from_item(MissionItem.waypoint_ned(seq, north, east, down), 1, 1, True, -1)
    msg._header.srcSystem, msg._header.srcComponent = gcs
    return msg


def with_src(msg, gcs=(255, 190)):
    msg._header.srcSystem, msg._header.srcComponent = gcs
    return msg


def test_mission_upload_asks_item_by_item_reasks_and_downloads_the_same():
    clock, mission, peer = Clock(), Mission(), Peer()
    proto = MissionProtocol(1, 1, clock)
    replies = proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 3, 0)), mission)
    assert [(m.get_type(), m.seq) for _, m in replies] == [("MISSION_REQUEST_INT", 0)]
    assert replies[0][1].target_system == 255 and replies[0][1].target_component == 190
    assert proto.update() == []
    clock.t = 1.1                                         # no answer for 1 s: ask again
    assert [(m.get_type(), m.seq) for _, m in proto.update()] == [("MISSION_REQUEST_INT", 0)]
    items = [item_int(0, 0, 0, 0), item_int(1, 10.25, -3.5, 2.0), item_int(2, 0.0, 5.0, 4.0)]
    assert [m.seq for _, m in proto.handle_item(peer, items[0], mission)] == [1]
    # a repeat at once crossed our request (a duplicated datagram): not answered
    assert proto.handle_item(peer, items[0], mission) == []
    # a repeat later: our request for item 1 was lost, so it is asked for again, and nothing is stored twice
    clock.t += 0.5
    again = proto.handle_item(peer, items[0], mission)
    assert [(m.get_type(), m.seq) for _, m in again] == [("MISSION_REQUEST_INT", 1)]
    assert proto.handle_item(peer, items[1], mission)[0][1].seq == 2
    (_, ack), = proto.handle_item(peer, items[2], mission)
    assert ack.get_type() == "MISSION_ACK" and ack.type == M.MAV_MISSION_ACCEPTED
    assert len(mission) == 3 and mission.items[1].x == pytest.approx(10.25)
    (_, count), = proto.handle_request_list(peer, with_src(M.MAVLink_mission_request_list_message(1, 1, 0)), mission)
    assert count.count == 3
    for sent in items:
        (_, back), = proto.handle_request(peer, with_src(M.MAVLink_mission_request_int_message(1, 1, sent.seq, 0)),
                                          mission)
        assert (back.x, back.y, back.z, back.command, back.frame) == (sent.x, sent.y, sent.z, sent.command, sent.frame)
    (_, bad), = proto.handle_request(peer, with_src(M.MAVLink_mission_request_int_message(1, 1, 7, 0)), mission)
    assert bad.type == M.MAV_MISSION_INVALID_SEQUENCE


def test_mission_upload_refusals_change_nothing():
    clock, mission, peer, other = Clock(), Mission(), Peer(), Peer()
    proto = MissionProtocol(1, 1, clock)
    mission.set_items([MissionItem.waypoint_ned(0, 0, 0, 0), MissionItem.waypoint_ned(1, 1, 1, 1)])
    before = mission.items
    proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 2, 0)), mission)
    # another GCS meanwhile is denied
    (_, denied), = proto.handle_count(other, with_src(M.MAVLink_mission_count_message(1, 1, 2, 0), (254, 1)), mission)
    assert denied.type == M.MAV_MISSION_DENIED
    # a skipped sequence number is refused and the awaited item asked again
    replies = proto.handle_item(peer, item_int(1, 1, 1, 1), mission)
    assert replies[0][1].type == M.MAV_MISSION_INVALID_SEQUENCE and replies[1][1].seq == 0
    proto.handle_item(peer, item_int(0, 0, 0, 0), mission)
    (_, ack), = proto.handle_item(peer, item_int(1, 0, 0, -5.0), mission)    # above the surface
    assert ack.type != M.MAV_MISSION_ACCEPTED and mission.items == before and proto.texts
    # fence upload unsupported, too many items no space, and an upload that stalls times out
    (_, fence), = proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 2, 1)), mission)
    assert fence.type == M.MAV_MISSION_UNSUPPORTED
    (_, big), = proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 60000, 0)), mission)
    assert big.type == M.MAV_MISSION_NO_SPACE
    proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 2, 0)), mission)
    clock.t = 100.0
    (_, cancelled), = proto.update()
    assert cancelled.type == M.MAV_MISSION_OPERATION_CANCELLED and mission.items == before


def test_float_mission_items_round_trip_in_degrees():
    item = MissionItem.waypoint_global(1, 47.3977425, 8.5455941, 3.0)
    msg = message_from_item(item, 255, 190, as_int=False, current=0)
    assert msg.get_type() == "MISSION_ITEM" and msg.x == pytest.approx(47.3977425)
    assert item_from_message(msg) == item


# ---- messages ----------------------------------------------------------------------------------------
def test_home_position_reports_the_home_set_by_the_mission():
    ap = Autopilot(Params(definitions=registry.collect()), home=(47.0, 8.0, 0.0))
    north_east = ap.origin.geo_from_ned([10.0, -5.0, 0.0])
    ap.home = north_east                  # what DO_SET_HOME in a mission does (Autopilot._mission_events)
    msg = messages.build(messages.M.MAVLINK_MSG_ID_HOME_POSITION, ap, 1.0)
    assert msg.latitude == round(north_east[0] * 1e7) and msg.longitude == round(north_east[1] * 1e7)
    assert (msg.x, msg.y, msg.z) == pytest.approx((10.0, -5.0, 0.0), abs=0.02)


def test_a_repeated_last_item_gets_its_ack_again_and_a_cut_off_upload_keeps_the_old_mission():
    clock, mission, peer, other = Clock(), Mission(), Peer(), Peer()
    proto = MissionProtocol(1, 1, clock)
    old = [item_int(0, 0, 0, 0), item_int(1, 1.0, 0, 1.0)]
    proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 2, 0)), mission)
    proto.handle_item(peer, old[0], mission)
    (_, ack), = proto.handle_item(peer, old[1], mission)
    assert ack.type == M.MAV_MISSION_ACCEPTED
    before = mission.items
    # the ground station lost that ACK and sends its last item again: the same ACK, nothing changed
    (_, again), = proto.handle_item(peer, old[1], mission)
    assert again.type == M.MAV_MISSION_ACCEPTED and mission.items == before
    # any other stray item, or the last one from another peer, is an error as before
    assert proto.handle_item(peer, old[0], mission)[0][1].type == M.MAV_MISSION_ERROR
    assert proto.handle_item(other, old[1], mission)[0][1].type == M.MAV_MISSION_ERROR
    # a new upload of 50 items cut off after 20 (the link dies): cancelled, the old mission whole
    proto.handle_count(peer, with_src(M.MAVLink_mission_count_message(1, 1, 50, 0)), mission)
    for seq in range(20):
        proto.handle_item(peer, item_int(seq, seq, 0, 1.0), mission)
    assert mission.items == before
    clock.t = 100.0
    (_, cancelled), = proto.update()
    assert cancelled.type == M.MAV_MISSION_OPERATION_CANCELLED and mission.items == before
    # ... and its last item arriving late is not taken for the earlier upload's
    assert proto.handle_item(peer, old[1], mission)[0][1].type == M.MAV_MISSION_ERROR
