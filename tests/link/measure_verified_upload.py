"""A 202-item mission upload plus verification through 30 % loss each way: the adaptive
per-item timeout beside the devguide's fixed timeouts, measured in the same run.

Run (from the repository root):
    PYTHONPATH=src:. python tests/link/measure_verified_upload.py [--seeds 0 1 2 3 4]
Per seed and mode it prints the wall time of upload + verify, the measured round trip and
the per-item timeout the client chose, the waits that ran out, and whether the vehicle's
stored mission equals what was sent (the vehicle holds a 12-item mission before; a
failed upload must leave it whole).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from link_mission_samples import survey  # noqa: E402
from link_scripted_vehicle import PX4, ScriptedVehicle  # noqa: E402
from lossy_relay import Impairment, LossyRelay  # noqa: E402

from mavplan.errors import LinkError  # noqa: E402
from mavplan.link.mission_client import MissionClient  # noqa: E402
from mavplan.link.mission_wire import WireItem, decode_item  # noqa: E402
from mavplan.link.session import Session  # noqa: E402

ITEMS = 202
LOSSY = Impairment(loss=0.3, duplicate=0.1, reorder=0.1, latency_s=0.002, jitter_s=0.004)


def measure(seed: int, adaptive: bool) -> tuple[float, str, bool]:
    """(wall seconds, what the timer did or the error, stored == sent and verified)."""
    items = survey(ITEMS)
    old = survey(12)
    with ScriptedVehicle(PX4) as vehicle, \
            LossyRelay(("127.0.0.1", vehicle.port), up=LOSSY, down=LOSSY, seed=seed) as relay, \
            Session(f"udpout://127.0.0.1:{relay.front_port}") as session:
        session.wait_vehicle(timeout_s=10.0)
        vehicle.missions[0] = [encode_wire(vehicle, item) for item in old]
        client = MissionClient(session, adaptive=adaptive)
        started = time.monotonic()
        try:
            result = client.upload(items)
        except LinkError as error:
            elapsed_s = time.monotonic() - started
            stored = [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]
            kept = ("old mission kept" if stored == [WireItem.of(i) for i in old] else
                    "new mission stored" if stored == [WireItem.of(i) for i in items] else
                    "PARTIAL MISSION")
            return elapsed_s, f"failed, {kept}: {error}", False
        elapsed_s = time.monotonic() - started
        stored = [WireItem.of(decode_item(m)) for m in vehicle.missions[0]]
    whole = result.verified and stored == [WireItem.of(item) for item in items]
    timer = result.timer
    note = ("fixed 0.250 s per item" if timer is None else
            f"rtt {1e3 * (timer.round_trip_s or 0):.1f} ms, timeout {1e3 * timer.timeout_s:.0f} ms, "
            f"{timer.samples} samples, {timer.timeouts} timeouts")
    return elapsed_s, note, whole


def encode_wire(vehicle: ScriptedVehicle, item: object) -> object:
    """`item` as the MISSION_ITEM_INT the vehicle would have stored."""
    from mavplan.link.mission_wire import encode_item
    return encode_item(vehicle.conn.mav, item, 1, 1)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args(argv)
    times: dict[bool, list[float]] = {True: [], False: []}
    ok = True   # every run either verified or failed with the old mission kept
    for seed in args.seeds:
        for adaptive in (False, True):
            elapsed_s, note, whole = measure(seed, adaptive)
            if whole:
                times[adaptive].append(elapsed_s)
            ok &= whole or "old mission kept" in note
            print(f"seed {seed} {'adaptive' if adaptive else 'fixed   '}: upload+verify "
                  f"{elapsed_s:6.1f} s  {'verified, stored == sent' if whole else ''}  "
                  f"({note})", flush=True)
    for adaptive in (False, True):
        figures = times[adaptive]
        name = "adaptive" if adaptive else "fixed   "
        if not figures:
            print(f"{name}: no run verified")
            continue
        print(f"{name}: verified in {len(figures)} of {len(args.seeds)} runs, median "
              f"{statistics.median(figures):.1f} s, range {min(figures):.1f}-{max(figures):.1f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
