"""The fleet file (YAML): several missions flown together, and the separation they must keep.

```yaml
fleet:
  name: campus-pair          # optional; default: the file name without extension
  separation_m: 5            # required: horizontal separation, m, in (0, 10000]
  separation_vertical_m: 2   # optional: a conflict needs both horizontal and vertical
                             #   closer than these, at the same moment (default: none, a
                             #   conflict is horizontal only)
  on_conflict: delay         # optional: delay (default) | refuse
  max_delay_s: 600           # optional: the largest start delay the compiler may add to one
                             #   vehicle, s, in [0, 3600] (default 600)
  vehicles:                  # required, 1 to 255 vehicles
    - {system_id: 1, mission: a.yaml}
    - {system_id: 2, mission: b.plan, start_delay_s: 0}
```

Rules:

- The file holds exactly one top-level key, ``fleet``; every key is checked and an unknown
  key is an error naming it (with the closest known key). YAML aliases and duplicate keys
  are refused. Numbers must be finite and within the ranges above.
- ``system_id``: the vehicle's MAVLink system id, an integer in 1..255, unique in the fleet.
- ``mission``: a mission file (.yaml, .plan, .waypoints), resolved relative to the fleet
  file's folder; it must exist and must not be a fleet file. Several vehicles may fly the same
  mission (at different start delays).
- ``start_delay_s``: when the vehicle's plan starts, s after the fleet's start, in
  [0, 86400] (default 0). Vehicles are scheduled in the order of their start delays (file
  order between equal ones): the later vehicle of a conflicting pair is the one delayed.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavplan.errors import InputError
from mavplan.fileio import read_input, read_input_head
from mavplan.mission.yaml_strict import DocumentReader, parse_yaml

TOP_KEYS = {"fleet"}
FLEET_KEYS = {"name", "separation_m", "separation_vertical_m", "on_conflict", "max_delay_s",
              "vehicles"}
VEHICLE_KEYS = {"system_id", "mission", "start_delay_s"}
ON_CONFLICT = ("delay", "refuse")
MAX_SEPARATION_M = 10_000.0
MAX_DELAY_LIMIT_S = 3_600.0
DEFAULT_MAX_DELAY_S = 600.0
MAX_START_DELAY_S = 86_400.0
MAX_VEHICLES = 255
MAX_FILE_BYTES = 1 << 20
_FLEET_KEY = re.compile(r"^(\{\s*)?['\"]?fleet['\"]?\s*:", re.MULTILINE)
YAML_SUFFIXES = (".yaml", ".yml")


@dataclass(frozen=True)
class FleetVehicleSpec:
    """One vehicle of the fleet file: system id, mission file (resolved) and its requested
    start, s after the fleet's start."""

    system_id: int
    mission_path: Path
    start_delay_s: float = 0.0


@dataclass(frozen=True)
class FleetSpec:
    """A read fleet file (module docstring). separation_vertical_m None: horizontal only."""

    source_path: Path
    name: str
    separation_m: float
    separation_vertical_m: float | None
    on_conflict: str
    max_delay_s: float
    vehicles: tuple[FleetVehicleSpec, ...]


def is_fleet_file(path: str | Path) -> bool:
    """True for a YAML file with a top-level `fleet:` key (block style at the start of a
    line, or a flow mapping that starts with it). Unreadable files are not fleet files (the
    mission reader then reports them)."""
    source = Path(path)
    if source.suffix.lower() not in YAML_SUFFIXES:
        return False
    try:   # regular files only, opened without blocking (a FIFO named x.yaml never hangs)
        head = read_input_head(source, MAX_FILE_BYTES + 1)
    except InputError:
        return False
    text = head.decode("utf-8-sig", errors="replace")
    return _FLEET_KEY.search(text) is not None


class _Reader(DocumentReader):

    def number(self, value: Any, where: str, low: float, high: float, *,
               low_open: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(where, f"expected a number, got {value!r:.60}")
        if isinstance(value, int) and abs(value) > 10**15:
            raise self.fail(where, f"must be in {'(' if low_open else '['}{low:g}, {high:g}]")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(where, f"must be finite, got {number}")
        if number > high or number < low or (low_open and number == low):
            raise self.fail(where, f"must be in {'(' if low_open else '['}{low:g}, {high:g}], "
                            f"got {number:g}")
        return number

    def vehicle(self, raw: Any, where: str, ids: dict[int, int], index: int) -> FleetVehicleSpec:
        keys = self.mapping(raw, where, VEHICLE_KEYS, {"system_id", "mission"})
        sysid = keys["system_id"]
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise self.fail(f"{where}.system_id", f"must be an integer in 1..255, got "
                            f"{sysid!r:.60}")
        if sysid in ids:
            raise self.fail(f"{where}.system_id", f"{sysid} is also the system id of "
                            f"vehicles[{ids[sysid]}]")
        ids[sysid] = index
        mission = keys["mission"]
        if not isinstance(mission, str) or not mission.strip() or "\0" in mission:
            raise self.fail(f"{where}.mission", f"expected a file name, got {mission!r:.60}")
        path = Path(mission)
        if not path.is_absolute():
            path = self.source.parent / path
        if not path.is_file():
            problem = "is not a file" if path.exists() else "does not exist"
            raise self.fail(f"{where}.mission", f"{path} {problem}")
        if path.resolve() == self.source.resolve() or is_fleet_file(path):
            raise self.fail(f"{where}.mission", f"{path} is a fleet file, not a mission")
        delay = (self.number(keys["start_delay_s"], f"{where}.start_delay_s", 0.0,
                             MAX_START_DELAY_S) if "start_delay_s" in keys else 0.0)
        return FleetVehicleSpec(sysid, path, delay)


def read_fleet_text(source: Path) -> str:
    """The fleet file's text (a regular file, UTF-8, a byte-order mark dropped, at most
    1 MiB)."""
    raw = read_input(source, MAX_FILE_BYTES, "fleet file")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(source, f"not UTF-8 text (byte {exc.start})", item="file") from None


def load_fleet(path: str | Path, text: str | None = None) -> FleetSpec:
    """Read a fleet file (format in the module docstring). Raises InputError (one line:
    file, item, problem) for anything wrong, before any mission is read."""
    source = Path(path)
    if text is None:
        text = read_fleet_text(source)
    # The mission reader's strict YAML: no aliases, duplicate keys or tags; bounded.
    root = parse_yaml(source, text)
    r = _Reader(source)
    if root is None:
        raise InputError(source, "empty fleet file", item="file")
    fleet = r.mapping(r.mapping(root, "file", TOP_KEYS, TOP_KEYS)["fleet"], "fleet",
                      FLEET_KEYS, {"separation_m", "vehicles"})
    separation = r.number(fleet["separation_m"], "fleet.separation_m", 0.0, MAX_SEPARATION_M,
                          low_open=True)
    vertical = (r.number(fleet["separation_vertical_m"], "fleet.separation_vertical_m", 0.0,
                         MAX_SEPARATION_M, low_open=True)
                if "separation_vertical_m" in fleet else None)
    on_conflict = fleet.get("on_conflict", "delay")
    if on_conflict not in ON_CONFLICT:
        raise r.fail("fleet.on_conflict", f"must be delay or refuse, got {on_conflict!r:.60}")
    max_delay = (r.number(fleet["max_delay_s"], "fleet.max_delay_s", 0.0, MAX_DELAY_LIMIT_S)
                 if "max_delay_s" in fleet else DEFAULT_MAX_DELAY_S)
    name = fleet.get("name", source.stem)
    if not isinstance(name, str) or not name.strip():
        raise r.fail("fleet.name", f"must be a non-empty string, got {name!r:.60}")
    raw = fleet["vehicles"]
    if not isinstance(raw, list) or not raw:
        raise r.fail("fleet.vehicles", "must be a non-empty list")
    if len(raw) > MAX_VEHICLES:
        raise r.fail("fleet.vehicles", f"{len(raw)} vehicles; at most {MAX_VEHICLES} (one "
                     "per system id)")
    ids: dict[int, int] = {}
    vehicles = tuple(r.vehicle(v, f"fleet.vehicles[{i}]", ids, i) for i, v in enumerate(raw))
    return FleetSpec(source, name, separation, vertical, on_conflict, max_delay, vehicles)
