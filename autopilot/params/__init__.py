"""Parameters: definitions, the registry of every module's PARAMS, the Params store, files and persistence.

ArduPilot's AP_Param is the model: each subsystem declares `PARAMS: tuple[ParamDef, ...]` in its own
`params.py`; `registry.py` collects them; `Params` holds the values the whole autopilot reads.
"""
from autopilot.params.definition import ParamDef, ParamDefinitionError, ParamType

__all__ = ["ParamDef", "ParamDefinitionError", "ParamType"]
