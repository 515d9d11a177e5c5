"""pymavlink, with MAVLink 2 and the ardupilotmega dialect chosen explicitly.

Every module in link/ imports `mavlink` (the ardupilotmega dialect, a
superset of common) from here, so the wire protocol is chosen in one place. The dialect
module is imported by name (pymavlink.dialects.v20.ardupilotmega) rather than through the
MAVLINK20 environment variable, so importing mavplan changes nothing for the rest of the
process; `use_mavlink2` puts an opened mavutil connection on this dialect.

`mavutil` itself is imported only when a transport is opened (endpoints.open_connection):
at its import pymavlink sets MAVLINK_DIALECT=all when that variable is unset, which is
pymavlink's own doing and the only environment change a connection makes.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = ["mavlink", "use_mavlink2"]


def use_mavlink2(conn: Any) -> Any:
    """Give a freshly opened mavutil connection a MAVLink 2 encoder/parser of this
    dialect (mavutil picks its module-wide one, MAVLink 1 unless MAVLINK20 is set), and stop
    mavutil's auto-switch, which would set MAVLINK20 for the whole process."""
    conn.mav = mavlink.MAVLink(conn, srcSystem=conn.source_system,
                               srcComponent=conn.source_component)
    conn.mav.robust_parsing = True
    conn.WIRE_PROTOCOL_VERSION = mavlink.WIRE_PROTOCOL_VERSION
    conn.first_byte = False
    return conn
