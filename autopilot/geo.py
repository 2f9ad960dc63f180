"""Home origin: latitude / longitude / altitude <-> local NED, the flat-earth way ArduPilot does it.

ArduPilot converts between a Location (lat, lon in 1e-7 degrees) and metres with a spherical,
flat-earth approximation (libraries/AP_Common/Location.cpp):

    north = dlat_e7 * LATLON_TO_M
    east  = dlon_e7 * LATLON_TO_M * cos(mean latitude)        # Location::get_distance_NE
    LATLON_TO_M = 2 pi R / 360e7 with R = 6 378 100 m          # LOCATION_SCALING_FACTOR

and inverts it in Location::offset with the cosine taken at the mid latitude, which is the same
mean latitude, so a round trip NED -> geo -> NED is exact up to float rounding (tests show < 1 um
at 10 km). Using ArduPilot's formula, not a geodesic, keeps our NED positions identical to what an
ArduPilot ground station or log tool computes from the same lat/lon.

Accuracy against the WGS84 ellipsoid (what a surveyed chart uses): the sphere's radius is the
equatorial one, while the true north-south radius of curvature runs from 6 335 km (equator) to
6 400 km (pole), and the east-west one from 6 378 km to 6 400 km. So distances carry a scale
error of up to 0.7 % north (0.3 % east), i.e. up to 7 m per km, plus the flat-earth term, which
is below 1 mm at 1 km. For an ROV working within a few hundred metres of its home (acoustic
positioning reaches about 1 km) the scale error is under a metre at 100 m, below the
position fix's own 1.8 m (bluerov2_heavy.md). Within 1 degree of a pole the east scale collapses;
origins there are refused.

Vertical: `alt_m` is altitude above mean sea level (up, metres). The origin's altitude is the
water surface, so down = origin.alt_m - alt_m is the depth below the surface (positive down,
NED), as ArduSub's depth is negative altitude.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# m per 1e-7 degree: ArduPilot's LOCATION_SCALING_FACTOR (AP_Common/Location.h, RADIUS_OF_EARTH 6378100 m).
LATLON_TO_M = 0.011131884502145034
EARTH_RADIUS_M = 6378100.0
MAX_ABS_LAT_DEG = 89.0


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def _check_lat_lon(lat_deg: float, lon_deg: float) -> None:
    if not -90.0 <= lat_deg <= 90.0:
        raise ValueError(f"latitude {lat_deg} deg is outside [-90, 90]")
    if not -180.0 <= lon_deg <= 180.0:
        raise ValueError(f"longitude {lon_deg} deg is outside [-180, 180]")


def _wrap_lon_deg(lon_deg: float) -> float:
    """Wrap to [-180, 180): ArduPilot's diff_longitude / wrap_longitude."""
    return (lon_deg + 180.0) % 360.0 - 180.0


@dataclass(frozen=True, slots=True)
class GeoOrigin:
    """The local NED frame's origin: lat_deg, lon_deg [deg, WGS84], alt_m [m above MSL, the surface].

    Refuses NaN, out-of-range angles and latitudes within 1 deg of a pole (ValueError).
    """
    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        lat = _finite("origin latitude", self.lat_deg)
        lon = _finite("origin longitude", self.lon_deg)
        _finite("origin altitude", self.alt_m)
        _check_lat_lon(lat, lon)
        if abs(lat) > MAX_ABS_LAT_DEG:
            raise ValueError(f"origin latitude {lat} deg is within 1 deg of a pole: flat-earth NED is invalid there")

    @classmethod
    def from_int(cls, lat_e7: int, lon_e7: int, alt_m: float = 0.0) -> GeoOrigin:
        """From MAVLink integers (1e-7 deg), e.g. SET_GPS_GLOBAL_ORIGIN or HOME_POSITION."""
        return cls(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_m)

    def ned_from_geo(self, lat_deg: float, lon_deg: float, alt_m: float) -> np.ndarray:
        """NED position [m] of a point given in degrees and metres above MSL (Location::get_distance_NED)."""
        lat = _finite("latitude", lat_deg)
        lon = _finite("longitude", lon_deg)
        alt = _finite("altitude", alt_m)
        _check_lat_lon(lat, lon)
        # Location::get_distance_NE: cosine at the mean latitude; degrees * 1e7 * LATLON_TO_M.
        scale = 1e7 * LATLON_TO_M
        north = (lat - self.lat_deg) * scale
        east = _wrap_lon_deg(lon - self.lon_deg) * scale * math.cos(math.radians(0.5 * (lat + self.lat_deg)))
        return np.array([north, east, self.alt_m - alt])

    def ned_from_int(self, lat_e7: int, lon_e7: int, alt_m: float) -> np.ndarray:
        """Same as ned_from_geo with MAVLink's 1e-7 degree integers."""
        return self.ned_from_geo(lat_e7 * 1e-7, lon_e7 * 1e-7, alt_m)

    def geo_from_ned(self, position_ned) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_m above MSL) of a NED position [m] (Location::offset).

        The east offset is divided by the cosine at the mid latitude, the same mean latitude the
        forward conversion uses, so the round trip is exact up to rounding.
        """
        p = np.asarray(position_ned, dtype=float)
        north, east, down = p.tolist() if p.shape == (3,) else (math.nan,) * 3
        if not (math.isfinite(north) and math.isfinite(east) and math.isfinite(down)):   # nan fails too
            raise ValueError(f"position_ned must be 3 finite numbers, got {position_ned!r}")
        scale = 1e7 * LATLON_TO_M
        dlat = north / scale
        lat = self.lat_deg + dlat
        if abs(lat) > 90.0:
            raise ValueError(f"offset {north:.0f} m north of the origin passes a pole")
        lon = _wrap_lon_deg(self.lon_deg + east / (scale * math.cos(math.radians(self.lat_deg + 0.5 * dlat))))
        return lat, lon, self.alt_m - down

    def int_from_ned(self, position_ned) -> tuple[int, int, float]:
        """(lat_e7, lon_e7, alt_m): geo_from_ned rounded to MAVLink's integers (about 1.1 cm)."""
        lat, lon, alt = self.geo_from_ned(position_ned)
        return int(round(lat * 1e7)), int(round(lon * 1e7)), alt
