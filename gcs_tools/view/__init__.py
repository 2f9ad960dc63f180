"""`rov-gcs view`: the vehicle's Zenoh telemetry streamed live to Rerun (docs/view.md).

- columns.py:   rows collected per entity and sent to Rerun as columns a few times a second
- scene.py:     the 3-D world: NED shown upright, the vehicle drawn to scale from its TOML file, poses, trail
- series.py:    time series (per-DOF set-point, estimate, truth; PIDs; thrusters; EKF; battery) and event logs
- blueprint.py: the layout the viewer opens with
- options.py:   its command-line options
- cli.py:       the command: viewer process (native or web, loopback only), subscriptions, stall reports
"""
