"""Vectorised MAVLink checksum (CRC-16/MCRF4XX, "X.25" in pymavlink) over many packets at once.

Packets of equal CRC-input length are stacked into a (k, L) byte matrix and the table-driven CRC
runs column by column, so the Python-level cost is per distinct length, not per packet.
"""

from __future__ import annotations

import numpy as np


def _table() -> np.ndarray:
    table = np.zeros(256, dtype=np.uint16)
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0x8408 if crc & 1 else crc >> 1
        table[byte] = crc
    return table


CRC_TABLE = _table()


def crc_rows(rows: np.ndarray, init: np.ndarray | None = None) -> np.ndarray:
    """CRC of each row of a (k, L) uint8 matrix; returns (k,) uint16.

    `init` (k,) uint16 continues earlier CRCs (default 0xFFFF, the MAVLink seed).
    """
    k = rows.shape[0]
    crc = np.full(k, 0xFFFF, dtype=np.uint16) if init is None else init.astype(np.uint16)
    for column in rows.T:
        crc = (crc >> 8) ^ CRC_TABLE[(crc ^ column) & 0xFF]
    return crc


def crc_extra_step(crc: np.ndarray, extra: np.ndarray) -> np.ndarray:
    """Accumulate one CRC_EXTRA byte per packet: (k,) uint16 crc, (k,) extra -> (k,) uint16."""
    return (crc >> 8) ^ CRC_TABLE[(crc ^ extra.astype(np.uint16)) & 0xFF]
