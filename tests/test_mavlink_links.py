"""Links on real sockets (127.0.0.1, ephemeral ports): udpin, udpout, tcpin, several peers, MAVLink 1 and 2,
malformed frames, and MAVLink 2 signing."""
from __future__ import annotations

import hashlib
import socket
import time

import pytest
from pymavlink.dialects.v10 import ardupilotmega as mavlink1
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink.link import parse_url
from autopilot.mavlink.links import open_link
from autopilot.mavlink.signing import Signing, key_from_bytes
from tests.mavlink_fixtures import Out

KEY = hashlib.sha256(b"test passphrase").digest()


def packer(system=255, component=190, key=None, v1=False, link_id=0):
    out = Out()
    mod = mavlink1 if v1 else mavlink
    mav = mod.MAVLink(out, system, component)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = link_id
        mav.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    return mav, out


def heartbeat_frame(mav, out) -> bytes:
    mav.heartbeat_send(6, 8, 0, 0, 0)
    return out.frames.pop()


def receive_all(link, n, timeout=3.0):
    got = []
    deadline = time.monotonic() + timeout
    while len(got) < n and time.monotonic() < deadline:
        got += link.receive(64)
        time.sleep(0.002)
    return got


def udp_client():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(3.0)
    return s


def parse(data: bytes, key=None):
    mav = mavlink.MAVLink(None)
    if key is not None:
        mav.signing.secret_key = key
    return mav.parse_buffer(data) or []


def test_parse_url_refuses_bad_urls_clearly():
    assert parse_url("udpout:127.0.0.1:14550") == ("udpout", "127.0.0.1", 14550)
    for bad in ("udp:1.2.3.4:5", "udpin:127.0.0.1", "tcpin::5760", "udpin:127.0.0.1:x", "udpin:127.0.0.1:70000",
                "udpout:127.0.0.1:0", 42):
        with pytest.raises(ValueError):
            parse_url(bad)


def test_udpin_answers_each_peer_on_its_own_address_and_protocol():
    link = open_link("udpin:127.0.0.1:0", system=1)
    a, b = udp_client(), udp_client()
    try:
        port = link.local_address[1]
        mav2, out2 = packer()
        mav1, out1 = packer(system=254, v1=True)
        a.sendto(heartbeat_frame(mav2, out2), ("127.0.0.1", port))
        b.sendto(heartbeat_frame(mav1, out1), ("127.0.0.1", port))
        got = receive_all(link, 2)
        assert len(got) == 2 and len(link.peers) == 2
        by_sys = {msg.get_srcSystem(): peer for peer, msg, trusted in got}
        assert by_sys[254].mavlink1 and not by_sys[255].mavlink1
        assert all(trusted for _, _, trusted in got)
        # Answer each on its own address: the v2 peer gets MAVLink 2, the v1 peer MAVLink 1.
        ack = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190)
        by_sys[255].send(ack)
        by_sys[254].send(ack)
        data_a, data_b = a.recv(512), b.recv(512)
        assert data_a[0] == mavlink.PROTOCOL_MARKER_V2 and data_b[0] == mavlink.PROTOCOL_MARKER_V1
        assert parse(data_a)[0].get_type() == "COMMAND_ACK" and parse(data_b)[0].get_srcSystem() == 1
        # A message that MAVLink 1 cannot carry (id > 255) is not sent to the v1 peer.
        button_change = mavlink.MAVLink_button_change_message(0, 0, 0)
        assert button_change.id > 255
        assert by_sys[254].send(button_change) is False
        assert by_sys[255].send(button_change) is True
    finally:
        a.close(), b.close(), link.close()


def test_udpout_sends_to_its_destination_and_hears_replies():
    gcs = udp_client()
    port = gcs.getsockname()[1]
    link = open_link(f"udpout:127.0.0.1:{port}", system=7)
    try:
        link.broadcast(mavlink.MAVLink_heartbeat_message(12, 3, 0, 0, 3, 3))
        data, vehicle_address = gcs.recvfrom(512)
        hb = parse(data)[0]
        assert (hb.type, hb.autopilot, hb.get_srcSystem(), hb.get_srcComponent()) == (12, 3, 7, 1)
        mav, out = packer()
        gcs.sendto(heartbeat_frame(mav, out), vehicle_address)
        got = receive_all(link, 1)
        assert got and got[0][0] is link.peers[0] and len(link.peers) == 1
    finally:
        gcs.close(), link.close()


def test_tcpin_serves_several_connections_with_stream_framing():
    link = open_link("tcpin:127.0.0.1:0", system=1)
    clients = [socket.create_connection(link.local_address, timeout=3.0) for _ in range(2)]
    try:
        mav, out = packer()
        frames = [heartbeat_frame(mav, out) for _ in range(3)]
        stream = b"".join(frames)
        clients[0].sendall(stream[:7])            # a frame split across TCP segments still parses
        time.sleep(0.05)
        link.receive(64)
        clients[0].sendall(stream[7:])
        clients[1].sendall(frames[0])
        got = receive_all(link, 4)
        assert len(got) == 4 and len(link.peers) == 2
        got[0][0].send(mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190))
        assert parse(clients[0].recv(512))[0].get_type() == "COMMAND_ACK"
        clients[1].close()                          # a closed connection is forgotten
        deadline = time.monotonic() + 3
        while len(link.peers) > 1 and time.monotonic() < deadline:
            link.receive(64)
        assert len(link.peers) == 1
    finally:
        for c in clients:
            c.close()
        link.close()


def test_malformed_frames_are_counted_and_dropped_but_good_ones_still_pass():
    link = open_link("udpin:127.0.0.1:0", system=1)
    s = udp_client()
    try:
        address = link.local_address
        mav, out = packer()
        good = heartbeat_frame(mav, out)
        bad_crc = bytearray(good)
        bad_crc[-1] ^= 0xFF
        unknown = bytearray(good)
        unknown[7] = 0xEE                           # message id 0xEE..: not in the dialect (CRC then unknown)
        for data in (b"\x00garbage\xfe", bytes(bad_crc), bytes(unknown), b"", good[:5],
                     b"noise" + good + b"\xfd\x09"):
            s.sendto(data, address)
        time.sleep(0.1)
        got = receive_all(link, 1, timeout=1.0)
        assert [m.get_type() for _, m, _ in got] == ["HEARTBEAT"]
        assert link.stats.bad_frames >= 2 and link.stats.unknown_ids + link.stats.bad_frames >= 3
    finally:
        s.close(), link.close()


def test_signing_verify_rejects_forgery_and_replay_without_poisoning_the_stream():
    signing = Signing(KEY)
    mav, out = packer(key=KEY)
    f1, f2 = heartbeat_frame(mav, out), heartbeat_frame(mav, out)
    forged = bytearray(heartbeat_frame(mav, out))
    forged[-1] ^= 1
    assert signing.verify(forged) == "bad"
    assert signing.verify(f2) == "good"
    assert signing.verify(f2) == "replay"          # the same timestamp again
    assert signing.verify(f1) == "replay"          # older than the last of its stream
    wrong_key, wrong_out = packer(key=hashlib.sha256(b"other").digest())
    assert signing.verify(heartbeat_frame(wrong_key, wrong_out)) == "bad"
    assert signing.verify(heartbeat_frame(mav, out)) == "good"


def test_signed_link_marks_unsigned_untrusted_drops_bad_and_signs_what_it_sends():
    link = open_link("udpin:127.0.0.1:0", system=1, signing=Signing(KEY))
    s = udp_client()
    try:
        address = link.local_address
        good_mav, good_out = packer(key=KEY)
        plain_mav, plain_out = packer()
        bad_mav, bad_out = packer(key=b"\x01" * 32)
        signed = heartbeat_frame(good_mav, good_out)
        for frame in (signed, heartbeat_frame(plain_mav, plain_out), heartbeat_frame(bad_mav, bad_out), signed):
            s.sendto(frame, address)
        time.sleep(0.1)
        got = receive_all(link, 2, timeout=1.0)
        assert [trusted for _, _, trusted in got] == [True, False]
        assert link.stats.bad_signatures == 1 and link.stats.replays == 1
        link.broadcast(mavlink.MAVLink_heartbeat_message(12, 3, 0, 0, 3, 3))
        data = s.recv(512)
        assert data[2] & mavlink.MAVLINK_IFLAG_SIGNED
        msg = parse(data, key=KEY)[0]               # pymavlink with the key accepts our signature
        assert msg.get_type() == "HEARTBEAT" and msg._signed
    finally:
        s.close(), link.close()


def test_signing_key_file_forms():
    assert key_from_bytes(KEY) == KEY
    assert key_from_bytes(KEY.hex().encode() + b"\n") == KEY
    assert key_from_bytes(b"test passphrase\n") == KEY        # MAVProxy's `signing setup PASSPHRASE`
    with pytest.raises(ValueError):
        key_from_bytes(b"  \n")
    with pytest.raises(ValueError):
        Signing(b"short")


def test_held_frames_leave_in_whole_frame_datagrams_under_the_size_limit():
    from autopilot.mavlink.udp_link import DATAGRAM_MAX
    gcs = udp_client()
    link = open_link(f"udpout:127.0.0.1:{gcs.getsockname()[1]}", system=7)
    try:
        link.hold()
        sent = [mavlink.MAVLink_statustext_message(6, f"frame {i:03d}".encode() * 4, 0, 0) for i in range(40)]
        for msg in sent[:5]:
            link.broadcast(msg)
        gcs.settimeout(0.05)
        with pytest.raises(socket.timeout):
            gcs.recvfrom(65535)                      # nothing leaves while held, until a datagram is full
        for msg in sent[5:]:
            link.broadcast(msg)
        link.flush()
        gcs.settimeout(3.0)
        datagrams = []
        while sum(len(parse(d)) for d in datagrams) < len(sent):
            datagrams.append(gcs.recvfrom(65535)[0])
        got = [m for d in datagrams for m in parse(d)]
        assert [m.text for m in got] == [m.text for m in sent]           # every frame, in order
        assert [m.get_seq() for m in got] == list(range(len(sent)))
        assert 1 < len(datagrams) < len(sent) and all(len(d) <= DATAGRAM_MAX for d in datagrams)
        assert link.stats.sent == len(sent)
        link.broadcast(mavlink.MAVLink_heartbeat_message(12, 3, 0, 0, 3, 3))    # after flush: at once
        assert parse(gcs.recvfrom(65535)[0])[0].get_type() == "HEARTBEAT"
    finally:
        gcs.close(), link.close()


def test_signing_remembers_a_bounded_number_of_streams_and_still_refuses_a_forgotten_streams_replay():
    from autopilot.mavlink.signing import MAX_SIGNING_STREAMS
    signing = Signing(KEY)
    mav, out = packer(key=KEY)
    first = heartbeat_frame(mav, out)
    assert signing.verify(first) == "good"
    for n in range(1000):                          # a thousand spoofed (system, component) streams
        spoofed, spoofed_out = packer(system=n % 250 + 1, component=n // 250 + 1, key=KEY)
        assert signing.verify(heartbeat_frame(spoofed, spoofed_out)) == "good"
    assert len(signing._streams) == MAX_SIGNING_STREAMS
    assert signing.verify(first) == "replay"       # forgotten, but not newer than what was last heard
