"""`make walkthrough`: a newcomer's first hour, scripted. Runs the README's commands top to bottom on a fresh
clone of the checkout, and says of every step that it works or fails with a one-line reason.

    python tests/walkthrough.py [--keep DIR] [--only SECTION ...] [--list]

What it does, in the README's order:
- clones the checkout (`git clone` of HEAD, committed files only) into a scratch directory, with HOME there too,
  so the default parameter store (~/.local/share/rov-sitl) and every generated file are the scratch's;
- takes every ```sh line and every ```python block of the README as a step, in one bash session per run
  (so `&` and `wait $!` work as in a terminal), with the installed tools of this virtualenv on the PATH;
- moves the README's ports to free ones: 14550 and 14551 (MAVLink) and 7447 (Zenoh) become free loopback
  ports, `rov-gcs` without --connect gets the first, `make run` and `rov-vehicle` get them as options; a
  `make run` or `rov-vehicle` step stops the vehicle started before (the README says to), and `make run`
  goes to the background (in a terminal it holds the prompt);
- runs `make demo` while the vehicle of `make run` is running (the README names it there), and once more on
  that vehicle's own port, which must be refused in one line;
- skips `make test` (the suite itself) and runs MAVProxy for 20 s (it is interactive), passing if it
  connected; `rov-gcs view` (it serves until interrupted) runs until it prints its URL, on free ports.
A step "works" (exit 0), "fails" with its one-line reason (non-zero exit, one line on stderr, no traceback), or
is BROKEN (a traceback, several lines, or a timeout). Exit status 1 if any step is broken, else 0.
"""
from __future__ import annotations

import argparse
import os
import re
import select
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from gcs_tools.processes import free_port

REPO = Path(__file__).resolve().parents[1]
VENV = Path(sys.executable).parents[1]
STEP_TIMEOUT_S = 900.0


@dataclass
class Step:
    section: str
    text: str                 # what the README says
    kind: str = "sh"          # sh, python, skip, mavproxy
    expect_failure: str = ""  # a step that must fail, with this in its reason
    outcome: str = ""
    detail: str = ""
    seconds: float = 0.0


def readme_steps(readme: str) -> list[Step]:
    """Every ```sh line and ```python block of the README, with the section heading each is under."""
    steps, section, block, lang = [], "", None, ""
    for line in readme.splitlines():
        if block is None and line.startswith("#"):
            section = line.lstrip("# ").strip()
        fence = re.match(r"^```(\w*)\s*$", line)
        if fence and block is None:
            block, lang = [], fence.group(1)
            continue
        if fence and block is not None:
            if lang == "python":
                steps.append(Step(section, "\n".join(block), "python"))
            elif lang == "sh":
                steps += [Step(section, b) for b in block if b.strip() and not b.strip().startswith("#")]
            block = None
            continue
        if block is not None:
            block.append(line)
    return steps


class Ports:
    """The README's ports and their free stand-ins."""

    def __init__(self):
        self.mavlink = {14550: free_port(), 14551: free_port()}
        self.zenoh = free_port(socket.SOCK_STREAM)

    def rewrite(self, line: str) -> str:
        for old, new in self.mavlink.items():
            line = re.sub(rf"\b{old}\b", str(new), line)
        line = re.sub(r"\b7447\b", str(self.zenoh), line)
        # rov-gcs without --connect listens where the vehicle sends: the first port
        line = re.sub(r"\brov-gcs (?!--connect)", f"rov-gcs --connect udpin:127.0.0.1:{self.mavlink[14550]} ", line)
        line = re.sub(r"\brecord (\S+)(?![^&]*--zenoh)", rf"record \1 --zenoh tcp/127.0.0.1:{self.zenoh}", line)
        # make may not reinstall into this virtualenv from the clone: the tools are installed already
        line = re.sub(r"\bmake (?!-o)", "make -o .venv/.installed ", line)
        vehicle_opts = []
        if "--zenoh-listen" not in line and "--no-zenoh" not in line:
            vehicle_opts.append(f"--zenoh-listen tcp/127.0.0.1:{self.zenoh}")
        if "--mavlink" not in line:
            vehicle_opts.append(f"--mavlink udpout:127.0.0.1:{self.mavlink[14550]}")
        line = re.sub(r"\brov-vehicle\b", "rov-vehicle " + " ".join(vehicle_opts), line)
        m = re.search(r'\bmake -o \.venv/\.installed run(?: ARGS="([^"]*)")?', line)
        if m:
            args = " ".join([m.group(1) or "", *vehicle_opts]).strip()
            line = line[:m.start()] + f'make -o .venv/.installed run ARGS="{args}"' + line[m.end():]
        return line


def plan(steps: list[Step], ports: Ports) -> list[Step]:
    """The README's steps as they run here: ports moved, make demo added after make run, make test skipped."""
    out = []
    for s in steps:
        first = s.text.split("#", 1)[0].strip()
        if s.kind == "python":
            out.append(s)
        elif first.startswith("make test"):
            out.append(Step(s.section, s.text, "skip", detail="the test suite itself (make test runs it)"))
        elif re.search(r"\b(?!127\.0\.0\.1\b)\d+\.\d+\.\d+\.\d+\b", first):
            out.append(Step(s.section, s.text, "skip", detail="needs another machine (its address is not loopback)"))
        elif first.startswith("mavproxy.py"):
            out.append(Step(s.section, ports.rewrite(first), "mavproxy"))
        elif re.match(r"rov-gcs\b.*\bview\b", first) and not first.endswith("&"):
            line = ports.rewrite(first) + (f" --web-port {free_port(socket.SOCK_STREAM)} --grpc-port "
                                           f"{free_port(socket.SOCK_STREAM)} --zenoh tcp/127.0.0.1:{ports.zenoh}")
            out.append(Step(s.section, line, "serves"))
        else:
            line = ports.rewrite(first)
            starts_vehicle = first.startswith(("make run", "rov-vehicle"))
            if first.startswith("make run") and not line.endswith("&"):
                line += " &"                       # it holds a terminal's prompt
            if starts_vehicle:
                # Stop the vehicle started before (the README says to: two would share a store), then start this
                # one and see that it still runs a few seconds later (its one-line reason on stderr if not).
                line = (f"kill -- -$VEHICLE 2>/dev/null; sleep 1; {line} VEHICLE=$!; sleep 5; kill -0 $VEHICLE "
                        f"2>/dev/null")
            elif line.endswith("&"):
                line = f"{line} JOB=$!; sleep 3; kill -0 $JOB 2>/dev/null"
            out.append(Step(s.section, line))
            if starts_vehicle:
                # as a person waits for the console to say it is up (a first start compiles for a while)
                out.append(Step(s.section, f"rov-gcs --connect udpin:127.0.0.1:{ports.mavlink[14550]} --timeout 600 "
                                           f"wait ready --timeout 600", kind="wait"))
            if first.startswith("make run"):
                out.append(Step(s.section, "make -o .venv/.installed demo"))
                out.append(Step(s.section, f"make -o .venv/.installed demo DEMO_PORT={ports.mavlink[14550]}",
                                expect_failure="already receives from"))
    return out


class Shell:
    """One bash session: each step's stdout and stderr go to files, its exit status comes back on stdout."""

    def __init__(self, cwd: Path, env: dict):
        self.cwd = cwd
        self.proc = subprocess.Popen(["bash", "--norc", "--noprofile"], cwd=cwd, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, bufsize=1,
                                     start_new_session=True)
        self.proc.stdin.write("set -m\n")      # job control: each `&` job its own process group, killable whole
        self.n = 0

    def run(self, line: str, timeout: float) -> tuple[int | None, str, str]:
        self.n += 1
        out, err = self.cwd / f".walk-{self.n}.out", self.cwd / f".walk-{self.n}.err"
        self.proc.stdin.write(f"{{ {line}\n}} > {out} 2> {err} < /dev/null; echo __RC=$?\n")
        self.proc.stdin.flush()
        deadline = time.monotonic() + timeout
        code = None
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 1.0)
            if ready:
                got = self.proc.stdout.readline()
                if got.startswith("__RC="):
                    code = int(got[5:])
                    break
                if not got:
                    break
        read = (lambda p: p.read_text(errors="replace") if p.exists() else "")
        return code, read(out), read(err)

    def close(self) -> None:
        """End every job the session started (each is its own process group), then the session."""
        self.proc.stdin.write("for j in $(jobs -p); do kill -- -$j; done; exit\n")
        self.proc.stdin.flush()
        try:
            self.proc.wait(20)
            return
        except subprocess.TimeoutExpired:
            pass
        try:
            os.killpg(self.proc.pid, 15)
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, 9)


def judge(step: Step, code: int | None, out: str, err: str) -> None:
    lines = [x for x in err.strip().splitlines() if x.strip()]
    if code is None:
        step.outcome, step.detail = "BROKEN", f"no end within {STEP_TIMEOUT_S:g} s"
    elif "Traceback (most recent call last)" in err:
        step.outcome, step.detail = "BROKEN", "a traceback: " + (lines[-1] if lines else "")
    elif step.expect_failure:
        reason = next((x for x in lines if step.expect_failure in x), lines[-1] if lines else "")
        ok = code != 0 and step.expect_failure in err
        step.outcome = "fails (as it must)" if ok else "BROKEN"
        step.detail = reason if ok else f"expected a refusal naming {step.expect_failure!r}; exit {code}: {reason}"
    elif code == 0:
        step.outcome, step.detail = "works", (out.strip().splitlines() or [""])[-1][:160]
    else:
        reasons = [x for x in lines if not x.startswith(("make:", "make[", "WARNING", "  "))]
        if len(reasons) == 1:
            step.outcome, step.detail = "fails", reasons[0]
        else:
            step.outcome, step.detail = "BROKEN", f"exit {code}, {len(reasons)} lines: " + " | ".join(reasons[-3:])


def run_mavproxy(step: Step, cwd: Path, env: dict) -> None:
    cmd = step.text.split() + ["--non-interactive"]
    try:
        p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=20)
        text = p.stdout + p.stderr
    except subprocess.TimeoutExpired as e:
        text = (e.stdout or b"").decode(errors="replace") if isinstance(e.stdout, bytes) else (e.stdout or "")
    connected = re.search(r"Detected vehicle|online system|ArduSub|MANUAL", text)
    step.outcome = "works" if connected else "BROKEN"
    step.detail = "MAVProxy connected (ran 20 s, it is interactive)" if connected else text.strip()[-160:]


def run_server(step: Step, cwd: Path, env: dict, seconds: float = 300.0) -> None:
    """A command that serves until interrupted (rov-gcs view): works once it prints where to open it."""
    proc = subprocess.Popen(["bash", "-c", step.text], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    seen: list[str] = []
    deadline = time.monotonic() + seconds
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if select.select([proc.stdout], [], [], 1.0)[0]:
                line = proc.stdout.readline()
                seen.append(line.strip())
                if "open http" in line:
                    step.outcome, step.detail = "works", line.strip() + " (it serves until interrupted: stopped)"
                    return
        step.outcome = "BROKEN"
        step.detail = f"exit {proc.poll()} before it served: " + " | ".join(x for x in seen[-3:] if x)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGINT)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()


def walk(scratch: Path, only: list[str] | None = None, say=print) -> list[Step]:
    clone = scratch / "clone"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(REPO), str(clone)], check=True)
    home = scratch / "home"
    home.mkdir(exist_ok=True)
    (clone / ".venv").symlink_to(VENV)        # `make` and `source .venv/bin/activate` find the installed tools
    env = dict(os.environ, HOME=str(home), PATH=f"{VENV / 'bin'}:{os.environ['PATH']}", PYTHONPATH=str(clone),
               MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    env.pop("VIRTUAL_ENV", None)
    ports = Ports()
    steps = plan(readme_steps((clone / "README.md").read_text()), ports)
    if only:
        steps = [s for s in steps if any(o.lower() in s.section.lower() for o in only)]
    say(f"walkthrough: {len(steps)} steps in {clone}; MAVLink ports {ports.mavlink}, zenoh {ports.zenoh}")
    shell = Shell(clone, env)
    try:
        for i, step in enumerate(steps, 1):
            t0 = time.monotonic()
            if step.kind == "skip":
                step.outcome = "skipped"
            elif step.kind == "mavproxy":
                run_mavproxy(step, clone, env)
            elif step.kind == "serves":
                run_server(step, clone, env)
            elif step.kind == "wait":
                judge(step, *shell.run(step.text, STEP_TIMEOUT_S))
                step.detail = "(the walkthrough's own step: the vehicle is up) " + step.detail
            elif step.kind == "python":
                script = clone / f".walk-block-{i}.py"
                script.write_text(step.text + "\n")
                judge(step, *shell.run(f"python {script.name}", STEP_TIMEOUT_S))
            else:
                judge(step, *shell.run(step.text, STEP_TIMEOUT_S))
            step.seconds = time.monotonic() - t0
            first = step.text.splitlines()[0][:100]
            say(f"[{i:2d}] {step.outcome:<18} {step.seconds:6.1f} s  {first}" + (f"\n      {step.detail}" if step.detail else ""))
    finally:
        shell.close()
    return steps


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--keep", type=Path, default=None, help="scratch directory to use and keep (default: a temporary one)")
    p.add_argument("--only", nargs="+", default=None, metavar="SECTION", help="only the steps under these headings")
    p.add_argument("--list", action="store_true", help="print the steps as they would run, and stop")
    args = p.parse_args(argv)
    if args.list:
        for s in plan(readme_steps((REPO / "README.md").read_text()), Ports()):
            print(f"{s.section[:28]:<28} {s.kind:<8} {s.text.splitlines()[0]}")
        return 0
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))      # so the session's jobs are stopped on the way out
    scratch = args.keep or Path(tempfile.mkdtemp(prefix="walkthrough-"))
    if args.keep and scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir(parents=True, exist_ok=True)
    try:
        steps = walk(scratch, args.only)
    finally:
        if args.keep is None:
            shutil.rmtree(scratch, ignore_errors=True)
    broken = [s for s in steps if s.outcome == "BROKEN"]
    counts = {o: sum(s.outcome == o for s in steps) for o in dict.fromkeys(s.outcome for s in steps)}
    print("walkthrough: " + ", ".join(f"{n} {o}" for o, n in counts.items()))
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
