"""Mission model, readers (native YAML, QGC .plan, QGC WPL 110), writers and geodesy."""

from mavplan.mission.loader import load_mission
from mavplan.mission.qgc_plan import write_qgc_plan
from mavplan.mission.wpl import write_wpl

__all__ = ["load_mission", "write_qgc_plan", "write_wpl"]
