"""tlogs: fast reader (header index, vectorised CRC, selective numpy decode), writer, replay."""

from pathlib import Path

from mavplan.tlog.dialect import Dialect, load_dialect
from mavplan.tlog.reader import MessageArrays, ScanStats, Tlog
from mavplan.tlog.writer import LINK_OUTGOING, TlogWriter

__all__ = ["Dialect", "LINK_OUTGOING", "MessageArrays", "ScanStats", "Tlog", "TlogWriter",
           "load_dialect", "open_tlog"]


def open_tlog(path: str | Path, dialect: str = "ardupilotmega") -> Tlog:
    """Read and index a tlog file (see `Tlog`)."""
    return Tlog.open(path, dialect)
