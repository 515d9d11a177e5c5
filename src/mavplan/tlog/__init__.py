"""tlogs: fast reader (header index, vectorised CRC, selective numpy decode), writer, replay.

A tlog (QGC, Mission Planner, MAVProxy, MAVSDK, `mavplan fly`) is a sequence of records
`[8-byte big-endian µs Unix timestamp][raw MAVLink 1 or 2 packet]`.

    from mavplan.tlog import Tlog, TlogWriter
    log = Tlog.open("flight.tlog")                  # walk + header index, no decoding yet
    gpi = log.select("GLOBAL_POSITION_INT")         # CRC-checked, numpy arrays per field
    gpi.time_us, gpi["lat"], gpi["relative_alt"]
    log.stats()                                     # counts, bad CRCs, garbage, v1/v2, ...
    for time_us, msg in log.messages(["STATUSTEXT"]):   # pymavlink objects for the rest
        ...
    scan = scan_tlog("huge.tlog", {"GLOBAL_POSITION_INT": ("lat", "lon")})   # any size:
    scan.stats, scan.select("GLOBAL_POSITION_INT")      # one pass, one chunk held at a time
    with TlogWriter("new.tlog") as out:             # exclusive create, one write per record
        out.write(packet_bytes, outgoing=True)

`replay.replay` re-emits packets on their original timing; `refly.recorded_plan` turns a
recorded setpoint stream back into a Plan; `synthetic` packs test flights with pymavlink.
"""

from mavplan.tlog.dialect import Dialect, load_dialect
from mavplan.tlog.reader import MessageArrays, ScanStats, Tlog
from mavplan.tlog.stream import Keep, TlogScan, scan_tlog
from mavplan.tlog.writer import LINK_OUTGOING, TlogWriter

__all__ = ["Dialect", "Keep", "LINK_OUTGOING", "MessageArrays", "ScanStats", "Tlog", "TlogScan",
           "TlogWriter", "load_dialect", "scan_tlog"]

