"""What `mavplan upload | download | clear` do, as library functions tests call directly.

`source` is a Plan (mavplan.plan) or a Mission (mavplan.mission): both carry `home`,
`items`, `fence` and `rally`. With `densify_tolerance_m`, the mission items are replaced
by waypoints that follow the Plan's trajectory (mavplan.densify).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mavplan.errors import InputError, LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.commands import CommandSender
from mavplan.link.mission_client import DownloadResult, MissionClient, ProgressCallback, UploadResult
from mavplan.link.mission_wire import MISSION_TYPE_NAMES
from mavplan.link.subscription import as_vehicle
from mavplan.mission.model import GeodeticPoint, MissionItem

TYPE_CODES = {name: code for code, name in MISSION_TYPE_NAMES.items()}


def mission_types(choice: str) -> tuple[int, ...]:
    """'all' → (0, 1, 2); 'fence' → (1,) ..."""
    return tuple(TYPE_CODES.values()) if choice == "all" else (TYPE_CODES[choice],)


def load_source(path: str | Path) -> Any:
    """A Plan from a mavplan plan file, else a Mission from a mission file (InputError)."""
    path = Path(path)   # the readers refuse what is absent or not a regular file
    if _is_plan_file(path):
        from mavplan.plan import load_plan
        return load_plan(path)
    from mavplan.mission import load_mission
    return load_mission(path)


def load_upload_source(path: str | Path, densify: bool = False) -> Any:
    """What `upload` sends: a Plan from a plan file; otherwise the mission file's items as
    they are (`mavplan.mission.loader.read_mission_items`: a mission it cannot fly, e.g.
    with NAV_LOITER_TURNS, is uploaded like MAVProxy's `wp load` does). With `densify` the
    trajectory is needed, so a mission file is read (and then compiled) for flight."""
    path = Path(path)   # the readers refuse what is absent or not a regular file
    if densify or _is_plan_file(path):
        return load_source(path)
    from mavplan.mission.loader import read_mission_items
    return read_mission_items(path)


def _is_plan_file(path: Path) -> bool:
    from mavplan.file_kinds import COMPILED_PLAN, kind_of_file
    return kind_of_file(path) == COMPILED_PLAN


# MISSION_COUNT.count is a uint16; an ArduPilot vehicle also takes its home as item 0.
MAX_UPLOAD_ITEMS = 65_534


def items_for_upload(source: Any, mission_type: int,
                     densify_tolerance_m: float | None = None, *,
                     path: str | Path | None = None) -> list[MissionItem]:
    """The items of one type that `upload` sends for `source` (read from `path`, named in
    errors); InputError when MAVLink's mission protocol cannot carry that many."""
    items = _items_for_upload(source, mission_type, densify_tolerance_m)
    if len(items) > MAX_UPLOAD_ITEMS:
        kind = {1: "fence", 2: "rally"}.get(mission_type, "mission")
        raise InputError(path,
                         f"{len(items)} {kind} items: MAVLink's mission protocol carries at "
                         f"most {MAX_UPLOAD_ITEMS} (its count is 16 bits, with the home item)",
                         item=kind)
    return items


def _items_for_upload(source: Any, mission_type: int,
                      densify_tolerance_m: float | None) -> list[MissionItem]:
    if mission_type == 1:
        return list(source.fence)
    if mission_type == 2:
        return list(source.rally)
    if densify_tolerance_m is None:
        return list(source.items)
    from mavplan.densify import DensifyError, densified_mission_items
    plan = source
    if not hasattr(source, "trajectory"):
        from mavplan.compiler import compile_mission
        plan = compile_mission(source)
    try:
        return densified_mission_items(plan, densify_tolerance_m)
    except DensifyError as error:
        raise InputError(None, str(error), item="--tolerance") from None


def upload_source(vehicle: Any, source: Any, *, types: Iterable[int] = (0, 1, 2),
                  densify_tolerance_m: float | None = None, verify: bool = True,
                  skip_empty: bool = True, progress: ProgressCallback | None = None,
                  client: MissionClient | None = None) -> list[UploadResult]:
    """Upload each requested type; with `skip_empty`, types with no items are left alone
    on the vehicle (an explicit empty upload would clear them)."""
    client = client or MissionClient(vehicle)
    results = []
    for mission_type in types:
        items = items_for_upload(source, mission_type, densify_tolerance_m)
        if not items and skip_empty:
            continue
        results.append(client.upload(items, mission_type=mission_type, home=source.home,
                                     verify=verify, progress=progress))
    return results


def vehicle_home(vehicle: Any, downloaded: DownloadResult | None = None,
                 timeout_s: float = 1.0) -> GeodeticPoint | None:
    """Home: ArduPilot's mission item 0, else HOME_POSITION (requested), else None."""
    if downloaded is not None and downloaded.home is not None:
        item = downloaded.home
        return GeodeticPoint(item.x, item.y, item.z)
    vehicle = as_vehicle(vehicle)
    message = vehicle.latest("HOME_POSITION")
    if message is None:
        with vehicle.subscribe("HOME_POSITION") as homes:
            try:
                CommandSender(vehicle, timeout_s=timeout_s, retries=1).long(
                    mavlink.MAV_CMD_REQUEST_MESSAGE, (mavlink.MAVLINK_MSG_ID_HOME_POSITION,))
                message = homes.get(timeout_s)
            except LinkError:
                return None
    return GeodeticPoint(message.latitude / 1e7, message.longitude / 1e7, message.altitude / 1e3)


@dataclass(frozen=True)
class DownloadSummary:
    path: Path
    home: GeodeticPoint
    counts: dict[str, int]
    warnings: tuple[str, ...]


def download_to_file(vehicle: Any, path: str | Path, *,
                     progress: ProgressCallback | None = None,
                     client: MissionClient | None = None) -> DownloadSummary:
    """Download the mission (and for .plan files fence and rally) and write `path`
    atomically: .waypoints/.txt as QGC WPL 110, .plan as a QGroundControl plan."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".waypoints", ".txt", ".plan"):
        raise InputError(path, "output must end in .waypoints, .txt or .plan")
    vehicle = as_vehicle(vehicle)
    client = client or MissionClient(vehicle)
    mission = client.download(mission_type=0, progress=progress)
    counts = {"mission": len(mission.items)}
    warnings: list[str] = []
    extra: dict[int, tuple[MissionItem, ...]] = {1: (), 2: ()}
    if suffix == ".plan":
        for mission_type in (1, 2):
            name = MISSION_TYPE_NAMES[mission_type]
            try:
                extra[mission_type] = client.download(mission_type=mission_type).items
                counts[name] = len(extra[mission_type])
            except LinkError as error:   # many vehicles store no fence or rally points
                warnings.append(f"{name} not downloaded: {error}")
    home = vehicle_home(vehicle, mission)
    if home is None:
        first = next((i for i in mission.items if i.frame in (0, 3, 5, 6, 10, 11)), None)
        home = GeodeticPoint(first.x, first.y, 0.0) if first else GeodeticPoint(0.0, 0.0, 0.0)
        warnings.append("vehicle reported no home position; home written from the first item")
    from mavplan.mission import write_qgc_plan, write_wpl
    if suffix == ".plan":   # what the vehicle's HEARTBEAT says it is, not a PX4 default
        from mavplan.mission.qgc_plan import unwritable_items
        left_out = unwritable_items(extra[1], extra[2])
        if left_out:
            warnings.append(f"{len(left_out)} fence/rally item(s) not written, the vehicle's "
                            f"values make no fence or point: {'; '.join(left_out[:3])}"
                            + ("; ..." if len(left_out) > 3 else ""))
        write_qgc_plan(path, home, mission.items, fence=extra[1], rally=extra[2],
                       autopilot=vehicle.autopilot_type, vehicle_type=vehicle.vehicle_type)
    else:
        write_wpl(path, home, mission.items)
    return DownloadSummary(path, home, counts, tuple(warnings))


def clear_types(vehicle: Any, types: Iterable[int],
                client: MissionClient | None = None) -> None:
    client = client or MissionClient(vehicle)
    for mission_type in types:
        client.clear(mission_type=mission_type)


def describe_vehicle(vehicle: Any) -> str:
    vehicle = as_vehicle(vehicle)
    return f"vehicle {vehicle.system_id}/{vehicle.component_id} ({vehicle.autopilot.name}) " \
           f"on {vehicle.endpoint}"

