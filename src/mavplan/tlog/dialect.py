"""Message tables from a pymavlink dialect: CRC_EXTRA, payload sizes and numpy dtypes by msgid.

pymavlink's generated classes carry everything a vectorised decoder needs: the wire-order field
names (`ordered_fieldnames`), one struct character per field (`native_format`), array lengths and
the CRC_EXTRA seed. This module turns them into lookup arrays indexed by msgid and into numpy
structured dtypes whose byte layout is the (zero-padded) MAVLink payload.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from functools import lru_cache
from types import ModuleType

import numpy as np

from mavplan.errors import InputError

_NUMPY_CODE = {
    "B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4",
    "Q": "<u8", "q": "<i8", "f": "<f4", "d": "<f8",
}
_SIZE = {"B": 1, "b": 1, "c": 1, "H": 2, "h": 2, "I": 4, "i": 4, "Q": 8, "q": 8, "f": 4, "d": 8}


@dataclass(frozen=True)
class Dialect:
    """Lookup tables for one pymavlink dialect.

    crc_extra_table: (max msgid + 2,) int16, -1 where the msgid is not in the dialect (the last
    entry stands for every msgid beyond the dialect's largest).
    module: the pymavlink dialect module (for `MAVLink` objects and enums).
    """

    name: str
    module: ModuleType
    crc_extra_table: np.ndarray
    ids_by_name: dict[str, int]
    names_by_id: dict[int, str]

    def crc_extra(self, msgid: np.ndarray) -> np.ndarray:
        """(k,) msgids -> (k,) int16 CRC_EXTRA, -1 for msgids the dialect does not define."""
        last = self.crc_extra_table.shape[0] - 1
        return self.crc_extra_table[np.minimum(msgid, last)]

    def message_class(self, msgid: int) -> type:
        return self.module.mavlink_map[msgid]

    def msgid(self, name: str) -> int:
        """The msgid of a message name (case-insensitive); InputError if unknown."""
        try:
            return self.ids_by_name[name.upper()]
        except KeyError:
            raise InputError(None, f"unknown MAVLink message type {name!r} "
                             f"in dialect {self.name}") from None

    def payload_dtype(self, msgid: int) -> np.dtype:
        return _payload_dtype(self.name, msgid)

    def payload_size(self, msgid: int) -> int:
        return int(self.message_class(msgid).unpacker.size)


@lru_cache(maxsize=8)
def load_dialect(name: str = "ardupilotmega") -> Dialect:
    """Load a MAVLink 2 pymavlink dialect (v20 definitions also decode MAVLink 1 packets)."""
    try:
        module = importlib.import_module(f"pymavlink.dialects.v20.{name}")
    except ImportError:
        raise InputError(None, f"unknown MAVLink dialect {name!r}") from None
    crc_extra = np.full(max(module.mavlink_map) + 2, -1, dtype=np.int16)
    ids_by_name: dict[str, int] = {}
    names_by_id: dict[int, str] = {}
    for msgid, cls in module.mavlink_map.items():
        crc_extra[msgid] = cls.crc_extra
        ids_by_name[cls.msgname] = msgid
        names_by_id[msgid] = cls.msgname
    return Dialect(name, module, crc_extra, ids_by_name, names_by_id)


@lru_cache(maxsize=512)
def _payload_dtype(dialect_name: str, msgid: int) -> np.dtype:
    """Structured dtype of a full-length payload in wire order (packed, little-endian).

    char arrays become fixed-length bytes ('S50'); other arrays become subarray fields.
    """
    cls = load_dialect(dialect_name).message_class(msgid)
    names, formats, offsets = [], [], []
    offset = 0
    for name, code, count in zip(cls.ordered_fieldnames, cls.native_format.decode().lstrip("<"),
                                 cls.array_lengths):
        n = max(count, 1)
        if code == "c":
            fmt: object = f"S{n}"
        else:
            fmt = _NUMPY_CODE[code] if count == 0 else (_NUMPY_CODE[code], (count,))
        names.append(name)
        formats.append(fmt)
        offsets.append(offset)
        offset += _SIZE[code] * n
    assert offset == cls.unpacker.size, (cls.msgname, offset, cls.unpacker.size)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": offset})
