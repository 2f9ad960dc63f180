"""Control: one PID per DOF (or ArduSub's cascade), set-points, and thrust allocation on the nominal frame.

`Controller(params, allocator).update(dt, estimate, setpoint) -> tau` (body wrench), then
`Allocator(params).allocate(tau) -> u` (thruster commands). See docs/architecture.md.
"""
from autopilot.control.allocation import Allocator
from autopilot.control.controller import ControlOutputs, Controller
from autopilot.control.frames import Frame, frame
from autopilot.control.pid import PID
from autopilot.control.setpoint import Setpoint

__all__ = ["Allocator", "ControlOutputs", "Controller", "Frame", "PID", "Setpoint", "frame"]
