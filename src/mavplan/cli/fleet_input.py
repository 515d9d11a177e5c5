"""A fleet for `mavplan fly` and `mavplan upload`: a compiled fleet plan (FLEET.mavplan.json),
or a fleet file (YAML with a top-level `fleet:` key), compiled and certified first."""

from __future__ import annotations

from pathlib import Path
from typing import Any


def fleet_from_file(path: str | Path) -> Any | None:
    """The FleetPlan in `path`, or None when `path` is not a fleet (InputError for a fleet
    that cannot be read, compiled or certified)."""
    from mavplan.file_kinds import FLEET_PLAN, YAML, kind_of_file
    kind = kind_of_file(path)
    if kind == FLEET_PLAN:
        from mavplan.fleet.fleet_file import load_fleet_plan
        return load_fleet_plan(path)
    if kind == YAML:
        from mavplan.fleet.yaml_format import is_fleet_file
        if is_fleet_file(path):
            from mavplan.fleet.compile import compile_fleet
            from mavplan.fleet.yaml_format import load_fleet
            return compile_fleet(load_fleet(path))
    return None
