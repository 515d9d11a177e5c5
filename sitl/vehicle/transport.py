"""Loopback/LAN transports: udpout://, udpin://, tcpin://, each answering whoever talks to it.

A peer becomes a destination only after it sent one valid MAVLink packet (good CRC, and a
good signature when signing is on), so garbage never makes the vehicle transmit anywhere.
Every peer has its own parser, so one peer's junk cannot corrupt another's frames.
"""

from __future__ import annotations

import socket
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

MAX_PEERS = 16            # per link; the oldest silent peer is dropped beyond this
MAX_DATAGRAMS_PER_POLL = 256
Address = tuple[str, int]


@dataclass(frozen=True)
class Endpoint:
    scheme: str  # "udpout" | "udpin" | "tcpin"
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.scheme}://{self.host}:{self.port}"


def parse_endpoint(url: str) -> Endpoint:
    """Parse a MAVSDK-style URL; raises ValueError naming the problem."""
    scheme, sep, rest = url.partition("://")
    if not sep or scheme not in ("udpout", "udpin", "tcpin"):
        raise ValueError(f"{url!r}: scheme must be udpout://, udpin:// or tcpin://")
    host, sep, port_text = rest.rpartition(":")
    if not sep or not port_text.isdigit() or not 0 <= int(port_text) <= 65535:
        raise ValueError(f"{url!r}: expected HOST:PORT")
    host = host or "0.0.0.0"
    if scheme == "udpout" and int(port_text) == 0:
        raise ValueError(f"{url!r}: udpout needs a destination port")
    return Endpoint(scheme, host, int(port_text))


class Peer:
    """One remote party: its address, its own parser, and whether it has proven itself."""

    def __init__(self, address: Any, make_parser: Callable[[], Any], trusted: bool = False) -> None:
        self.address = address
        self.parser = make_parser()
        self.trusted = trusted


class Link:
    """One endpoint. `poll()` returns decoded messages with their peer; `send()` fans out."""

    def __init__(self, endpoint: Endpoint, make_parser: Callable[[], Any]) -> None:
        self.endpoint = endpoint
        self._make_parser = make_parser
        self.peers: OrderedDict[Any, Peer] = OrderedDict()
        self.rx_errors = 0
        self._tcp_clients: dict[socket.socket, Peer] = {}
        if endpoint.scheme == "tcpin":
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self.sock.bind((endpoint.host, endpoint.port))
            self.sock.listen(4)
        else:
            self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            if endpoint.scheme == "udpin":
                self.sock.bind((endpoint.host, endpoint.port))
            else:
                self.sock.bind(("0.0.0.0", 0))
                target = (socket.gethostbyname(endpoint.host), endpoint.port)
                self.peers[target] = Peer(target, make_parser, trusted=True)
        self.sock.setblocking(False)
        self.bound_port: int = self.sock.getsockname()[1]

    def sockets(self) -> list[socket.socket]:
        return [self.sock, *self._tcp_clients]

    def close(self) -> None:
        for s in self.sockets():
            try:
                s.close()
            except OSError:
                pass

    # -- receive ---------------------------------------------------------------------------------
    def feed(self, data: bytes, address: Any) -> list[tuple[Any, Peer]]:
        """Parse bytes from `address` (also the in-process entry point for tests)."""
        peer = self.peers.get(address)
        if peer is None:
            peer = Peer(address, self._make_parser)
            self.peers[address] = peer
            while len(self.peers) > MAX_PEERS:
                oldest = next(iter(self.peers))
                self.peers.pop(oldest)
        if not isinstance(address, socket.socket):
            _reset(peer.parser)  # UDP: a datagram never continues the previous one's frame
        try:
            msgs = peer.parser.parse_buffer(data) or []
        except Exception:  # noqa: BLE001 (pymavlink raises many kinds on hostile input)
            self.rx_errors += 1
            _reset(peer.parser)
            return []
        good = []
        for m in msgs:
            if m.get_type() in ("BAD_DATA", "UNKNOWN") or m.get_srcSystem() == 0:
                self.rx_errors += 1
                continue
            good.append((m, peer))
        if good and not peer.trusted:
            peer.trusted = True
            self.peers.move_to_end(address)
        return good

    def poll(self, sock: socket.socket) -> list[tuple[Any, Peer]]:
        out: list[tuple[Any, Peer]] = []
        if self.endpoint.scheme == "tcpin":
            if sock is self.sock:
                try:
                    client, address = self.sock.accept()
                    client.setblocking(False)
                    self._tcp_clients[client] = Peer(client, self._make_parser, trusted=True)
                except OSError:
                    pass
                return out
            peer = self._tcp_clients.get(sock)
            try:
                data = sock.recv(65536)
            except BlockingIOError:
                return out
            except OSError:
                data = b""
            if not data:
                self._tcp_clients.pop(sock, None)
                sock.close()
                return out
            self.peers[sock] = peer  # type: ignore[assignment]
            return self.feed(data, sock)
        for _ in range(MAX_DATAGRAMS_PER_POLL):
            try:
                data, address = self.sock.recvfrom(65536)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from an absent peer and the like
                continue
            out.extend(self.feed(data, address))
        return out

    # -- send ---------------------------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        if self.endpoint.scheme == "tcpin":
            for client in list(self._tcp_clients):
                try:
                    client.send(data)
                except BlockingIOError:
                    pass  # slow reader: drop this packet rather than block the vehicle
                except OSError:
                    self._tcp_clients.pop(client, None)
                    client.close()
            return
        for address, peer in self.peers.items():
            if peer.trusted:
                try:
                    self.sock.sendto(data, address)
                except OSError:
                    pass


def _reset(parser: Any) -> None:
    parser.buf = bytearray()
    parser.buf_index = 0
    parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
    parser.have_prefix_error = False


def make_parser_factory(signing_key: bytes | None, signing_state: Any = None) -> Callable[[], Any]:
    """A factory of robust pymavlink parsers (with strict signature checks when keyed)."""

    # One signing state for every peer's parser: the devguide keeps the last timestamp per
    # stream (link_id, sysid, compid), not per address, so a signed packet captured from
    # one peer and replayed from another address is still a replay.
    shared_signing: Any = None

    def make() -> Any:
        nonlocal shared_signing
        mav = mavlink2.MAVLink(None)
        mav.robust_parsing = True
        if signing_key is not None:
            from .signing import configure
            if shared_signing is None:
                configure(mav, signing_key, sign_outgoing=False, state=signing_state)
                shared_signing = mav.signing
            else:
                mav.signing = shared_signing
                configure(mav, signing_key, sign_outgoing=False, reset_timestamp=False,
                          state=signing_state)
        return mav

    return make
