"""The parameter protocol, just enough for take-off settings: read and set one value."""

from __future__ import annotations

from typing import Any

from mavplan.errors import LinkError
from mavplan.link._mavlink import mavlink
from mavplan.link.subscription import LinkTimeout, as_vehicle


def _param_id(message: object) -> str:
    raw = getattr(message, "param_id")
    return raw.decode("ascii", "replace").rstrip("\0") if isinstance(raw, bytes) else str(raw)


def get_param(vehicle: Any, name: str, *, timeout_s: float = 1.0, retries: int = 3) -> float:
    """PARAM_REQUEST_READ → PARAM_VALUE from `vehicle` (a Vehicle, or a Session's);
    LinkError after the retries."""
    vehicle = as_vehicle(vehicle)
    with vehicle.subscribe("PARAM_VALUE", condition=lambda m: _param_id(m) == name) as values:
        for _ in range(retries + 1):
            vehicle.send(vehicle.mav.param_request_read_encode(
                vehicle.system_id, vehicle.component_id, name.encode("ascii"), -1))
            try:
                return float(values.get(timeout_s).param_value)
            except LinkTimeout:
                continue
    raise LinkError(f"parameter {name}: no PARAM_VALUE after {retries + 1} requests")


def set_param(vehicle: Any, name: str, value: float, *,
              param_type: int = mavlink.MAV_PARAM_TYPE_REAL32, timeout_s: float = 1.0,
              retries: int = 3) -> float:
    """PARAM_SET → PARAM_VALUE echo; returns the value the vehicle reports."""
    vehicle = as_vehicle(vehicle)
    with vehicle.subscribe("PARAM_VALUE", condition=lambda m: _param_id(m) == name) as values:
        for _ in range(retries + 1):
            vehicle.send(vehicle.mav.param_set_encode(
                vehicle.system_id, vehicle.component_id, name.encode("ascii"), float(value),
                param_type))
            try:
                reported = float(values.get(timeout_s).param_value)
            except LinkTimeout:
                continue
            if abs(reported - value) > 1e-4 * max(1.0, abs(value)):
                raise LinkError(f"parameter {name}: vehicle kept {reported:g}, not {value:g}")
            return reported
    raise LinkError(f"parameter {name}: no PARAM_VALUE after {retries + 1} PARAM_SETs")
