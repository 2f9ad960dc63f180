"""MavlinkEndpoint: the vehicle's MAVLink face, composing links, streams, messages, commands, targets,
parameters, missions and MAVFTP.

    endpoint = MavlinkEndpoint(host, ["udpout:127.0.0.1:14550", "tcpin:127.0.0.1:5760"])
    each control tick:  endpoint.poll(host.time_s)
    while the loop would sleep:  if endpoint.wait(timeout): endpoint.poll(host.time_s)

`host` offers `autopilot` (replaced on reboot), `time_s` (simulated seconds since boot) and `reboot()`.
`poll(t)` never blocks and does bounded work: at most RECEIVE_BUDGET frames per link (the sockets looked at
as RECEIVE_INTERVAL_S and RECEIVE_MAX_SIM_S say; a source sending more than a ground station does is parsed
at most MAV_RX_PEER_MAX frames per wall second, receive_budget.py), PARAMS_PER_POLL parameter values, and the telemetry that fell due at simulated time t. `wait(timeout)` lets a paced host
answer a ground station between control ticks (at the current simulated time) instead of sleeping. Anything a client sends that is
malformed, aimed at another system, unsigned (when signing is on), out of range or NaN is dropped or
refused with an answer saying why; it never raises into the control loop and never changes state.

Conventions (ArduSub): sysid MAV_SYSID, component 1 (MAV_COMP_ID_AUTOPILOT1); targets 0 mean "everyone";
the GCS whose HEARTBEAT and MANUAL_CONTROL reset the GCS failsafe is MAV_GCS_SYSID; every COMMAND_LONG /
COMMAND_INT is answered by COMMAND_ACK, with a STATUSTEXT giving the reason of a DENIED or FAILED.
"""
from __future__ import annotations

import select
import time
from collections.abc import Iterable

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from autopilot.mavlink import commands, messages, targets
from autopilot.mavlink.ftp import FtpServer
from autopilot.mavlink.link import Link
from autopilot.mavlink.links import open_link
from autopilot.mavlink.mission_protocol import MissionProtocol
from autopilot.mavlink.param_protocol import ParamProtocol
from autopilot.mavlink.signing import Signing, key_from_bytes, load_signing_key
from autopilot.mavlink.streams import LinkBudget, StreamScheduler, frame_bytes

M = mavlink
COMPONENT = M.MAV_COMP_ID_AUTOPILOT1
RECEIVE_BUDGET = 64          # frames read per link per poll; the rest wait in the socket buffer
# A poll looks at the sockets when wait() saw them readable, or RECEIVE_INTERVAL_S of wall time or
# RECEIVE_MAX_SIM_S of simulated time have passed since the last look, whichever comes first. A paced
# loop (1x, 10x) answers through wait() as soon as a frame arrives; at --speedup max a control tick is
# ~0.1 ms of wall time, and a look at every tick (a system call) cost more than all the frames a ground
# station sends, so there a frame is read within 0.1 s of simulated time.
RECEIVE_INTERVAL_S = 0.001
RECEIVE_MAX_SIM_S = 0.1
STATUSTEXT_LEN = 50
STATUSTEXT_MAX_CHUNKS = 4
REFUSAL_REPEAT_S = 1.0       # the same refusal text at most once a second (wall time)
THROTTLE_REPORT_S = 10.0     # "datagrams dropped over MAV_RX_PEER_MAX" at most this often per link (wall time)
# Allowed without a valid signature when signing is on (ArduPilot's accept_unsigned_callback lets
# RADIO_STATUS through; a heartbeat only makes the peer known, it does not reset the GCS failsafe).
UNSIGNED_OK = frozenset({"HEARTBEAT", "RADIO_STATUS"})


class MavlinkEndpoint:
    """The MAVLink endpoint. urls: one or more of udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT.

    home: (lat, lon) [deg] the caller believes is the NED origin; it must agree with the autopilot's
    origin (a ValueError says so otherwise), since GLOBAL_POSITION_INT and HOME_POSITION come from it.
    signing_key: None, the bytes of a key file, or a path to one (see signing.key_from_bytes).
    clock: wall-clock seconds for protocol timeouts (mission retries), injectable for tests.
    """

    def __init__(self, host, urls: str | Iterable[str], home=None, signing_key=None, clock=time.monotonic):
        self.host = host
        ap = host.autopilot
        urls = [urls] if isinstance(urls, str) else list(urls)
        if not urls:
            raise ValueError("MavlinkEndpoint needs at least one link URL")
        if home is not None:
            lat, lon = float(home[0]), float(home[1])
            if abs(lat - ap.origin.lat_deg) > 1e-7 or abs(lon - ap.origin.lon_deg) > 1e-7:
                raise ValueError(f"home {lat}, {lon} disagrees with the autopilot's origin "
                                 f"{ap.origin.lat_deg}, {ap.origin.lon_deg}")
        self.signing = None
        if signing_key is not None:
            key = key_from_bytes(signing_key) if isinstance(signing_key, (bytes, bytearray)) \
                else load_signing_key(signing_key)
            self.signing = Signing(key)
        self.system = int(ap.params["MAV_SYSID"])
        self.links: list[Link] = []
        try:
            for url in urls:
                self.links.append(open_link(url, self.system, COMPONENT, self.signing))
        except (OSError, ValueError):
            self.close()
            raise
        self.streams = {link: StreamScheduler(messages.BUILDERS) for link in self.links}
        self.budgets = {link: LinkBudget() for link in self.links}     # MAV_LINK_BPS, one bucket per link
        self._throttle_reported = {link: (-float("inf"), 0) for link in self.links}   # wall time, throttled
        self.params_protocol = ParamProtocol()
        self.missions = MissionProtocol(self.system, COMPONENT, clock)
        self.ftp = FtpServer()
        self.clock = clock
        self.counts = {"wrong_target": 0, "unsigned_refused": 0, "handler_errors": 0, "commands": 0}
        self._refusals: dict[str, float] = {}
        self.last_error = ""            # the last exception a handler raised (counted, never propagated)
        self._statustext_id = 0
        self._reboot_pending = False
        self._requested: list = []      # (peer, message) answering REQUEST_MESSAGE, sent after the ACK
        self._readable = False          # wait() saw a socket readable: the next poll reads at once
        self._received_at = -float("inf")    # wall time of the last look at the sockets
        self._received_sim = -float("inf")   # simulated time of the last look
        self._ap = None
        self._adopt(ap)

    # ----- the autopilot (replaced on reboot) ----------------------------------------------------
    @property
    def autopilot(self):
        return self.host.autopilot

    @property
    def params(self):
        return self.host.autopilot.params

    def _adopt(self, ap) -> None:
        """Start tracking a (new) autopilot: its events, mode and mission from now on."""
        self._ap = ap
        self._event_cursor = 0          # boot messages (e.g. from the parameter store) are sent too
        self._last_mode = None
        self._last_armed = None
        self._last_mission_change = None
        system = int(ap.params["MAV_SYSID"])
        if system != self.system:
            self.system = system
            self.missions.system = system
            for link in self.links:
                link.system = system
                for peer in link.peers:
                    peer.encoder.system = system

    # ----- the one entry point -------------------------------------------------------------------
    def poll(self, t: float) -> None:
        """Read what arrived, answer it, and send the telemetry due at simulated time t [s]. Never blocks."""
        if self.host.autopilot is not self._ap:
            self._adopt(self.host.autopilot)
        for link in self.links:
            link.hold()          # this poll's answers and telemetry leave in one write per peer
        try:
            now = time.monotonic()
            if (self._readable or now - self._received_at >= RECEIVE_INTERVAL_S
                    or t - self._received_sim >= RECEIVE_MAX_SIM_S):
                self._readable, self._received_at, self._received_sim = False, now, t
                self._receive(t)
            if self._reboot_pending:
                self._reboot_pending = False
                for link in self.links:
                    link.flush()             # the ACK leaves before the restart, as ArduPilot's does
                self.host.reboot()
                self._adopt(self.host.autopilot)
                t = self.host.time_s
                for link in self.links:
                    link.hold()
            self._send_outgoing(t)
        finally:
            for link in self.links:
                link.flush()

    def _receive(self, t: float) -> None:
        rate = self.params["MAV_RX_PEER_MAX"]
        for link in self.links:
            link.receive_budget.set_rate(rate)
            for peer, msg, trusted in link.receive(RECEIVE_BUDGET):
                sent = peer.frames_out
                try:
                    self._dispatch(link, peer, msg, trusted, t)
                except Exception as exc:   # noqa: BLE001 - a bad message must never stop the vehicle
                    self.counts["handler_errors"] += 1
                    self.last_error = f"{msg.get_type()}: {exc!r}"
                # answers beyond one frame (an FTP burst, texts) are paid by a flood's share (receive_budget.py)
                link.receive_budget.charge_replies(peer.bucket, peer.frames_out - sent - 1)
            if link.stats.throttled != self._throttle_reported[link][1]:
                self._report_throttling(link)

    def _report_throttling(self, link) -> None:
        """A warning event (STATUSTEXT on every link, a line on the vehicle's console): this link dropped
        datagrams over its receive budget (UDP) or put reads off (TCP). At most once per THROTTLE_REPORT_S."""
        now = self.clock()
        at, reported = self._throttle_reported[link]
        if now - at < THROTTLE_REPORT_S:
            return
        self._throttle_reported[link] = (now, link.stats.throttled)
        dropped = link.stats.throttled - reported
        self.autopilot.event(f"{link.url}: {dropped} {link.THROTTLED} "
                             f"({link.stats.throttled} in all)", severity=M.MAV_SEVERITY_WARNING,
                             kind="mavlink_throttled", link=link.url, dropped=dropped, total=link.stats.throttled)

    def wait(self, timeout: float) -> bool:
        """Block up to timeout [s, wall time] until some link has bytes to read; True if one has.

        It reads nothing itself and only notes that the next poll must look at the sockets: the caller
        then polls at its current simulated time, so a paced host answers a command within a select()
        wake-up rather than at the next control tick (simulated time stays the only clock of what is
        sent). Frames a flood left in a TCP parser beyond the poll budget are taken by a later poll.
        Within RECEIVE_INTERVAL_S of the last look it first sleeps out the interval: a flood then costs
        at most one poll per interval, not one per datagram, and a ground station waits at most that long.
        """
        sockets = [s for link in self.links for s in link.sockets()]
        if not sockets:
            time.sleep(max(0.0, timeout))
            return False
        pause = min(timeout, self._received_at + RECEIVE_INTERVAL_S - time.monotonic())
        if pause > 0:
            time.sleep(pause)
            timeout -= pause
        try:
            readable, _, _ = select.select(sockets, [], [], max(0.0, timeout))
        except (OSError, ValueError):      # a socket closed under us (peer dropped): just poll
            readable = True
        self._readable = bool(readable)     # the next poll reads them, however soon it comes
        return self._readable

    def close(self) -> None:
        for link in self.links:
            link.close()
        self.links = []

    # ----- sending -------------------------------------------------------------------------------
    def send(self, peer, msg) -> None:
        peer.send(msg)

    def broadcast(self, msg) -> None:
        for link in self.links:
            link.broadcast(msg)

    def broadcast_values(self, cls, values: tuple) -> None:
        for link in self.links:
            link.broadcast_values(cls, values)

    def statustext(self, severity: int, text: str, peer=None) -> None:
        """STATUSTEXT to every link (or one peer); long texts in MAVLink 2 chunks of 50 characters."""
        raw = text.encode("ascii", errors="replace")[:STATUSTEXT_LEN * STATUSTEXT_MAX_CHUNKS]
        chunks = [raw[i:i + STATUSTEXT_LEN] for i in range(0, len(raw), STATUSTEXT_LEN)] or [b""]
        if len(chunks) == 1:
            msgs = [M.MAVLink_statustext_message(severity, chunks[0], 0, 0)]
        else:
            self._statustext_id = self._statustext_id % 65535 + 1
            msgs = [M.MAVLink_statustext_message(severity, c, self._statustext_id, i) for i, c in enumerate(chunks)]
            if len(chunks[-1]) == STATUSTEXT_LEN:     # a full last chunk needs an empty terminator
                msgs.append(M.MAVLink_statustext_message(severity, b"", self._statustext_id, len(chunks)))
        for m in msgs:
            if peer is None:
                self.broadcast(m)
            else:
                peer.send(m)

    def refusal(self, text: str, peer=None) -> None:
        """A warning STATUSTEXT, at most once a second for the same text (flooding clients stay quiet)."""
        now = self.clock()
        if now - self._refusals.get(text, -1e9) < REFUSAL_REPEAT_S:
            return
        if len(self._refusals) > 256:
            self._refusals.clear()
        self._refusals[text] = now
        self.statustext(M.MAV_SEVERITY_WARNING, text, peer)

    def _send_outgoing(self, t: float) -> None:
        ap = self.host.autopilot
        requested, self._requested = self._requested, []
        for peer, msg in requested:
            peer.send(msg)
        for peer, msg in self.params_protocol.pump(ap.params, may_send=self._may_stream_to):
            peer.send(msg)
        for peer, msg in self.missions.update():
            peer.send(msg)
        self._flush_mission_texts()
        self._send_events(ap)
        built: dict[int, object] = {}
        if ap.mode.number != self._last_mode or ap.armed != self._last_armed:
            # ArduSub sends a HEARTBEAT at once after a mode change (and arming state).
            self._last_mode, self._last_armed = ap.mode.number, ap.armed
            self.broadcast_values(*messages.heartbeat(ap, t))
        if ap.mission.changed != self._last_mission_change:
            self._last_mission_change = ap.mission.changed
            self.broadcast_values(*messages.mission_current(ap, t))
        rate_bps = ap.params["MAV_LINK_BPS"]
        for link in self.links:
            budget = self.budgets[link]
            if rate_bps:
                budget.refill(rate_bps, t, link.stats.bytes_out)
            due = self.streams[link].due(t)
            if not rate_bps or not link.peers:
                budget.waiting.clear()
            else:
                due = budget.in_turn(due)       # streams take turns for the link's bytes (LinkBudget)
            if not due or not link.peers:
                continue
            for msg_id in due:
                if msg_id not in built:
                    built[msg_id] = messages.build_values(msg_id, ap, t)
                message = built[msg_id]
                if rate_bps and msg_id != M.MAVLINK_MSG_ID_HEARTBEAT:
                    if message is not None and not budget.allows(frame_bytes(message[0]) * len(link.peers)):
                        break                   # the oldest waits for its bytes: nothing due later overtakes it
                    budget.waiting.pop(msg_id, None)
                if message is not None:
                    link.broadcast_values(*message)

    @staticmethod
    def _may_stream_to(peer) -> bool:
        """A parameter list streams to a flooding source only as its link's shared receive budget pays."""
        return peer.link.receive_budget.pay_reply(peer.bucket)

    def _send_events(self, ap) -> None:
        events, self._event_cursor = ap.events_since(self._event_cursor)
        for ev in events:
            self.statustext(int(ev.severity), ev.text)
            if ev.kind == "mission_reached" and "seq" in ev.data:
                self.broadcast(M.MAVLink_mission_item_reached_message(int(ev.data["seq"])))

    def _flush_mission_texts(self) -> None:
        texts, self.missions.texts = self.missions.texts, []
        for peer, severity, text in texts:
            self.statustext(severity, text, peer)

    # ----- requests from commands ----------------------------------------------------------------
    def request_message(self, peer, msg_id: int) -> bool:
        """REQUEST_MESSAGE: build the message now, send it after the COMMAND_ACK (as ArduPilot, which
        queues it); False if we cannot make it."""
        ap = self.host.autopilot
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            msg = messages.autopilot_version(ap, self.host.time_s, self.system)
        else:
            msg = messages.build(msg_id, ap, self.host.time_s)
        if msg is None:
            return False
        self.reply_after_ack(peer, msg)
        return True

    def reply_after_ack(self, peer, msg) -> None:
        """Queue a reply to go out after this poll's COMMAND_ACKs (MESSAGE_INTERVAL, requested messages)."""
        self._requested.append((peer, msg))

    def set_message_interval(self, peer, msg_id: int, interval_us: float) -> bool:
        return self.streams[peer.link].set_interval_us(msg_id, interval_us, self.host.time_s)

    def message_interval(self, peer, msg_id: int) -> int:
        return self.streams[peer.link].interval_us(msg_id)

    def schedule_reboot(self) -> None:
        """Reboot once this poll's answers are out (ArduPilot acknowledges before restarting)."""
        self._reboot_pending = True

    # ----- receiving -------------------------------------------------------------------------------
    def _for_us(self, msg) -> bool:
        system = getattr(msg, "target_system", None)
        if system is None:
            system = getattr(msg, "target", None)       # MANUAL_CONTROL names it `target`
        if system is not None and system not in (0, self.system):
            return False
        component = getattr(msg, "target_component", None)
        return component is None or component in (0, COMPONENT)

    def _event_count(self) -> int:
        return self.host.autopilot.events_since(2**62)[1]

    def _ack(self, peer, msg, command: int, result: int, reason: str, events_before: int | None = None) -> None:
        """COMMAND_ACK, and for a refusal a STATUSTEXT with the reason, unless the autopilot has just
        said why itself (its events become STATUSTEXT anyway, e.g. "PreArm: ...")."""
        peer.send(M.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))
        explained = events_before is not None and self._event_count() != events_before
        if reason and result in (commands.DENIED, commands.FAILED) and not explained:
            self.statustext(M.MAV_SEVERITY_WARNING, reason, peer)

    def _dispatch(self, link, peer, msg, trusted: bool, t: float) -> None:
        kind = msg.get_type()
        if msg.get_srcSystem() == self.system and msg.get_srcComponent() == COMPONENT:
            return                                       # our own frames echoed back
        if not self._for_us(msg):
            self.counts["wrong_target"] += 1
            return
        if not trusted and kind not in UNSIGNED_OK:
            self.counts["unsigned_refused"] += 1
            if kind in ("COMMAND_LONG", "COMMAND_INT"):
                self._ack(peer, msg, msg.command, commands.DENIED, "")
            return
        handler = getattr(self, "_on_" + kind, None)
        if handler is not None:
            handler(link, peer, msg, trusted, t)

    def _is_gcs(self, msg) -> bool:
        return msg.get_srcSystem() == self.params["MAV_GCS_SYSID"]

    def _on_HEARTBEAT(self, link, peer, msg, trusted, t):
        if trusted and self._is_gcs(msg):
            self.autopilot.gcs_heartbeat(t)

    def _on_COMMAND_LONG(self, link, peer, msg, trusted, t):
        self.counts["commands"] += 1
        before = self._event_count()
        result, reason = commands.handle(self, peer, msg)
        self._ack(peer, msg, msg.command, result, reason, before)

    _on_COMMAND_INT = _on_COMMAND_LONG

    def _on_SET_MODE(self, link, peer, msg, trusted, t):
        # ArduPilot acknowledges SET_MODE with COMMAND_ACK whose command is the message id (11).
        before = self._event_count()
        result, reason = commands.set_mode(self, float(msg.base_mode), float(msg.custom_mode))
        self._ack(peer, msg, M.MAVLINK_MSG_ID_SET_MODE, result, reason, before)

    def _on_REQUEST_DATA_STREAM(self, link, peer, msg, trusted, t):
        self.streams[link].set_group_rate(msg.req_stream_id, float(msg.req_message_rate),
                                          bool(msg.start_stop), t)

    def _on_TIMESYNC(self, link, peer, msg, trusted, t):
        if msg.tc1 == 0:       # a request: answer with our clock (simulated time, ns) and their ts1
            peer.send(M.MAVLink_timesync_message(int(t * 1e9), msg.ts1))

    def _on_MANUAL_CONTROL(self, link, peer, msg, trusted, t):
        if not self._is_gcs(msg):
            return
        ap = self.autopilot
        ap.gcs_heartbeat(t)
        res = targets.manual_control(ap, t, msg)
        if not res.ok:
            self.refusal(f"MANUAL_CONTROL refused: {res.reason}", peer)

    def _control(self, peer, name, res) -> None:
        if not res.ok:
            self.refusal(f"{name} refused: {res.reason}", peer)

    def _on_SET_POSITION_TARGET_LOCAL_NED(self, link, peer, msg, trusted, t):
        self._control(peer, "position target", targets.set_position_target_local_ned(self.autopilot, msg))

    def _on_SET_POSITION_TARGET_GLOBAL_INT(self, link, peer, msg, trusted, t):
        self._control(peer, "position target", targets.set_position_target_global_int(self.autopilot, msg))

    def _on_SET_ATTITUDE_TARGET(self, link, peer, msg, trusted, t):
        self._control(peer, "attitude target", targets.set_attitude_target(self.autopilot, msg))

    # parameters
    def _on_PARAM_REQUEST_LIST(self, link, peer, msg, trusted, t):
        self.params_protocol.request_list(peer)

    def _on_PARAM_REQUEST_READ(self, link, peer, msg, trusted, t):
        reply = self.params_protocol.request_read(self.params, msg)
        if reply is not None:
            peer.send(reply)

    def _on_PARAM_SET(self, link, peer, msg, trusted, t):
        value, text = self.params_protocol.set(self.params, msg)
        if text is not None:
            self.refusal(text[1], peer)
            if value is not None:
                peer.send(value)
        elif value is not None:
            self.broadcast(value)          # the echo every GCS on every link waits for

    # missions
    def _mission(self, handler, peer, msg) -> None:
        for to, reply in handler(peer, msg, self.autopilot.mission):
            to.send(reply)
        self._flush_mission_texts()

    def _on_MISSION_COUNT(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_count, peer, msg)

    def _on_MISSION_ITEM_INT(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_item, peer, msg)

    _on_MISSION_ITEM = _on_MISSION_ITEM_INT

    def _on_MISSION_REQUEST_LIST(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_request_list, peer, msg)

    def _on_MISSION_REQUEST_INT(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_request, peer, msg)

    _on_MISSION_REQUEST = _on_MISSION_REQUEST_INT

    def _on_MISSION_CLEAR_ALL(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_clear, peer, msg)

    def _on_MISSION_SET_CURRENT(self, link, peer, msg, trusted, t):
        self._mission(self.missions.handle_set_current, peer, msg)

    # MAVFTP
    def _on_FILE_TRANSFER_PROTOCOL(self, link, peer, msg, trusted, t):
        for payload in self.ftp.handle(msg.payload, self.params):
            body = payload + bytes(251 - len(payload))
            peer.send(M.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), body))
