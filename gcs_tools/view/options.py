"""The options of `rov-gcs view` (kept apart from cli.py so that rov-gcs starts without importing Rerun)."""
from __future__ import annotations

import argparse

from gcs_tools.telemetry import DEFAULT_ENDPOINT


def _lat_lon(text: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LAT,LON in degrees, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude -90..90 and longitude -180..180, got {text!r}")
    return lat, lon


def add_parser(sub) -> None:
    s = sub.add_parser("view", help="live 3-D view and plots of the Zenoh telemetry in Rerun (native or --web)")
    s.add_argument("--sysid", dest="view_sysids", type=int, nargs="+", default=[1], metavar="N",
                   help="vehicles to show, one entity tree each (default 1)")
    s.add_argument("--zenoh", action="append", default=None, metavar="ENDPOINT",
                   help=f"zenoh endpoint of the vehicles (default {DEFAULT_ENDPOINT}); repeat it for vehicles that "
                        "listen on endpoints of their own")
    s.add_argument("--vehicle", default="bluerov2_heavy", help="vehicle name in sim/vehicles/ or a TOML path (drawn)")
    s.add_argument("--web", action="store_true", help="serve the browser viewer instead of opening a window")
    s.add_argument("--bind", default="127.0.0.1", metavar="IP", help="address the viewer listens on (default 127.0.0.1)")
    s.add_argument("--grpc-port", type=int, default=9876, metavar="PORT", help="viewer's gRPC proxy (default 9876)")
    s.add_argument("--web-port", type=int, default=9090, metavar="PORT", help="--web HTTP port (default 9090)")
    s.add_argument("--mission", metavar="FILE", help="draw this mission's planned path (QGC .plan or .waypoints)")
    s.add_argument("--home", type=_lat_lon, default=None, metavar="LAT,LON",
                   help="the vehicle's NED origin for --mission [deg] (default: the file's home)")
    s.add_argument("--save", metavar="FILE.rrd", help="also record the stream to a Rerun file")
    s.add_argument("--duration", type=float, default=None, metavar="S", help="wall seconds (default: until interrupted)")
    s.add_argument("--stale", type=float, default=2.0, metavar="S", help="report a vehicle silent this long (wall s)")
    s.add_argument("--rerun-analytics", action="store_true", help="let Rerun collect its anonymous usage data")
