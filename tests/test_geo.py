"""Home origin conversions: ArduPilot's flat-earth formula, round trips, and the documented accuracy."""
import math

import numpy as np
import pytest
from scipy.integrate import quad

from autopilot.geo import LATLON_TO_M, GeoOrigin

WGS84_A = 6378137.0
WGS84_E2 = 6.69437999014e-3


def meridian_arc_m(lat1_deg, lat2_deg):
    """True north-south distance on WGS84: integral of the meridional radius of curvature."""
    def m(phi):
        return WGS84_A * (1 - WGS84_E2) / (1 - WGS84_E2 * math.sin(phi) ** 2) ** 1.5
    return quad(m, math.radians(lat1_deg), math.radians(lat2_deg))[0]


def test_scaling_matches_ardupilot():
    # LOCATION_SCALING_FACTOR is 2 pi R / 360e7 with RADIUS_OF_EARTH = 6378100 m.
    assert LATLON_TO_M == pytest.approx(2 * math.pi * 6378100.0 / 360e7, rel=1e-12)
    o = GeoOrigin(0.0, 0.0, 0.0)
    ned = o.ned_from_int(10_000_000, 10_000_000, -5.0)      # 1 deg north, 1 deg east, 5 m deep
    assert ned[0] == pytest.approx(1e7 * LATLON_TO_M)
    assert ned[1] == pytest.approx(1e7 * LATLON_TO_M * math.cos(math.radians(0.5)))
    assert ned[2] == pytest.approx(5.0)


@pytest.mark.parametrize("lat0", [-60.0, -33.9, 0.0, 47.4, 70.0])
def test_round_trip_is_exact_to_rounding(lat0):
    o = GeoOrigin(lat0, 179.99, 12.0)          # next to the antimeridian: longitude wraps
    rng = np.random.default_rng(3)
    for _ in range(200):
        p = rng.uniform([-10_000, -10_000, 0], [10_000, 10_000, 300])
        back = o.ned_from_geo(*o.geo_from_ned(p))
        assert np.max(np.abs(back - p)) < 1e-6


def test_integer_round_trip_within_mavlink_resolution():
    o = GeoOrigin(47.397742, 8.545594, 0.0)
    p = np.array([123.456, -78.9, 4.2])
    lat_e7, lon_e7, alt = o.int_from_ned(p)
    back = o.ned_from_int(lat_e7, lon_e7, alt)
    # 1e-7 deg is 1.1 cm north and 1.1 cm * cos(lat) east: rounding leaves at most half of that.
    assert abs(back[0] - p[0]) <= 0.5 * LATLON_TO_M + 1e-9
    assert abs(back[1] - p[1]) <= 0.5 * LATLON_TO_M + 1e-9
    assert back[2] == pytest.approx(p[2])


@pytest.mark.parametrize("lat0", [0.0, 45.0, 80.0])
def test_north_scale_error_against_wgs84_within_documented_bound(lat0):
    o = GeoOrigin(lat0, 0.0)
    north = o.ned_from_geo(lat0 + 0.01, 0.0, 0.0)[0]        # about 1.1 km
    true = meridian_arc_m(lat0, lat0 + 0.01)
    assert abs(north - true) / true < 0.007                 # module docstring: up to 0.7 %
    if lat0 == 0.0:
        assert abs(north - true) / true > 0.005             # and the error really is there at the equator


def test_depth_is_origin_altitude_minus_altitude():
    o = GeoOrigin(10.0, 20.0, 100.0)                        # a lake 100 m above MSL
    assert o.ned_from_geo(10.0, 20.0, 90.0)[2] == pytest.approx(10.0)
    assert o.geo_from_ned([0.0, 0.0, 25.0])[2] == pytest.approx(75.0)


@pytest.mark.parametrize("args", [(math.nan, 0.0), (0.0, math.inf), (91.0, 0.0), (0.0, 181.0), (89.5, 0.0)])
def test_bad_origin_refused(args):
    with pytest.raises(ValueError):
        GeoOrigin(*args)


def test_bad_points_refused():
    o = GeoOrigin(1.0, 2.0)
    with pytest.raises(ValueError, match="latitude"):
        o.ned_from_geo(95.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        o.ned_from_geo(1.0, math.nan, 0.0)
    with pytest.raises(ValueError):
        o.geo_from_ned([1.0, 2.0])
    with pytest.raises(ValueError):
        o.geo_from_ned([1.0, math.nan, 0.0])
