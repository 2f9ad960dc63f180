"""Vehicle models as data: load and validate a vehicle TOML file from sim/vehicles/.

Frames and units: body FRD (x forward, y starboard, z down), origin CO; SI units.
Hydrodynamic coefficients are stored as positive magnitudes (Fossen's D = -diag(X_u, ...)).
Figures and their sources live in the TOML files; this module only checks and packages them.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

VEHICLE_DIR = Path(__file__).resolve().parent / "vehicles"


class VehicleFileError(ValueError):
    """A vehicle file (or model) is malformed; the message names the file, the key and the problem."""


def _skew(a: np.ndarray) -> np.ndarray:
    # S(a) b = a x b (paper eq. 7 notation); kept local so the loader has no dependency on kinematics.
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _vector(value, n: int, key: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise VehicleFileError(f"{key}: expected {n} numbers, got {value!r}") from None
    if arr.shape != (n,):
        raise VehicleFileError(f"{key}: expected shape ({n},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise VehicleFileError(f"{key}: every number must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _matrix(value, n: int, key: str, *, diagonal_ok: bool) -> np.ndarray:
    """An n x n matrix, or (if diagonal_ok) its diagonal as n numbers."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise VehicleFileError(f"{key}: expected a {n}x{n} matrix, got {value!r}") from None
    if diagonal_ok and arr.shape == (n,):
        arr = np.diag(arr)
    if arr.shape != (n, n):
        what = f"{n} numbers (diagonal) or a {n}x{n} matrix" if diagonal_ok else f"a {n}x{n} matrix"
        raise VehicleFileError(f"{key}: expected {what}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise VehicleFileError(f"{key}: every number must be finite")
    arr.setflags(write=False)
    return arr


def _positive(value, key: str, *, allow_zero: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise VehicleFileError(f"{key}: expected a number, got {value!r}")
    x = float(value)
    if not math.isfinite(x) or x < 0.0 or (x == 0.0 and not allow_zero):
        raise VehicleFileError(f"{key}: must be a finite number {'>= 0' if allow_zero else '> 0'}, got {value!r}")
    return x


def _symmetric(a: np.ndarray, key: str) -> None:
    if not np.allclose(a, a.T, rtol=0.0, atol=1e-12 * max(1.0, float(np.max(np.abs(a))))):
        raise VehicleFileError(f"{key}: must be symmetric")


@dataclass(frozen=True, slots=True, eq=False)   # arrays inside: compare fields explicitly
class ThrusterModel:
    """One thruster. position [m] of its centre in body FRD; direction: unit thrust vector in body FRD.

    Thrust for command u in [-1, 1] (paper eq. 15 maps thrusts to tau; this maps commands to thrusts):
    zero inside |u| < deadband, else max_forward_n (u > 0) or max_reverse_n (u < 0) times
    (u^2 - deadband^2) / (1 - deadband^2), a quadratic through zero at the dead-band edge and the
    datasheet figure at full command. time_constant_s: first-order lag [s]; max_current_a at full thrust.
    """
    name: str
    position: np.ndarray
    direction: np.ndarray
    max_forward_n: float
    max_reverse_n: float
    deadband: float
    time_constant_s: float
    max_current_a: float

    def __post_init__(self) -> None:
        key = f"thrusters.{self.name}"
        object.__setattr__(self, "position", _vector(self.position, 3, f"{key}.position"))
        d = _vector(self.direction, 3, f"{key}.direction")
        norm = float(np.linalg.norm(d))
        if abs(norm - 1.0) > 1e-3:
            raise VehicleFileError(f"{key}.direction: must be a unit vector (norm 1 +- 1e-3), norm is {norm:.6g}")
        d = d / norm
        d.setflags(write=False)
        object.__setattr__(self, "direction", d)
        for attr in ("max_forward_n", "max_reverse_n", "time_constant_s", "max_current_a"):
            object.__setattr__(self, attr, _positive(getattr(self, attr), f"{key}.{attr}"))
        db = _positive(self.deadband, f"{key}.deadband", allow_zero=True)
        if db >= 1.0:
            raise VehicleFileError(f"{key}.deadband: must be below 1 (a fraction of full command), got {db}")
        object.__setattr__(self, "deadband", db)


@dataclass(frozen=True, slots=True, eq=False)
class VehicleModel:
    """A rigid ROV hull with its thrusters. Body FRD, origin CO; SI units.

    mass [kg], volume [m^3] displaced, rho [kg/m^3], g [m/s^2]; r_G, r_B [m] from CO;
    inertia [kg m^2] 3x3 about the CG in body axes (products included, I = I^T > 0);
    added_mass 6x6 [kg, kg m, kg m^2] (M_A, symmetric, >= 0); D_lin 6x6 linear damping;
    D_quad 6 quadratic damping magnitudes; hull_height [m]: vertical extent over which buoyancy
    fades out at the surface and the clearance (half of it) kept above the sea floor.
    """
    name: str
    source: str
    mass: float
    volume: float
    rho: float
    g: float
    r_G: np.ndarray
    r_B: np.ndarray
    inertia: np.ndarray
    added_mass: np.ndarray
    D_lin: np.ndarray
    D_quad: np.ndarray
    thrusters: tuple[ThrusterModel, ...]
    hull_height: float = 0.254
    description: str = ""
    path: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        for attr in ("mass", "volume", "rho", "g", "hull_height"):
            object.__setattr__(self, attr, _positive(getattr(self, attr), f"body.{attr}"))
        object.__setattr__(self, "r_G", _vector(self.r_G, 3, "body.r_G"))
        object.__setattr__(self, "r_B", _vector(self.r_B, 3, "body.r_B"))
        inertia = _matrix(self.inertia, 3, "body.inertia", diagonal_ok=True)
        _symmetric(inertia, "body.inertia")
        if np.min(np.linalg.eigvalsh(inertia)) <= 0.0:
            raise VehicleFileError("body.inertia: must be positive definite")
        object.__setattr__(self, "inertia", inertia)
        added = _matrix(self.added_mass, 6, "hydrodynamics.added_mass", diagonal_ok=True)
        _symmetric(added, "hydrodynamics.added_mass")
        if np.min(np.linalg.eigvalsh(added)) < 0.0:
            raise VehicleFileError("hydrodynamics.added_mass: must be positive semi-definite (magnitudes, >= 0)")
        object.__setattr__(self, "added_mass", added)
        d_lin = _matrix(self.D_lin, 6, "hydrodynamics.D_lin", diagonal_ok=True)
        if np.min(np.linalg.eigvalsh(0.5 * (d_lin + d_lin.T))) < 0.0:
            raise VehicleFileError("hydrodynamics.D_lin: must be dissipative (symmetric part >= 0)")
        object.__setattr__(self, "D_lin", d_lin)
        d_quad = _vector(self.D_quad, 6, "hydrodynamics.D_quad")
        if np.any(d_quad < 0.0):
            raise VehicleFileError("hydrodynamics.D_quad: magnitudes must be >= 0")
        object.__setattr__(self, "D_quad", d_quad)
        thrusters = tuple(self.thrusters)
        if not thrusters or not all(isinstance(t, ThrusterModel) for t in thrusters):
            raise VehicleFileError("thrusters: need at least one [[thrusters]] entry")
        names = [t.name for t in thrusters]
        if len(set(names)) != len(names):
            raise VehicleFileError(f"thrusters: names must be unique, got {names}")
        object.__setattr__(self, "thrusters", thrusters)
        if np.min(np.linalg.eigvalsh(self.M)) <= 0.0:
            raise VehicleFileError("body/hydrodynamics: mass matrix M = M_RB + M_A is not positive definite")

    @property
    def W(self) -> float:
        """Weight m g [N]."""
        return self.mass * self.g

    @property
    def B(self) -> float:
        """Buoyancy rho g V [N] when fully submerged (paper eq. 10 text)."""
        return self.rho * self.g * self.volume

    @property
    def inertia_CO(self) -> np.ndarray:
        """Inertia about CO: I_b = I_g - m S(r_G)^2 (parallel-axis theorem, Fossen 2021 ch. 3)."""
        s = _skew(self.r_G)
        return self.inertia - self.mass * s @ s

    @property
    def M_RB(self) -> np.ndarray:
        """Rigid-body mass matrix about CO, paper eq. 7: [[m I, -m S(r_G)], [m S(r_G), I_b]]."""
        s = _skew(self.r_G)
        m = self.mass
        return np.block([[m * np.eye(3), -m * s], [m * s, self.inertia_CO]])

    @property
    def M_A(self) -> np.ndarray:
        """Added mass M_A (6x6, positive magnitudes: M_A = -diag(X_udot, ...))."""
        return np.array(self.added_mass)

    @property
    def M(self) -> np.ndarray:
        """M = M_RB + M_A (paper eq. 4-5, M_UROV)."""
        return self.M_RB + self.M_A

    def configuration_matrix(self) -> np.ndarray:
        """T (6 x n): column i = [e_i; r_i x e_i], so tau = T f (paper eq. 15 is one instance)."""
        cols = [np.concatenate([t.direction, np.cross(t.position, t.direction)]) for t in self.thrusters]
        return np.array(cols).T


# Allowed keys per table: anything else is a typo the file's author should hear about.
_TOP_KEYS = {"name", "description", "source", "body", "hydrodynamics", "thruster_defaults", "thrusters"}
_BODY_KEYS = {"mass", "volume", "rho", "g", "r_G", "r_B", "inertia", "hull_height"}
_HYDRO_KEYS = {"added_mass", "D_lin", "D_quad"}
_THRUSTER_KEYS = {"name", "position", "direction", "max_forward_n", "max_reverse_n", "deadband",
                  "time_constant_s", "max_current_a"}
_THRUSTER_DEFAULT_KEYS = _THRUSTER_KEYS - {"name", "position", "direction"}


def _check_keys(table, allowed: set[str], where: str, required: set[str] | None = None) -> None:
    if not isinstance(table, dict):
        raise VehicleFileError(f"{where}: expected a table, got {type(table).__name__}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise VehicleFileError(f"{where}: unknown key(s) {unknown}; allowed {sorted(allowed)}")
    missing = sorted((required or set()) - set(table))
    if missing:
        raise VehicleFileError(f"{where}: missing key(s) {missing}")


# Old names of shipped vehicles, so existing command lines keep working (the paper was once called "the seed").
VEHICLE_ALIASES = {"seed_5thruster": "paper_5thruster"}


def resolve_vehicle_path(name_or_path: str | Path) -> Path:
    """A bare name means sim/vehicles/<name>.toml (or an old name in VEHICLE_ALIASES); anything else is a path."""
    text = VEHICLE_ALIASES.get(str(name_or_path), str(name_or_path))
    if "/" not in text and "\\" not in text and not text.endswith(".toml"):
        return VEHICLE_DIR / f"{text}.toml"
    return Path(text)


def vehicle_names() -> list[str]:
    """Names of the vehicles shipped in sim/vehicles/."""
    return sorted(p.stem for p in VEHICLE_DIR.glob("*.toml"))


def parse_vehicle(data: dict, name_hint: str = "") -> VehicleModel:
    """Build a validated VehicleModel from the parsed TOML tables (raises VehicleFileError)."""
    _check_keys(data, _TOP_KEYS, "top level", {"body", "hydrodynamics", "thrusters", "source"})
    body, hydro = data["body"], data["hydrodynamics"]
    _check_keys(body, _BODY_KEYS, "body", {"mass", "volume", "rho", "g", "r_G", "r_B", "inertia"})
    _check_keys(hydro, _HYDRO_KEYS, "hydrodynamics", _HYDRO_KEYS)
    defaults = data.get("thruster_defaults", {})
    _check_keys(defaults, _THRUSTER_DEFAULT_KEYS, "thruster_defaults")
    entries = data["thrusters"]
    if not isinstance(entries, list) or not entries:
        raise VehicleFileError("thrusters: need a non-empty array of tables [[thrusters]]")
    thrusters = []
    for i, entry in enumerate(entries):
        where = f"thrusters[{i}]"
        _check_keys(entry, _THRUSTER_KEYS, where, {"name", "position", "direction"})
        merged = {**defaults, **entry}
        missing = sorted(_THRUSTER_KEYS - set(merged))
        if missing:
            raise VehicleFileError(f"{where}: missing key(s) {missing} (and no thruster_defaults for them)")
        if not isinstance(merged["name"], str) or not merged["name"]:
            raise VehicleFileError(f"{where}.name: expected a non-empty string")
        thrusters.append(ThrusterModel(**merged))
    for key in ("source", "description", "name"):
        if key in data and not isinstance(data[key], str):
            raise VehicleFileError(f"{key}: expected a string")
    return VehicleModel(
        name=data.get("name", name_hint), source=data["source"], description=data.get("description", ""),
        mass=body["mass"], volume=body["volume"], rho=body["rho"], g=body["g"],
        r_G=body["r_G"], r_B=body["r_B"], inertia=body["inertia"], hull_height=body.get("hull_height", 0.254),
        added_mass=hydro["added_mass"], D_lin=hydro["D_lin"], D_quad=hydro["D_quad"],
        thrusters=tuple(thrusters),
    )


def load_vehicle(name_or_path: str | Path) -> VehicleModel:
    """Load `name` from sim/vehicles/ or a TOML file at a path; refuse a broken file with VehicleFileError."""
    path = resolve_vehicle_path(name_or_path)
    if not path.is_file():
        known = ", ".join(vehicle_names())
        raise VehicleFileError(f"{path}: no such vehicle file (shipped vehicles: {known})")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise VehicleFileError(f"{path}: not valid TOML: {exc}") from None
    try:
        model = parse_vehicle(data, name_hint=path.stem)
    except VehicleFileError as exc:
        raise VehicleFileError(f"{path}: {exc}") from None
    except TypeError as exc:  # wrong value type reaching a dataclass
        raise VehicleFileError(f"{path}: {exc}") from None
    object.__setattr__(model, "path", str(path))
    return model
