"""Sensor figures: rates, noise, ranges, each with its source. Frozen dataclasses with defaults.

Units SI and radians unless a name says otherwise (gauss for the magnetometer, degC for temperature).
Noise densities are one-sided white-noise spectral densities; see `sim/sensors/noise.py` for how
they become the discrete standard deviation of one sample (sigma = density * sqrt(rate)).
Figures marked "estimate" are mine, not from a datasheet; change them here, nowhere else.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

STANDARD_GRAVITY = 9.80665  # m/s^2
P_ATM_PA = 101300.0  # Blue Robotics MS5837 driver's sea-level pressure [Pa]
FRESH_WATER_RHO = 997.0  # kg/m^3, Blue Robotics MS5837 driver
SALT_WATER_RHO = 1029.0  # kg/m^3, Blue Robotics MS5837 driver


def _check(obj, name: str, low: float = 0.0, *, strict: bool = False, high: float = math.inf) -> None:
    """Refuse a field that is not a finite number within [low, high] (or (low, high] when strict)."""
    value = getattr(obj, name)
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value > low if strict else value >= low) and value <= high
    if not ok:
        bound = f"{'>' if strict else '>='} {low}" + (f" and <= {high}" if high < math.inf else "")
        raise ValueError(f"{type(obj).__name__}.{name} = {value!r}: must be a finite number {bound}")


def _check_all(obj, positive: tuple[str, ...] = (), signed: tuple[str, ...] = ()) -> None:
    """Every float field must be finite and >= 0 (positive: > 0); signed ones are checked by the caller."""
    for f in fields(obj):
        if f.type in ("float", float) and f.name not in signed:
            _check(obj, f.name, strict=f.name in positive)


@dataclass(frozen=True)
class ImuConfig:
    """IMU: InvenSense ICM-20602 (the Blue Robotics Navigator's IMU) white noise densities from its
    datasheet (TDK InvenSense ICM-20602): gyro 4 mdps/sqrt(Hz), accel 100 ug/sqrt(Hz).
    The datasheet gives no bias random walk; those and the gyro turn-on bias are PX4 SITL's Gazebo
    IMU defaults (rotors_simulator gazebo_imu_plugin.h, ADIS16448 figures), a conservative choice
    for a consumer MEMS part. The accel turn-on bias is an estimate of what is left after the
    accelerometer calibration ArduPilot stores (INS_ACCOFFS); PX4 SITL uses 20 mg uncalibrated.
    The sensor sits at the body origin (no lever arm) and does not see Earth's rotation.
    It samples at rate_hz and delivers at output_rate_hz the MEAN of the k = rate_hz / output_rate_hz
    samples of each period (sim/sensors/imu.py; the truth part is integrated at every plant step). Each
    sample's white noise has std density * sqrt(rate_hz), so a delivered mean has density *
    sqrt(output_rate_hz). 50 Hz is the default control loop (SCHED_LOOP_RATE) and EKF prediction rate
    (EK_PREDICT_HZ): the EKF accumulated a faster stream to that rate anyway."""
    rate_hz: float = 200.0
    output_rate_hz: float = 50.0
    gyro_noise_density: float = math.radians(4e-3)  # rad/s/sqrt(Hz) = 7.0e-5
    accel_noise_density: float = 100e-6 * STANDARD_GRAVITY  # m/s^2/sqrt(Hz) = 9.8e-4
    gyro_bias_random_walk: float = 2.0 * math.radians(4.0 / 3600.0)  # rad/s^2/sqrt(Hz) = 3.9e-5
    # Accel bias walk: Gazebo's ADIS16448 figure (6e-3) walks 0.05 m/s^2 (0.3 deg of tilt) a minute, far
    # beyond what Allan-variance studies of MPU-9250/ICM-2060x parts show (bias instability ~0.05 mg);
    # at rest tilt and accel bias are indistinguishable, so that figure made the attitude drift for
    # reasons no real Navigator shows. 4e-4 walks about 0.3 mg a minute (estimate).
    accel_bias_random_walk: float = 4.0e-4  # m/s^3/sqrt(Hz)
    gyro_turn_on_bias_std: float = math.radians(0.5)  # rad/s, per axis
    accel_turn_on_bias_std: float = 0.02  # m/s^2 per axis (about 2 mg): estimate, see above

    def __post_init__(self) -> None:
        _check_all(self, positive=("rate_hz", "output_rate_hz"))
        k = self.rate_hz / self.output_rate_hz
        if k < 1.0 or abs(k - round(k)) > 1e-9 * k:
            raise ValueError(f"ImuConfig: rate_hz ({self.rate_hz}) must be a whole multiple of output_rate_hz "
                             f"({self.output_rate_hz}): each output is the mean of a whole number of samples")

    @property
    def samples_per_output(self) -> int:
        """k: how many rate_hz samples each delivered mean covers."""
        return int(round(self.rate_hz / self.output_rate_hz))


@dataclass(frozen=True)
class MagConfig:
    """Magnetometer. Default field: 0.50 gauss, declination 3 deg east, inclination 65 deg down,
    representative of northern mid-latitudes (central Europe in WMM-2020 is about 0.48-0.50 G,
    2-4 deg E, 64-67 deg). Noise 2 mG per axis per sample: estimate for a MEMS magnetometer inside
    a vehicle with thrusters nearby (not a datasheet figure)."""
    rate_hz: float = 50.0
    strength_gauss: float = 0.50
    declination_rad: float = math.radians(3.0)
    inclination_rad: float = math.radians(65.0)
    noise_std_gauss: float = 0.002

    def __post_init__(self) -> None:
        _check_all(self, positive=("rate_hz",), signed=("declination_rad", "inclination_rad"))
        for name in ("declination_rad", "inclination_rad"):
            _check(self, name, -math.pi, high=math.pi)

    @property
    def field_ned(self) -> tuple[float, float, float]:
        """Earth's field in NED [gauss]: horizontal part toward magnetic north, down part by inclination."""
        h = self.strength_gauss * math.cos(self.inclination_rad)
        return (h * math.cos(self.declination_rad), h * math.sin(self.declination_rad),
                self.strength_gauss * math.sin(self.inclination_rad))


@dataclass(frozen=True)
class PressureConfig:
    """Blue Robotics Bar30 (TE MS5837-30BA): 0-30 bar, 0.2 mbar RMS resolution at OSR 8192 (used both
    as the white-noise std and as the quantisation step), a reading takes about 40 ms (D1 + D2
    conversions), so 20 Hz. P = P_atm + rho g z; rho 997 fresh or 1029 salt (SALT_WATER_RHO).
    The absolute accuracy (+-50 mbar) is not modelled as an offset: ArduSub zeroes the depth at boot;
    inject a ("bias", pa) fault to study it. Temperature: a constant water temperature with the
    datasheet's 0.01 degC resolution and a 0.01 degC noise (estimate)."""
    rate_hz: float = 20.0
    p_atm_pa: float = P_ATM_PA
    rho: float = FRESH_WATER_RHO
    noise_std_pa: float = 20.0
    resolution_pa: float = 20.0
    max_pa: float = 30e5
    temperature_c: float = 15.0
    temperature_noise_std_c: float = 0.01
    temperature_resolution_c: float = 0.01

    def __post_init__(self) -> None:
        _check_all(self, positive=("rate_hz", "rho", "max_pa"), signed=("temperature_c",))
        _check(self, "temperature_c", -5.0, high=40.0)


@dataclass(frozen=True)
class DvlConfig:
    """Water Linked DVL A50: altitude 0.05-50 m, 4-26 Hz depending on altitude (modelled as a ping
    period growing linearly from 1/26 s at the lowest altitude to 1/4 s at the highest, since the
    ping must travel there and back), max velocity 2 m/s. Velocity noise per ping: std =
    sqrt(floor^2 + (fraction |v|)^2) with the datasheet's 1 % and a 3 mm/s floor (estimate).
    Altitude noise 1 cm (estimate)."""
    min_rate_hz: float = 4.0
    max_rate_hz: float = 26.0
    min_altitude_m: float = 0.05
    max_altitude_m: float = 50.0
    max_speed_m_s: float = 2.0
    velocity_noise_floor_m_s: float = 0.003
    velocity_noise_fraction: float = 0.01
    altitude_noise_std_m: float = 0.01

    def __post_init__(self) -> None:
        _check_all(self, positive=("min_rate_hz", "max_rate_hz", "max_altitude_m", "max_speed_m_s"))
        if self.min_rate_hz > self.max_rate_hz or self.min_altitude_m >= self.max_altitude_m:
            raise ValueError(f"DvlConfig: need min_rate_hz <= max_rate_hz and min_altitude_m < max_altitude_m,"
                             f" got {self.min_rate_hz}, {self.max_rate_hz}, {self.min_altitude_m}, {self.max_altitude_m}")


@dataclass(frozen=True)
class PositionConfig:
    """Acoustic position (Water Linked UGPS G2): about 1.8 m error at 100 m range, so one-sigma
    std = max(floor, 0.018 * slant range to the topside), the same on each NED axis; the 0.3 m floor
    is an estimate. About 1 Hz; the fix is delivered latency_s after its time of validity
    (0.5 s: estimate for the acoustic round trip plus processing)."""
    rate_hz: float = 1.0
    latency_s: float = 0.5
    std_fraction_of_range: float = 0.018
    std_floor_m: float = 0.3
    topside_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _check_all(self, positive=("rate_hz",))
        t = self.topside_ned
        if not (isinstance(t, tuple) and len(t) == 3 and all(isinstance(v, (int, float)) and math.isfinite(v) for v in t)):
            raise ValueError(f"PositionConfig.topside_ned = {t!r}: must be a tuple of 3 finite numbers (NED m)")


@dataclass(frozen=True)
class PowerConfig:
    """Power monitor (Blue Robotics Power Sense Module on the Navigator's ADC): 10 Hz; noise 0.02 V and
    0.1 A per sample (estimates). Leak detector (SOS probes): 1 Hz and at once on a change."""
    rate_hz: float = 10.0
    voltage_noise_std_v: float = 0.02
    current_noise_std_a: float = 0.1
    leak_rate_hz: float = 1.0

    def __post_init__(self) -> None:
        _check_all(self, positive=("rate_hz", "leak_rate_hz"))


@dataclass(frozen=True)
class SensorConfig:
    """Everything the sensor suite needs. g: local gravity [m/s^2] used by the IMU and the pressure
    sensor; set it to the plant's (vehicle.g) so a vehicle at rest reads exactly -g."""
    g: float = STANDARD_GRAVITY
    imu: ImuConfig = field(default_factory=ImuConfig)
    mag: MagConfig = field(default_factory=MagConfig)
    pressure: PressureConfig = field(default_factory=PressureConfig)
    dvl: DvlConfig = field(default_factory=DvlConfig)
    position: PositionConfig = field(default_factory=PositionConfig)
    power: PowerConfig = field(default_factory=PowerConfig)

    def __post_init__(self) -> None:
        _check(self, "g", strict=True, high=20.0)
        for name, kind in (("imu", ImuConfig), ("mag", MagConfig), ("pressure", PressureConfig),
                           ("dvl", DvlConfig), ("position", PositionConfig), ("power", PowerConfig)):
            if not isinstance(getattr(self, name), kind):
                raise TypeError(f"SensorConfig.{name} must be a {kind.__name__}, got {type(getattr(self, name)).__name__}")
