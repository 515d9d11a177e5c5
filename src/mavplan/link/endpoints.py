"""Connection endpoints in MAVSDK's URL style, opened with pymavlink's mavutil.

    udpin://HOST:PORT      listen for the vehicle (PX4 SITL sends to 14540)
    udpout://HOST:PORT     send to a vehicle that listens
    tcpout://HOST:PORT     connect to a TCP server (e.g. ArduPilot SITL on 5760)
    serial:///dev/ttyX:BAUD

The default, `udpin://0.0.0.0:14540`, matches MAVSDK's examples, so a vehicle that sends
to the standard offboard port is found with no arguments.
"""

from __future__ import annotations

import errno
import re
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mavplan.errors import InputError, LinkError

if TYPE_CHECKING:  # pymavlink is imported on first use: `mavplan --help` stays quick
    from pymavlink import mavutil

DEFAULT_ENDPOINT = "udpin://0.0.0.0:14540"
SCHEMES = ("udpin", "udpout", "tcpout", "serial")

_HOST_PORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]+):(?P<port>\d{1,5})$")
_SERIAL = re.compile(r"^(?P<device>/[^:]+)(?::(?P<baud>\d+))?$")


@dataclass(frozen=True)
class Endpoint:
    """A parsed connection URL. `port` is None for serial; `baud` is None for networks."""

    scheme: str
    host: str
    port: int | None = None
    baud: int | None = None

    @property
    def url(self) -> str:
        if self.scheme == "serial":
            return f"serial://{self.host}:{self.baud}"
        return f"{self.scheme}://{self.host}:{self.port}"

    def __str__(self) -> str:
        return self.url

    def mavutil_device(self) -> str:
        """The device string mavutil.mavlink_connection understands."""
        if self.scheme == "serial":
            return self.host
        prefix = {"udpin": "udpin", "udpout": "udpout", "tcpout": "tcp"}[self.scheme]
        return f"{prefix}:{self.host}:{self.port}"


def parse_endpoint(url: str) -> Endpoint:
    """Parse a MAVSDK-style URL; a bad one is an InputError naming it."""
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in SCHEMES:
        raise InputError(url, f"unsupported connection URL (use one of "
                              f"{', '.join(s + '://' for s in SCHEMES)})")
    if scheme == "serial":
        match = _SERIAL.match(rest)
        if not match:
            raise InputError(url, "serial URL must look like serial:///dev/ttyACM0:57600")
        return Endpoint("serial", match["device"], None, int(match["baud"] or 57600))
    match = _HOST_PORT.match(rest)
    if not match or not 0 < int(match["port"]) < 65536:
        raise InputError(url, f"{scheme} URL must look like {scheme}://HOST:PORT")
    return Endpoint(scheme, match["host"], int(match["port"]))


def open_connection(endpoint: Endpoint, source_system: int, source_component: int
                    ) -> mavutil.mavfile:
    """Open the transport; an unreachable endpoint is a LinkError naming it."""
    from mavplan.link._mavlink import mavutil

    try:
        if endpoint.scheme == "serial":
            return mavutil.mavlink_connection(endpoint.host, baud=endpoint.baud or 57600,
                                              source_system=source_system,
                                              source_component=source_component)
        conn = mavutil.mavlink_connection(endpoint.mavutil_device(), source_system=source_system,
                                          source_component=source_component,
                                          retries=0, autoreconnect=False)
    except (OSError, ValueError) as error:
        raise LinkError(f"cannot open {endpoint.url}: {error}") from error
    if endpoint.scheme == "udpin":
        _defer_peer_learning(conn)
    return conn


def _defer_peer_learning(conn: mavutil.mavfile) -> None:
    """udpin: remember each datagram's sender instead of sending to it at once.

    mavutil sends everything to every address a datagram ever came from, so one stray or
    hostile datagram would receive all our (signed) traffic. The Session adds a sender to
    `conn.clients` only once a packet from it was accepted (good CRC, good signature when
    signing, from the chosen vehicle once there is one): see `learn_last_sender`."""
    sock = conn.port
    conn.last_sender = None

    def recv(n: int | None = None) -> bytes | str:
        try:
            data, address = sock.recvfrom(65535)
        except OSError as error:
            if error.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                return ""
            raise
        conn.last_sender = address
        return data

    conn.recv = recv


def learn_last_sender(conn: mavutil.mavfile) -> None:
    """Send to the sender of the datagram just accepted from now on (udpin only)."""
    address = getattr(conn, "last_sender", None)
    if address is not None:
        conn.clients.add(address)
        conn.clients_last_alive[address] = time.time()
