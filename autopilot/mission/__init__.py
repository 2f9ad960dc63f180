"""Missions: the stored item list, the runner that flies it, and the paper eq. 16 helix."""
from autopilot.mission.helix import Helix
from autopilot.mission.items import MavCmd, MavFrame, MissionItem
from autopilot.mission.mission import Mission, MissionError
from autopilot.mission.reference import Reference
from autopilot.mission.runner import MissionRunner

__all__ = ["Helix", "MavCmd", "MavFrame", "Mission", "MissionError", "MissionItem", "MissionRunner", "Reference"]
