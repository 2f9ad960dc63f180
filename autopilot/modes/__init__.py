"""ArduSub's flight modes, one small class each, by custom_mode number (ArduSub/defines.h)."""
from autopilot.modes.acro import Acro
from autopilot.modes.alt_hold import AltHold
from autopilot.modes.auto import Auto
from autopilot.modes.base import GuidedTargets, Mode, ModeContext
from autopilot.modes.circle import Circle
from autopilot.modes.guided import Guided
from autopilot.modes.manual import Manual
from autopilot.modes.poshold import PosHold
from autopilot.modes.stabilize import Stabilize
from autopilot.modes.surface import Surface

MODE_CLASSES = (Stabilize, Acro, AltHold, Auto, Guided, Circle, Surface, PosHold, Manual)
MODE_NUMBERS = {cls.number: cls for cls in MODE_CLASSES}
MODE_NAMES = {cls.name: cls for cls in MODE_CLASSES}


def mode_class(mode: str | int) -> type[Mode]:
    """The class for a mode name ("ALT_HOLD", case-insensitive) or custom_mode number; KeyError if unknown."""
    if isinstance(mode, str):
        key = mode.strip().upper()
        if key.isdigit():
            return MODE_NUMBERS[int(key)]
        return MODE_NAMES[key]
    return MODE_NUMBERS[int(mode)]


__all__ = ["Mode", "ModeContext", "GuidedTargets", "MODE_CLASSES", "MODE_NUMBERS", "MODE_NAMES", "mode_class"]
