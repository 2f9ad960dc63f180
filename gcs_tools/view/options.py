"""The options of `rov-gcs view` (kept apart from cli.py so that rov-gcs starts without importing Rerun)."""
from __future__ import annotations


def add_parser(sub) -> None:
    s = sub.add_parser("view", help="live 3-D view and plots of the Zenoh telemetry in Rerun (native or --web)")
    s.add_argument("--sysid", dest="view_sysids", type=int, nargs="+", default=[1], metavar="N",
                   help="vehicles to show, one entity tree each (default 1)")
    s.add_argument("--zenoh", default="tcp/127.0.0.1:7447", metavar="ENDPOINT")
    s.add_argument("--vehicle", default="bluerov2_heavy", help="vehicle name in sim/vehicles/ or a TOML path (drawn)")
    s.add_argument("--web", action="store_true", help="serve the browser viewer instead of opening a window")
    s.add_argument("--bind", default="127.0.0.1", metavar="IP", help="address the viewer listens on (default 127.0.0.1)")
    s.add_argument("--grpc-port", type=int, default=9876, metavar="PORT", help="viewer's gRPC proxy (default 9876)")
    s.add_argument("--web-port", type=int, default=9090, metavar="PORT", help="--web HTTP port (default 9090)")
    s.add_argument("--save", metavar="FILE.rrd", help="also record the stream to a Rerun file")
    s.add_argument("--duration", type=float, default=None, metavar="S", help="wall seconds (default: until interrupted)")
    s.add_argument("--stale", type=float, default=2.0, metavar="S", help="report a vehicle silent this long (wall s)")
    s.add_argument("--rerun-analytics", action="store_true", help="let Rerun collect its anonymous usage data")
