"""Connection endpoints in MAVSDK's URL style, opened with pymavlink's mavutil.

    udpin://HOST:PORT      listen for the vehicle (PX4 SITL sends to 14540)
    udpout://HOST:PORT     send to a vehicle that listens
    tcpout://HOST:PORT     connect to a TCP server (e.g. ArduPilot SITL on 5760)
    tcpin://HOST:PORT      listen for a TCP connection (a vehicle or a relay that connects)
    serial:///dev/ttyX:BAUD

The forms MAVProxy, pymavlink and older MAVSDK take are read as the same endpoints
(`parse_endpoint`; `Endpoint.url` is always the MAVSDK form):

    udp:HOST:PORT, udpin:HOST:PORT      udpin://HOST:PORT   (pymavlink's udp: listens)
    udpout:HOST:PORT                    udpout://HOST:PORT
    tcp:HOST:PORT, tcp://HOST:PORT      tcpout://HOST:PORT
    tcpin:HOST:PORT                     tcpin://HOST:PORT
    udp://:PORT, udp://HOST:PORT        udpin://0.0.0.0:PORT, udpin://HOST:PORT (MAVSDK < 2)
    /dev/ttyACM0,57600  /dev/ttyACM0:57600  /dev/ttyACM0  COM3,57600   serial:// (57600 baud
                                        when none is given)

A listening endpoint without a host (`udpin://:14540`) listens on every interface.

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
SCHEMES = ("udpin", "udpout", "tcpout", "tcpin", "serial")
DEFAULT_BAUD = 57600
LISTENING = ("udpin", "tcpin")
# Other spellings of a scheme -> the MAVSDK scheme they mean.
_ALIASES = {"udp": "udpin", "tcp": "tcpout"}
_MAX_URL = 300   # characters: a device path or host name, not a text to scan

_HOST_PORT = re.compile(r"^(?P<host>[A-Za-z0-9_.\-]*):(?P<port>\d{1,5})$")
_SERIAL = re.compile(r"^(?P<device>/[^:]+|COM\d+)(?::(?P<baud>\d+))?$", re.IGNORECASE)
_DEVICE = re.compile(r"^(?P<device>/[^:,]+|COM\d+)(?:[,:](?P<baud>\d{1,7}))?$", re.IGNORECASE)
FORMS = ("udpin://HOST:PORT", "udpout://HOST:PORT", "tcpout://HOST:PORT", "tcpin://HOST:PORT",
         "serial:///dev/ttyACM0:57600")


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
        prefix = {"udpin": "udpin", "udpout": "udpout", "tcpout": "tcp",
                  "tcpin": "tcpin"}[self.scheme]
        return f"{prefix}:{self.host}:{self.port}"


def parse_endpoint(url: str) -> Endpoint:
    """Parse a connection string: MAVSDK's URL style, or the MAVProxy / pymavlink / older
    MAVSDK forms in the module docstring. A bad one is an InputError naming it and showing
    the forms to use."""
    text = str(url).strip()
    if len(text) > _MAX_URL:
        raise InputError(text[:40] + "…", f"a connection string of {len(text)} characters")
    device = _DEVICE.match(text)
    if device:
        return _serial(text, device["device"], device["baud"])
    scheme, sep, rest = text.partition("://")
    if not sep:   # pymavlink's scheme:host:port
        scheme, sep, rest = text.partition(":")
        if not sep or scheme not in ("udp", "udpin", "udpout", "tcp", "tcpin"):
            raise _unsupported(text)
    scheme = _ALIASES.get(scheme, scheme)
    if scheme not in SCHEMES:
        raise _unsupported(text)
    if scheme == "serial":
        match = _SERIAL.match(rest)
        if not match:
            raise InputError(text, "serial URL must look like serial:///dev/ttyACM0:57600")
        return _serial(text, match["device"], match["baud"])
    match = _HOST_PORT.match(rest)
    if not match or not 0 < int(match["port"]) < 65536:
        raise InputError(text, f"must look like {scheme}://HOST:PORT (port 1-65535)")
    host = match["host"]
    if not host:
        if scheme not in LISTENING:
            raise InputError(text, f"{scheme} needs the host to reach: {scheme}://HOST:PORT")
        host = "0.0.0.0"
    return Endpoint(scheme, host, int(match["port"]))


def _serial(text: str, device: str, baud: str | None) -> Endpoint:
    rate = int(baud) if baud else DEFAULT_BAUD
    if not 0 < rate <= 20_000_000:
        raise InputError(text, f"baud rate {rate} is not in 1..20000000")
    return Endpoint("serial", device, None, rate)


def _unsupported(text: str) -> InputError:
    return InputError(text, "unsupported connection string (use " + ", ".join(FORMS)
                      + "; MAVProxy's udp:HOST:PORT, tcp:HOST:PORT and /dev/ttyACM0,57600 "
                        "also work)")


def open_connection(endpoint: Endpoint, source_system: int, source_component: int
                    ) -> mavutil.mavfile:
    """Open the transport; an unreachable endpoint is a LinkError naming it."""
    from pymavlink import mavutil

    from mavplan.link._mavlink import use_mavlink2

    try:
        if endpoint.scheme == "serial":
            return use_mavlink2(mavutil.mavlink_connection(
                endpoint.host, baud=endpoint.baud or DEFAULT_BAUD, source_system=source_system,
                source_component=source_component))
        conn = mavutil.mavlink_connection(endpoint.mavutil_device(), source_system=source_system,
                                          source_component=source_component,
                                          retries=0, autoreconnect=False)
    except (OSError, ValueError) as error:
        raise LinkError(f"cannot open {endpoint.url}: {error}") from error
    use_mavlink2(conn)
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
