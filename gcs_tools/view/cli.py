"""`rov-gcs view`: subscribe to the vehicles' Zenoh telemetry and stream it to a Rerun viewer (docs/view.md).

The viewer is Rerun's own CLI, started as a child process bound to 127.0.0.1 (unless --bind says otherwise):
a native window where there is a display, or with --web the browser viewer over HTTP; either way its gRPC
proxy on --grpc-port, which this process streams to. --save FILE.rrd records the same stream (with the
layout); with --save and neither a display nor --web the view only records. Rerun's analytics stay off (the
viewer runs with a private config home where `rerun analytics disable` was run) unless --rerun-analytics.
A vehicle silent for --stale wall seconds is reported on stderr and in its events log, and the view goes on
serving; a browser that disconnects changes nothing (the proxy keeps the data for the next one).
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import uuid
from pathlib import Path

import rerun as rr
import rerun_cli

from gcs_tools import conventions, processes, telemetry
from gcs_tools.view import blueprint, mission, scene, series
from gcs_tools.view.columns import Columns

FLUSH_S = 0.1          # wall s between column flushes (how late the viewer is at most)
VIEWER_START_S = 30.0  # wall s the viewer's proxy has to start listening


class ViewError(OSError):
    """The view cannot start: a port in use, no display, a viewer that would not start."""


def _has_display() -> bool:
    return sys.platform in ("darwin", "win32") or bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _check_port(bind: str, port: int, option: str) -> None:
    if not 0 < port < 65536:
        raise ViewError(f"{option} {port}: not a port number")
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        try:
            s.bind((bind, port))
        except OSError as e:
            raise ViewError(f"port {port} on {bind} is in use or not available ({option}): {e.strerror}") from None


def _private_config() -> Path:
    """A config home where Rerun's analytics are disabled (its own command wrote the file), for the viewer."""
    home = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rov-gcs" / "rerun-config"
    if not (home / "rerun" / "analytics.json").exists():
        home.mkdir(parents=True, exist_ok=True)
        subprocess.run([_rerun_binary(), "analytics", "disable"], env=dict(os.environ, XDG_CONFIG_HOME=str(home)),
                       capture_output=True, timeout=30, check=False)
    return home


def _rerun_binary() -> str:
    return str(Path(rerun_cli.__file__).parent / ("rerun.exe" if sys.platform == "win32" else "rerun"))


def _wait_listening(proc: subprocess.Popen, port: int, log_path: Path) -> None:
    if processes.wait_listening(port, VIEWER_START_S, poll_s=0.1, proc=proc):
        return
    if proc.poll() is not None:
        lines = log_path.read_text(errors="replace").strip().splitlines() if log_path.exists() else []
        raise ViewError(f"the Rerun viewer exited ({proc.returncode}): {lines[-1] if lines else 'no output'}")
    proc.kill()
    raise ViewError(f"the Rerun viewer did not listen on port {port} within {VIEWER_START_S:.0f} s")


class Viewer:
    """Rerun's CLI as a child process: `--serve-web` (web) or a native window, its proxy on grpc_port."""

    def __init__(self, web: bool, bind: str, grpc_port: int, web_port: int, env: dict, log_dir: Path):
        _check_port(bind, grpc_port, "--grpc-port")
        cmd = [_rerun_binary(), "--bind", bind, "--port", str(grpc_port), "--hide-welcome-screen"]
        if web:
            _check_port(bind, web_port, "--web-port")
            cmd += ["--serve-web", "--web-viewer-port", str(web_port), "--server-memory-limit", "25%"]
        else:
            cmd += ["--expect-data-soon"]
        self.log_path = log_dir / f"rerun-{os.getpid()}-{grpc_port}.log"
        log = open(self.log_path, "wb")
        self.proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)
        log.close()
        _wait_listening(self.proc, grpc_port, self.log_path)
        self.grpc_url = f"rerun+http://127.0.0.1:{grpc_port}/proxy"
        host = "127.0.0.1" if bind in ("127.0.0.1", "0.0.0.0", "::") else bind
        self.web_url = (f"http://{host}:{web_port}/?url={urllib.parse.quote(self.grpc_url, safe='')}" if web else None)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


class Feed:
    """One vehicle: its subscription, scene and series, and what arrived (frames and sequence gaps per topic)."""

    def __init__(self, sysid: int, endpoint, shape: scene.VehicleShape, columns: Columns, on_first_truth=None):
        self.sysid = sysid
        self._on_first_truth = on_first_truth
        self.scene = scene.VehicleScene(sysid, shape, columns)
        self.series = series.VehicleSeries(sysid, shape.thruster_names, columns)
        self.frames: dict[str, int] = {}
        self.lost: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self.last_wall = None
        self.last_sim = 0.0
        self.errors = 0
        self.sub = telemetry.subscribe(sysid, endpoint, self._on_message, on_error=self._on_error, bundle=True)

    def _on_error(self, key: str, error: Exception) -> None:
        self.errors += 1

    def _on_message(self, m: telemetry.Message) -> None:
        self.last_wall, self.last_sim = time.monotonic(), m.time_s
        self.frames[m.topic] = self.frames.get(m.topic, 0) + 1
        prev = self._seq.get(m.topic)
        if prev is not None and m.seq > prev + 1:
            self.lost[m.topic] = self.lost.get(m.topic, 0) + m.seq - prev - 1
        self._seq[m.topic] = m.seq
        if m.topic == "truth" and self._on_first_truth is not None:
            self._on_first_truth, first = None, self._on_first_truth
            first(m.fields["eta"][:3])
        self.scene.on_message(m)
        self.series.on_message(m)


def _stalls(feeds: list[Feed], stale_s: float, silent: set[int], started: float, say) -> None:
    now = time.monotonic()
    for feed in feeds:
        quiet = now - (feed.last_wall if feed.last_wall is not None else started)
        if quiet >= stale_s and feed.sysid not in silent:
            silent.add(feed.sysid)
            what = "no telemetry" if feed.last_wall is None else "telemetry stopped"
            say(f"rov{feed.sysid}: {what} for {quiet:.1f} s (still serving)")
            feed.series._text(feed.last_sim, f"{what} (view: nothing for {quiet:.1f} s wall)", "WARN")
        elif quiet < stale_s and feed.sysid in silent:
            silent.discard(feed.sysid)
            say(f"rov{feed.sysid}: telemetry resumed")
            feed.series._text(feed.last_sim, "telemetry resumed", "INFO")


def run(args, say=lambda text: conventions.note(f"rov-gcs view: {text}")) -> dict:
    """Serve until SIGINT/SIGTERM or --duration; returns what was shown (frames and losses per vehicle)."""
    sysids = list(dict.fromkeys(args.view_sysids))
    if any(not 1 <= s <= 255 for s in sysids):
        raise ValueError(f"--sysid must be 1..255, got {sysids}")
    if args.duration is not None and not args.duration > 0:
        raise ValueError(f"--duration must be > 0 s, got {args.duration}")
    shape = scene.load_shape(args.vehicle)
    planned = None
    if args.mission:
        items, home = mission.read_mission(args.mission)
        planned = mission.planned_path(items, home, args.home)
    want_viewer = args.web or _has_display()
    if not want_viewer and not args.save:
        raise ViewError("no display here: use --web (browser viewer) or --save FILE.rrd")
    save = Path(args.save) if args.save else None
    if save is not None and not save.parent.is_dir():
        raise ViewError(f"--save {save}: no folder {save.parent}")
    env = dict(os.environ)
    if not args.rerun_analytics:
        env["XDG_CONFIG_HOME"] = str(_private_config())
        os.environ["XDG_CONFIG_HOME"] = env["XDG_CONFIG_HOME"]     # the SDK in this process reads the same
    viewer = Viewer(args.web, args.bind, args.grpc_port, args.web_port, env,
                    save.parent if save else Path(env.get("TMPDIR", "/tmp"))) if want_viewer else None
    rec = rr.RecordingStream(blueprint.APP_ID, recording_id=str(uuid.uuid4()))
    partial = save.with_name(save.name + ".part") if save else None      # renamed when complete
    sinks = ([rr.GrpcSink(viewer.grpc_url)] if viewer else []) + ([rr.FileSink(str(partial))] if save else [])
    rec.set_sinks(*sinks)
    layout_sent = threading.Event()

    def send_layout(start_ned=None) -> None:
        """The layout, once: with the camera near the first vehicle at its first truth frame, or without
        (a real vehicle has no truth) after --stale seconds."""
        if not layout_sent.is_set():
            layout_sent.set()
            rr.send_blueprint(blueprint.blueprint(sysids, start_ned), recording=rec)
    if viewer and viewer.web_url:
        say(f"open {viewer.web_url}")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    columns = Columns(rec)
    scene.log_world(rec)
    if planned is not None:
        scene.log_mission(rec, *planned, Path(args.mission).name)
    feeds: list[Feed] = []
    started, silent = time.monotonic(), set()
    viewer_gone = False
    try:
        endpoints = args.zenoh or [telemetry.DEFAULT_ENDPOINT]
        feeds = [Feed(s, endpoints, shape, columns, send_layout if i == 0 else None) for i, s in enumerate(sysids)]
        say(f"listening for {', '.join(f'rov{s}' for s in sysids)} on {', '.join(endpoints)}"
            + (f"; saving to {save}" if save else ""))
        while not stop.wait(FLUSH_S):
            columns.flush()
            _stalls(feeds, args.stale, silent, started, say)
            if time.monotonic() - started > args.stale:
                send_layout()
            if viewer and not viewer_gone and not viewer.alive():
                viewer_gone = True
                say("the viewer closed" + (f"; still recording to {save}" if save else ""))
                if not save:
                    break
            if args.duration is not None and time.monotonic() - started >= args.duration:
                break
    finally:
        for feed in feeds:
            feed.sub.close()
        columns.flush()
        rec.flush()
        rec.disconnect()
        if partial is not None and partial.exists():
            partial.replace(save)
        if viewer and args.web:
            viewer.stop()
    return {"command": "view", "sysids": sysids, "web_url": viewer.web_url if viewer else None,
            "save": str(save) if save else None, "rows_sent": columns.rows_sent,
            "vehicles": {str(f.sysid): {"frames": f.frames, "lost": f.lost, "decode_errors": f.errors,
                                        "last_time_s": f.last_sim} for f in feeds}}
