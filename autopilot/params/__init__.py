"""Parameters: definitions, the registry of every module's PARAMS, the Params store, files and persistence.

ArduPilot's AP_Param is the model: each subsystem declares `PARAMS: tuple[ParamDef, ...]` in its own
`params.py` (importing only `autopilot.params.definition`); `registry.py` lists those modules;
`Params` holds the values the whole autopilot reads; `ParamStore` keeps them across restarts.
"""
from autopilot.params.definition import ParamDef, ParamDefinitionError, ParamType
from autopilot.params.files import ParamFileError
from autopilot.params.values import LoadResult, Params, UnknownParameterError
from autopilot.params.storage import ParamStore, StoreLockedError

__all__ = ["LoadResult", "ParamDef", "ParamDefinitionError", "ParamFileError", "ParamStore", "ParamType",
           "Params", "StoreLockedError", "UnknownParameterError"]
