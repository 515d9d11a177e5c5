"""What PX4's navigator says as a mission runs (navigator/mission.cpp): nothing per item,
"Mission finished" at the end, and a short text for an item it skips."""

from __future__ import annotations

from sitl.vehicle.flight.mission_runner import MissionWording, Text
from sitl.vehicle.mission import MissionItem


def _unsupported(item: MissionItem) -> Text:
    return (6, f"Mission item {item.seq}: cmd {item.command} unsupported, skipped")


PX4_MISSION_WORDING = MissionWording(unsupported=_unsupported, finished=(6, "Mission finished"))
