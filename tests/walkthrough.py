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
- runs `make test` with `-m "not slow"` (the inner loop through make) but skips the whole suite (`make test`
  as it is, or with an empty PYTEST_ARGS: CI's step) unless --suite is given;
- runs MAVProxy for 20 s (it is interactive), passing if it connected; `rov-gcs view` (it serves until
  interrupted) runs until it prints its URL, on free ports;
- runs the multi-machine Dask recipe on this machine: the scheduler on 127.0.0.1 and a free port instead of
  10.0.0.1:8786, the workers beside it (bound to 127.0.0.1, no dashboard), both in the background until
  the walkthrough ends, and the campaign against them.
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
SUITE_TIMEOUT_S = 3600.0      # a test-suite step: 1000 tests take 10-20 min on two loaded cores


@dataclass
class Step:
    section: str
    text: str                 # what the README says
    kind: str = "sh"          # sh, python, skip, mavproxy
    expect_failure: str = ""  # a step that must fail, with this in its reason
    timeout_s: float = STEP_TIMEOUT_S
    suite: bool = False       # a pytest run: a failure is broken, named by its failed tests and pytest's summary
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
        self.dask = free_port(socket.SOCK_STREAM)

    def to_loopback(self, line: str) -> str:
        """A Dask recipe line for other machines (10.0.0.1:8786) as it runs on this one: 127.0.0.1 and a free
        port; a worker bound to 127.0.0.1 without a dashboard (its default listens on every interface)."""
        line = re.sub(r"\b(?!127\.0\.0\.1\b)\d+\.\d+\.\d+\.\d+\b", "127.0.0.1", line)
        line = re.sub(r"\b8786\b", str(self.dask), line)
        if line.startswith("dask worker"):
            line += " --host 127.0.0.1 --no-dashboard"
        return line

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


SUITE_SKIPPED = ("the whole test suite (CI's step; `make walkthrough WALK_ARGS=--suite` runs it here "
                 "too); its fast part (-m \"not slow\") is a step of its own")


FAST_SKIPPED = ("the same tests as the README's `make test PYTEST_ARGS='... -m \"not slow\"'`, which runs below (on three "
                "workers); `--suite` runs this one too")


def plan(steps: list[Step], ports: Ports, suite: bool = False) -> list[Step]:
    """The README's steps as they run here: ports moved, make demo added after make run, the whole suite
    skipped unless `suite`, the Dask cluster recipe on loopback."""
    out = []
    for s in steps:
        first = s.text.split("#", 1)[0].strip()
        if s.kind == "python":
            out.append(s)
        elif first.startswith("make test") and not suite and "not slow" not in first:
            out.append(Step(s.section, s.text, "skip", detail=SUITE_SKIPPED))
        elif re.search(r"-m pytest\b.*-m \"not slow\"$", first) and not suite and any(
                x.text.startswith("make test") and "not slow" in x.text for x in steps):
            out.append(Step(s.section, s.text, "skip", detail=FAST_SKIPPED))
        elif first.startswith(("dask scheduler", "dask worker")):
            line = ports.to_loopback(first)
            out.append(Step(s.section, f"{line} & JOB=$!; sleep 3; kill -0 $JOB 2>/dev/null"))
            workers = re.search(r"--nworkers (\d+)", line)
            wanted = int(workers.group(1)) if workers else 0
            # as a person waits for the scheduler to listen, then for the workers to join it
            joined = f"c.wait_for_workers({wanted}, timeout=300); " if wanted else ""
            out.append(Step(s.section, f"python -c \"from distributed import Client; c = Client('tcp://127.0.0.1:"
                                       f"{ports.dask}', timeout='120s'); {joined}print('scheduler', "
                                       f"c.scheduler.address, len(c.scheduler_info()['workers']), 'workers'); "
                                       f"c.close()\"", kind="wait"))
        elif "--scheduler" in first and re.search(r"\b(?!127\.0\.0\.1\b)\d+\.\d+\.\d+\.\d+\b", first):
            out.append(Step(s.section, ports.rewrite(ports.to_loopback(first))))
        elif re.search(r"\b(?!127\.0\.0\.1\b)\d+\.\d+\.\d+\.\d+\b", first):
            out.append(Step(s.section, s.text, "skip", detail="needs another machine (its address is not loopback)"))
        elif first.startswith("mavproxy.py"):
            out.append(Step(s.section, ports.rewrite(first), "mavproxy"))
        elif re.match(r"rov-gcs\b.*\bview\b", first) and not first.endswith("&"):
            line = ports.rewrite(first) + (f" --web-port {free_port(socket.SOCK_STREAM)} --grpc-port "
                                           f"{free_port(socket.SOCK_STREAM)} --zenoh tcp/127.0.0.1:{ports.zenoh}")
            out.append(Step(s.section, line, "serves"))
        elif "pytest" in first or first.startswith("make test"):
            out.append(Step(s.section, ports.rewrite(first), timeout_s=SUITE_TIMEOUT_S, suite=True))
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


def children(pid: int) -> list[int]:
    """The pids whose parent is pid (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


class Shell:
    """One bash session: each step's stdout and stderr go to files, its exit status comes back on stdout.
    Under `set -m` every command the session runs, in the foreground or as an `&` job, is a process group of its
    own: a step that overruns its time is stopped by signalling the groups that are not the session's jobs."""

    def __init__(self, cwd: Path, env: dict):
        self.cwd = cwd
        self.proc = subprocess.Popen(["bash", "--norc", "--noprofile"], cwd=cwd, env=env, stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, bufsize=1,
                                     start_new_session=True)
        self.proc.stdin.write("set -m\n")      # job control: each `&` job its own process group, killable whole
        self.n = 0
        self.jobs: set[int] = set()              # the running `&` jobs' process groups, as `jobs -p` last gave them
        self.busy = False

    def _reply(self, deadline: float) -> int | None:
        """Read the session's stdout up to the end of a step (`__RC=status __JOBS=pgids`); the status, None if the
        deadline came first."""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([self.proc.stdout], [], [], 1.0)
            if not ready:
                continue
            got = self.proc.stdout.readline()
            if not got:
                break
            if got.startswith("__RC="):            # one line: select() cannot see a second one already buffered
                rc, jobs = got[5:].split("__JOBS=")
                self.jobs = {int(x) for x in jobs.split()}
                self.busy = False
                return int(rc)
        return None

    def stop_foreground(self) -> None:
        """End what the session runs in the foreground (SIGTERM, then SIGKILL) and wait for it to answer."""
        for sig, grace in ((signal.SIGTERM, 20.0), (signal.SIGKILL, 20.0)):
            for child in children(self.proc.pid):
                if child not in self.jobs:
                    try:
                        os.killpg(child, sig)
                    except (ProcessLookupError, PermissionError):
                        pass
            if self._reply(time.monotonic() + grace) is not None or not self.busy:
                return

    def run(self, line: str, timeout: float) -> tuple[int | None, str, str]:
        self.n += 1
        out, err = self.cwd / f".walk-{self.n}.out", self.cwd / f".walk-{self.n}.err"
        self.busy = True
        self.proc.stdin.write(f"{{ {line}\n}} > {out} 2> {err} < /dev/null; __rc=$?; __j=$(jobs -p); "
                              f"printf '__RC=%s __JOBS=%s\\n' \"$__rc\" \"${{__j//$'\\n'/ }}\"\n")
        self.proc.stdin.flush()
        code = self._reply(time.monotonic() + timeout)
        if code is None and self.busy:
            self.stop_foreground()        # so the next step does not run behind this one (or read its status)
        read = (lambda p: p.read_text(errors="replace") if p.exists() else "")
        return code, read(out), read(err)

    def close(self) -> None:
        """End every job the session started (each is its own process group), then the session."""
        if self.busy:
            self.stop_foreground()
        self.proc.stdin.write("for j in $(jobs -p); do kill -- -$j; done; exit\n")
        self.proc.stdin.flush()
        try:
            self.proc.wait(20)
            return
        except subprocess.TimeoutExpired:
            pass
        for group in [*children(self.proc.pid), *self.jobs]:
            try:
                os.killpg(group, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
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
        step.outcome, step.detail = "BROKEN", f"no end within {step.timeout_s:g} s (stopped)"
    elif "Traceback (most recent call last)" in err:
        step.outcome, step.detail = "BROKEN", "a traceback: " + (lines[-1] if lines else "")
    elif step.expect_failure:
        reason = next((x for x in lines if step.expect_failure in x), lines[-1] if lines else "")
        ok = code != 0 and step.expect_failure in err
        step.outcome = "fails (as it must)" if ok else "BROKEN"
        step.detail = reason if ok else f"expected a refusal naming {step.expect_failure!r}; exit {code}: {reason}"
    elif code == 0:
        step.outcome, step.detail = "works", (out.strip().splitlines() or [""])[-1][:160]
    elif step.suite:
        printed = out.strip().splitlines()
        failed = [x.split(" - ")[0] for x in printed if x.startswith(("FAILED ", "ERROR "))]
        step.outcome, step.detail = "BROKEN", " | ".join([*failed[:5], (printed or [f"exit {code}"])[-1]])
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
        # Ctrl-C, as in a terminal; then what a patient user would do. SIGKILL would leave its children running.
        for sig, grace in ((signal.SIGINT, 60), (signal.SIGTERM, 20), (signal.SIGKILL, 20)):
            if proc.poll() is not None:
                break
            os.killpg(proc.pid, sig)
            try:
                proc.wait(grace)
            except subprocess.TimeoutExpired:
                pass


def walk(scratch: Path, only: list[str] | None = None, say=print, suite: bool = False) -> list[Step]:
    clone = scratch / "clone"
    subprocess.run(["git", "clone", "-q", "--no-hardlinks", str(REPO), str(clone)], check=True)
    home = scratch / "home"
    home.mkdir(exist_ok=True)
    (clone / ".venv").symlink_to(VENV)        # `make` and `source .venv/bin/activate` find the installed tools
    env = dict(os.environ, HOME=str(home), PATH=f"{VENV / 'bin'}:{os.environ['PATH']}", PYTHONPATH=str(clone),
               MPLBACKEND="Agg", PYTHONUNBUFFERED="1")
    env.pop("VIRTUAL_ENV", None)
    ports = Ports()
    steps = plan(readme_steps((clone / "README.md").read_text()), ports, suite)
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
                judge(step, *shell.run(step.text, step.timeout_s))
                step.detail = "(the walkthrough's own step: it is up) " + step.detail
            elif step.kind == "python":
                script = clone / f".walk-block-{i}.py"
                script.write_text(step.text + "\n")
                judge(step, *shell.run(f"python {script.name}", step.timeout_s))
            else:
                judge(step, *shell.run(step.text, step.timeout_s))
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
    p.add_argument("--suite", action="store_true", help="run the whole test suite too (`make test`)")
    args = p.parse_args(argv)
    if args.list:
        for s in plan(readme_steps((REPO / "README.md").read_text()), Ports(), args.suite):
            print(f"{s.section[:28]:<28} {s.kind:<8} {s.text.splitlines()[0]}")
        return 0
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))      # so the session's jobs are stopped on the way out
    scratch = args.keep or Path(tempfile.mkdtemp(prefix="walkthrough-"))
    if args.keep and scratch.exists():
        shutil.rmtree(scratch)
    scratch.mkdir(parents=True, exist_ok=True)
    try:
        steps = walk(scratch, args.only, suite=args.suite)
    finally:
        if args.keep is None:
            shutil.rmtree(scratch, ignore_errors=True)
    broken = [s for s in steps if s.outcome == "BROKEN"]
    counts = {o: sum(s.outcome == o for s in steps) for o in dict.fromkeys(s.outcome for s in steps)}
    print("walkthrough: " + ", ".join(f"{n} {o}" for o, n in counts.items()))
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
