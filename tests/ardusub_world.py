"""The real ArduSub SITL (../shared/tools/ardusub) flying our plant: the processes of one test world.

`rov-vehicle --ardupilot-json` (our plant, its truth on Zenoh) and `ardusub --model JSON` (the real
firmware, MAVLink on tcp:127.0.0.1:5760) in a scratch directory. ardusub binds every interface, so it is
started only inside a private network namespace that has nothing but loopback (in-netns); `skip_reason()`
says why the tests cannot run here otherwise.
"""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from gcs_tools.processes import stop

ROOT = Path(__file__).resolve().parents[1]
ZENOH = "tcp/127.0.0.1:7447"
MAVLINK = "tcp:127.0.0.1:5760"
HOME = "33.810313,-118.393867,0,0"


def tools_dir() -> Path | None:
    """ARDUSUB_TOOLS, else ../shared/tools/ardusub beside the repository (CI's layout), else beside its parent
    (a git worktree one level further down); None when there is none."""
    candidates = [Path(os.environ["ARDUSUB_TOOLS"])] if os.environ.get("ARDUSUB_TOOLS") else []
    candidates += [ROOT.parent / "shared" / "tools" / "ardusub", ROOT.parent.parent / "shared" / "tools" / "ardusub"]
    return next((c for c in candidates if (c / "ardusub").is_file()), None)


def in_private_netns() -> bool:
    """True when the only network interface is loopback (in-netns): nothing outside can reach ardusub."""
    try:       # /proc/self/net is the calling process's namespace (/sys/class/net may be the host's)
        lines = Path("/proc/self/net/dev").read_text().splitlines()[2:]
    except OSError:
        return False
    return [line.split(":")[0].strip() for line in lines] == ["lo"]


def skip_reason() -> str | None:
    if tools_dir() is None:
        return "no ArduSub SITL: ../shared/tools/ardusub is absent (or set ARDUSUB_TOOLS)"
    if not in_private_netns():
        return ("ardusub binds every interface: run these tests inside ../shared/tools/ardusub/in-netns "
                "(.ci/run does)")
    return None


class World:
    """Our plant and the real ArduSub in tmp; call close() (kills both)."""

    def __init__(self, tmp: Path, current: str = "0.2,0,0", speedup: int = 100):
        self.tmp, self.speedup = tmp, speedup
        self.tools = tools_dir()
        self.plant_log = open(tmp / "plant.log", "w")
        self.plant = subprocess.Popen([sys.executable, "-m", "sim.sitl", "--ardupilot-json", "127.0.0.1:9002",
                                       "--current", current, "--zenoh-listen", ZENOH],
                                      stdout=self.plant_log, stderr=subprocess.STDOUT, cwd=ROOT)
        self.sitl = None
        self.starts = 0
        self._wait_for_plant()
        self.start_ardusub()

    def _wait_for_plant(self) -> None:
        import time
        deadline = time.monotonic() + 60
        while "ArduPilot JSON physics on udp" not in (self.tmp / "plant.log").read_text():
            if self.plant.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"rov-vehicle --ardupilot-json did not start:\n{self.plant_log_text()}")
            time.sleep(0.1)

    def plant_log_text(self) -> str:
        return (self.tmp / "plant.log").read_text()

    def start_ardusub(self) -> None:
        self.starts += 1
        defaults = f"{self.tools}/defaults/sub-6dof.parm,{ROOT}/params/ardusub_json.parm"
        self.sitl_log = open(self.tmp / f"ardusub-{self.starts}.log", "w")
        self.sitl = subprocess.Popen([str(self.tools / "ardusub"), "--model", "JSON:127.0.0.1", "--speedup",
                                      str(self.speedup), "-I0", "-w", "--defaults", defaults, "--home", HOME],
                                     cwd=self.tmp, stdout=self.sitl_log, stderr=subprocess.STDOUT)

    def kill_ardusub(self) -> None:
        self.sitl.kill()
        self.sitl.wait(10)
        self.sitl_log.close()

    def close(self) -> None:
        stop(self.sitl, self.plant)
        self.sitl_log.close()
        self.plant_log.close()
