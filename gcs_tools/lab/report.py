"""What every lab command shares: the Markdown report with PNG plots, the JSON file, and spreading
independent runs over worker processes (with a tqdm progress bar on stderr when it is a terminal)."""
from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import matplotlib
from tqdm import tqdm

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after the backend is chosen)

DEFAULT_SEED = 1
DEFAULTS_LABEL = "built-in SITL defaults (no --params file)"


def param_set(path: str | Path | None) -> dict:
    """Which parameter set a run flew: {'file', 'sha256', 'label'}; file None = the built-in defaults.
    The hash is of the file's bytes, so two reports that name the same hash flew the same gains."""
    if path is None:
        return {"file": None, "sha256": None, "label": DEFAULTS_LABEL}
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no parameter file {path}")
    sha = hashlib.sha256(path.read_bytes()).hexdigest()
    return {"file": str(path), "sha256": sha, "label": f"{path} (sha256 {sha[:12]}) over the built-in defaults"}


def step_band(ax, target: float, half_width: float, label: str | None = None) -> None:
    """The target line and the settling band target +- half_width, shaded, on a step plot."""
    ax.axhspan(target - half_width, target + half_width, color="tab:green", alpha=0.15, lw=0, label=label)
    ax.axhline(target, color="k", lw=0.6)


class Report:
    """A Markdown report in `<out>/report.md` with figures saved next to it as PNG."""

    def __init__(self, out: str | Path, title: str, params: dict | None = None, definitions: bool = True) -> None:
        """params: param_set() of what the runs flew, stated at the top; definitions: state metrics.DEFINITIONS."""
        from gcs_tools.lab.metrics import DEFINITIONS
        self.out = Path(out)
        self.out.mkdir(parents=True, exist_ok=True)
        self.lines = [f"# {title}", ""]
        if params is not None:
            self.lines += [f"Parameters flown: {params['label']}.", ""]
        if definitions:
            self.lines += [DEFINITIONS, ""]

    def text(self, *paragraphs: str) -> None:
        for p in paragraphs:
            self.lines += [p, ""]

    def heading(self, text: str, level: int = 2) -> None:
        self.lines += ["#" * level + " " + text, ""]

    def table(self, header: Sequence[str], rows: Iterable[Sequence[str]]) -> None:
        self.lines.append("| " + " | ".join(header) + " |")
        self.lines.append("|" + "---|" * len(header))
        self.lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
        self.lines.append("")

    def figure(self, fig, name: str, caption: str) -> Path:
        path = self.out / f"{name}.png"
        fig.savefig(path, dpi=90, bbox_inches="tight")
        plt.close(fig)
        self.lines += [f"![{caption}]({path.name})", "", f"*{caption}*", ""]
        return path

    def write(self) -> Path:
        path = self.out / "report.md"
        path.write_text("\n".join(self.lines))
        return path


def finite_json(value):
    """inf / nan are not JSON: write them as null (the Markdown tables show 'inf')."""
    if isinstance(value, dict):
        return {k: finite_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_json(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: str | Path | None, data: dict) -> None:
    if path is not None:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_text(json.dumps(finite_json(data), indent=2, sort_keys=True))


def run_all(fn: Callable, jobs: Sequence, workers: int = 1, label: str = "runs", quiet: bool = False) -> list:
    """fn(job) for every job, in order, on `workers` Dask worker processes (1: in this process; the lab's one
    engine, gcs_tools/lab/campaign/engine.py); results in job order.

    Each job carries its own seed, so the results do not depend on the number of workers."""
    from gcs_tools.lab.campaign.engine import run_all as engine_run_all
    # tqdm on stderr: runs done, rate and ETA; disable=None keeps it quiet when stderr is not a terminal.
    with tqdm(total=len(jobs), desc=label, unit="run", disable=True if quiet else None) as bar:
        return engine_run_all(fn, jobs, workers, lambda done: bar.update(done - bar.n))
