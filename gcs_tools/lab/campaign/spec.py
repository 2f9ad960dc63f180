"""A campaign spec: one TOML file naming an experiment and its factors (docs/campaigns.md).

    [campaign]
    experiment = "helix"          # step | setpoint | helix | mission | depth_hold
    samples = 20                  # N samples of the factors, or "grid" (the full grid of lists and ranges)
    seeds = [1, 3]                # every sample (grid point) flown with each seed of this range
    [experiment]                  # the experiment's own settings (EXPERIMENTS below)
    turns = 0.25
    [water]
    current_speed = { uniform = [0.0, 0.3] }
    [autopilot]
    PSC_POSXY_P = [1.0, 2.0]

Each value is a factor: a fixed value; a list (grid: every value; samples: one drawn uniformly); a range
{ range = [lo, hi], steps = n } (grid: n points from lo to hi; samples: uniform in [lo, hi]); or a seeded
distribution { uniform = [lo, hi] }, { normal = [mean, std] }, { lognormal = [mu, sigma] } (samples only).
Sample k draws its factors, in sorted key order, from SeedSequence([sample_seed, k]), so each sample is
fixed by the spec alone. Everything is checked before any run starts: SpecError names the file, line and key.
"""
from __future__ import annotations

import itertools
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sim.sitl.lab import DOFS, NOISE_FIELDS, VEHICLE_SCALES, sitl_definitions

EXPERIMENTS = {
    "step": {"dof": "z", "size": 0.0, "seconds": 10.0, "pre_s": 5.0, "active": "all"},
    "setpoint": {"dof": "z", "size": 10.0, "band_pct": 1.0, "tail_s": 2.0},
    "helix": {"radius": 10.0, "depth_per_rad": 0.2, "turns": 1.0, "speed": 0.5, "max_error_m": 1.0},
    "mission": {"file": "", "speed": 0.5, "timeout_s": 600.0, "max_error_m": 2.0},
    "depth_hold": {"depth": 5.0, "seconds": 30.0, "max_error_m": 0.2},
}
SECTIONS = {
    "water": {"current_speed": 0.0, "current_direction_deg": 0.0, "current_down": 0.0,
              "variation_std": 0.0, "variation_tau_s": 60.0},
    "vehicle": {k: 1.0 for k in VEHICLE_SCALES},
    "sensors": {**{f"{k}_noise": 1.0 for k in NOISE_FIELDS},
                "dvl_dropout_start_s": 0.0, "dvl_dropout_s": 0.0,
                "position_dropout_start_s": 0.0, "position_dropout_s": 0.0,
                "stuck_thruster": -1, "stuck_command": 0.0},
    "autopilot": {"feedback": "ekf", "parm": ""},
}
CHOICES = {("experiment", "dof"): DOFS, ("experiment", "active"): ("all", "alone"),
           ("autopilot", "feedback"): ("ekf", "truth")}
CAMPAIGN_KEYS = {"experiment", "samples", "seeds", "sample_seed", "vehicle", "name"}
DISTRIBUTIONS = ("uniform", "normal", "lognormal")
PARAMS = {d.name: d for d in sitl_definitions("bluerov2_heavy")}


class SpecError(ValueError):
    """A spec that cannot run; the message names the file, the line and the key."""


@dataclass(frozen=True)
class Factor:
    """One input: kind "fixed" (values[0]), "list", "range" (values = (lo, hi), steps), or a distribution."""
    key: str                  # "section.name"
    kind: str
    values: tuple
    steps: int = 0

    @property
    def on_grid(self) -> bool:
        return self.kind == "list" or (self.kind == "range" and self.steps > 0)

    def grid(self) -> list:
        if self.kind == "list":
            return list(self.values)
        if self.kind == "range":
            return [float(v) for v in np.linspace(self.values[0], self.values[1], self.steps)]
        return [self.values[0]]

    def draw(self, rng: np.random.Generator):
        if self.kind == "fixed":
            return self.values[0]
        if self.kind == "list":
            return self.values[int(rng.integers(len(self.values)))]
        a, b = self.values
        if self.kind in ("range", "uniform"):
            return float(rng.uniform(a, b))
        if self.kind == "normal":
            return float(rng.normal(a, b))
        return float(rng.lognormal(a, b))


@dataclass(frozen=True)
class Spec:
    path: str
    name: str
    experiment: str
    samples: int | None       # None: the full grid
    seeds: tuple[int, int]
    sample_seed: int
    vehicle: str
    factors: tuple[Factor, ...]

    def runs(self) -> list[dict]:
        """Every run's inputs, in run order: {"run": i, "seed": s, "campaign.experiment": ..., "section.key": v}."""
        if self.samples is None:
            axes = [f.grid() for f in self.factors]
            points = [dict(zip([f.key for f in self.factors], combo)) for combo in itertools.product(*axes)]
        else:
            points = []
            for k in range(self.samples):
                rng = np.random.default_rng(np.random.SeedSequence([self.sample_seed, k]))
                points.append({f.key: f.draw(rng) for f in self.factors})
        base = {"campaign.experiment": self.experiment, "campaign.vehicle": self.vehicle}
        out = []
        for point in points:
            for seed in range(self.seeds[0], self.seeds[1] + 1):
                out.append({"run": len(out), "seed": seed, **base, **point})
        return out


def _line_of(text: str, section: str, key: str | None) -> int:
    """The line (1-based) of `key` in table [section] of the TOML text (or of the table header); 0 if not found."""
    current, header = None, 0
    pattern = re.compile(rf'^\s*("?){re.escape(key)}\1\s*=') if key else None
    for number, line in enumerate(text.splitlines(), start=1):
        m = re.match(r"^\s*\[([^\[\]]+)\]", line)
        if m:
            current = m.group(1).strip()
            if current == section and header == 0:
                header = number
            continue
        if current == section and pattern is not None and pattern.match(line):
            return number
    return header


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


class _Checker:
    def __init__(self, path: str, text: str) -> None:
        self.path, self.text = path, text

    def fail(self, section: str, key: str | None, message: str):
        line = _line_of(self.text, section, key)
        where = f"[{section}] {key}" if key else f"[{section}]"
        raise SpecError(f"{self.path}:{line}: {where}: {message}")

    def value(self, section: str, key: str, v, default) -> None:
        """A single value of the factor: the default's type; numbers finite; choices and parameter ranges."""
        if isinstance(default, str):
            if not isinstance(v, str):
                self.fail(section, key, f"expected a string, got {v!r}")
            choices = CHOICES.get((section, key))
            if choices and v not in choices:
                self.fail(section, key, f"{v!r} is not one of {', '.join(choices)}")
            return
        if not _number(v) or not math.isfinite(v):
            self.fail(section, key, f"expected a finite number, got {v!r}")
        if isinstance(default, int) and not isinstance(default, bool) and v != int(v):
            self.fail(section, key, f"expected an integer, got {v!r}")
        if section == "autopilot":
            d = PARAMS[key]
            if not d.min <= v <= d.max:
                self.fail(section, key, f"{v!r} is outside the parameter's range {d.min}..{d.max} {d.units}")

    def factor(self, section: str, key: str, raw, default, sampled: bool) -> Factor:
        name = f"{section}.{key}"
        cast = (lambda v: v) if isinstance(default, str) else (int if isinstance(default, int) else float)
        if isinstance(raw, list):
            if not raw:
                self.fail(section, key, "an empty list")
            for v in raw:
                self.value(section, key, v, default)
            return Factor(name, "list", tuple(cast(v) for v in raw))
        if isinstance(raw, dict):
            kinds = sorted(set(raw) - {"steps"})
            if len(kinds) != 1 or kinds[0] not in ("range", *DISTRIBUTIONS):
                self.fail(section, key, f"a table factor needs one of range, {', '.join(DISTRIBUTIONS)} "
                                        f"(range may add steps), got {sorted(raw)}")
            kind, pair = kinds[0], raw[kinds[0]]
            if isinstance(default, str):
                self.fail(section, key, f"{kind} is for numbers; give a list of strings")
            if not (isinstance(pair, list) and len(pair) == 2 and all(_number(v) for v in pair)):
                self.fail(section, key, f"{kind} needs two numbers, got {pair!r}")
            if not all(math.isfinite(v) for v in pair):
                self.fail(section, key, f"{kind} {pair!r} has a NaN or infinite bound")
            steps = raw.get("steps", 0)
            if "steps" in raw and (kind != "range" or not isinstance(steps, int) or steps < 1):
                self.fail(section, key, f"steps belongs to a range and must be an integer >= 1, got {steps!r}")
            if kind in ("range", "uniform") and pair[0] > pair[1]:
                self.fail(section, key, f"{kind} bounds must be [low, high], got {pair!r}")
            if kind in ("normal", "lognormal") and pair[1] < 0:
                self.fail(section, key, f"{kind} needs a standard deviation >= 0, got {pair[1]!r}")
            if kind == "range":
                for v in pair:
                    self.value(section, key, v, default)
            if not sampled and not (kind == "range" and steps > 0):
                self.fail(section, key, f"a {kind} has no grid: give samples = N in [campaign]"
                                        + (" or steps = n" if kind == "range" else ""))
            if isinstance(default, int):
                self.fail(section, key, "an integer factor takes a value or a list")
            return Factor(name, kind, (float(pair[0]), float(pair[1])), int(steps))
        self.value(section, key, raw, default)
        return Factor(name, "fixed", (cast(raw),))


FILES = ("experiment.file", "autopilot.parm")


def _resolved(f: Factor, folder: Path, c: _Checker) -> Factor:
    """A file factor with each path made absolute: relative to the spec's folder, else to the working folder
    (so a row replays from anywhere)."""
    out = []
    for v in f.values:
        if v:
            p = Path(v) if Path(v).is_absolute() else folder / v
            p = p if p.is_file() else Path(v)
            if not p.is_file():
                c.fail(*f.key.split("."), f"file {v!r} not found (nor in {folder})")
            v = str(p.resolve())
        out.append(v)
    return Factor(f.key, f.kind, tuple(out), f.steps)


def load(path: str | Path) -> Spec:
    """Parse and check a spec file; SpecError (file:line: [section] key: problem) for anything wrong."""
    path = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"{path}: cannot read: {getattr(e, 'strerror', None) or e}") from None
    return parse(text, path)


def parse(text: str, path: str = "<spec>") -> Spec:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    c = _Checker(path, text)
    for section in data:
        if section not in ("campaign", "experiment", *SECTIONS):
            c.fail(section, None, f"unknown table; known: campaign, experiment, {', '.join(SECTIONS)}")
        if not isinstance(data[section], dict):
            c.fail(section, None, "expected a table")
    camp = data.get("campaign")
    if camp is None:
        raise SpecError(f"{path}: missing the [campaign] table (experiment = ...)")
    for key in camp:
        if key not in CAMPAIGN_KEYS:
            c.fail("campaign", key, f"unknown key; known: {', '.join(sorted(CAMPAIGN_KEYS))}")
    experiment = camp.get("experiment")
    if experiment not in EXPERIMENTS:
        c.fail("campaign", "experiment", f"{experiment!r} is not one of {', '.join(EXPERIMENTS)}")
    samples = camp.get("samples", "grid")
    if samples != "grid" and (not isinstance(samples, int) or isinstance(samples, bool) or samples < 1):
        c.fail("campaign", "samples", f"must be \"grid\" or an integer >= 1, got {samples!r}")
    seeds = camp.get("seeds", [1, 1])
    if not (isinstance(seeds, list) and len(seeds) == 2 and all(isinstance(s, int) and s >= 0 for s in seeds)
            and seeds[0] <= seeds[1]):
        c.fail("campaign", "seeds", f"must be [first, last], integers 0 <= first <= last, got {seeds!r}")
    sample_seed = camp.get("sample_seed", 0)
    if not isinstance(sample_seed, int) or sample_seed < 0:
        c.fail("campaign", "sample_seed", f"must be an integer >= 0, got {sample_seed!r}")
    vehicle = camp.get("vehicle", "bluerov2_heavy")
    if not isinstance(vehicle, str):
        c.fail("campaign", "vehicle", f"expected a vehicle name or TOML path, got {vehicle!r}")
    sampled = samples != "grid"
    factors = []
    tables = {"experiment": EXPERIMENTS[experiment], **SECTIONS}
    for section, defaults in tables.items():
        given = data.get(section, {})
        for key, raw in given.items():
            if key not in defaults and not (section == "autopilot" and key in PARAMS):
                hint = ("a parameter name (docs/parameters.md) or " if section == "autopilot" else "")
                c.fail(section, key, f"unknown {'parameter or ' if section == 'autopilot' else ''}factor; "
                                     f"known: {hint}{', '.join(defaults)}")
        for key in sorted(set(defaults) | set(given)):
            default = defaults.get(key)
            if default is None:       # an autopilot parameter: its registry type
                default = 0 if PARAMS[key].type.is_integer else 0.0
            factors.append(c.factor(section, key, given.get(key, default), default, sampled))
    factors = [_resolved(f, Path(path).parent, c) if f.key in FILES else f for f in factors]
    if experiment == "mission" and not all(next(f for f in factors if f.key == "experiment.file").values):
        c.fail("experiment", "file", "a mission needs its QGC WPL 110 file")
    if any(f.key == "autopilot.feedback" and "truth" in f.values for f in factors) and experiment not in (
            "step", "setpoint"):
        c.fail("autopilot", "feedback", f"truth feedback is for step and setpoint ({experiment} flies the "
                                        "autopilot's own modes, which close on the EKF)")
    return Spec(path=path, name=str(camp.get("name", Path(path).stem)), experiment=experiment,
                samples=samples if sampled else None, seeds=(seeds[0], seeds[1]), sample_seed=sample_seed,
                vehicle=vehicle, factors=tuple(factors))
