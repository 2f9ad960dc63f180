"""MCAP recordings (docs/view.md): the robotics log format that Foxglove, PlotJuggler and Rerun open.

- schemas.py: protobuf message types built at run time from a field table (the telemetry topics, MAVLink)
- writer.py:  the Zenoh telemetry to MCAP, on simulated time, with Foxglove's schemas for the 3-D content
- reader.py:  our MCAP back into a gcs_tools.record.Recording (what `rov-gcs plot` reads)
- tlog.py:    a MAVLink telemetry log (.tlog, ours or a real ArduSub's) to MCAP
"""
