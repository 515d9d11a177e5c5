"""Is a live vehicle already talking on a port? (`mavplan replay` warns before it mixes a
recorded vehicle into a live one's traffic.)

A ground station on UDP 14550 would see a replayed vehicle and a live one with the same
system id as one vehicle jumping between two states: the simulator (`mavplan sitl`), PX4
SITL and ArduPilot SITL all send to 14550. While no ground station holds the port, the
datagrams sent to it can be heard by binding it for a moment; a port that is taken (a
ground station listens) cannot be checked this way, and the answer is then "unknown".
"""

from __future__ import annotations

import errno
import socket
import time
from collections.abc import Collection

from mavplan.link._mavlink import mavlink
from mavplan.link.endpoints import Endpoint

DEFAULT_LISTEN_S = 1.2   # wall: a vehicle sends HEARTBEAT at 1 Hz at least
_MAX_DATAGRAMS = 2000    # a bound on the work of one check, whatever arrives


def vehicles_sending_to(endpoint: Endpoint, listen_s: float = DEFAULT_LISTEN_S,
                        wanted: Collection[int] = ()) -> set[int] | None:
    """The system ids of vehicles (HEARTBEAT with an autopilot) heard sending to the UDP port
    of `endpoint` (udpout) within `listen_s` wall seconds, or None when that cannot be known:
    not a udpout endpoint, an address not of this machine, or a port another program holds.
    Returns as soon as a system id in `wanted` is heard."""
    if endpoint.scheme != "udpout" or endpoint.port is None or listen_s <= 0:
        return None
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        try:
            sock.bind((endpoint.host, endpoint.port))
        except OSError as error:
            if error.errno in (errno.EADDRINUSE, errno.EADDRNOTAVAIL, errno.EACCES):
                return None
            raise
        return _listen(sock, listen_s, set(wanted))
    finally:
        sock.close()


def _listen(sock: socket.socket, listen_s: float, wanted: set[int]) -> set[int]:
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    heard: set[int] = set()
    deadline = time.monotonic() + listen_s
    for _ in range(_MAX_DATAGRAMS):
        left = deadline - time.monotonic()
        if left <= 0:
            break
        sock.settimeout(left)
        try:
            data = sock.recv(65535)
        except (socket.timeout, BlockingIOError):
            break
        try:
            messages = parser.parse_buffer(data) or []
        except mavlink.MAVError:
            continue
        for message in messages:
            if (message.get_type() == "HEARTBEAT"
                    and message.autopilot != mavlink.MAV_AUTOPILOT_INVALID):
                heard.add(message.get_srcSystem())
        if heard & wanted:
            break
    return heard
