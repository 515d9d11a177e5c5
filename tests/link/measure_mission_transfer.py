"""Mission transfer times over the lossy relay with the devguide's default timeouts.

Run: /work/venv/bin/python tests/link/measure_mission_transfer.py
Prints upload and download times of a 50-item mission through 30 % loss each way (plus
10 % duplicates and 10 % reordering) for three relay seeds, beside a loss-free baseline
measured in the same run.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from lossy_relay import Impairment, LossyRelay  # noqa: E402
from link_mission_samples import survey  # noqa: E402
from link_scripted_vehicle import PX4, ScriptedVehicle  # noqa: E402

from mavplan.link.mission_client import MissionClient  # noqa: E402
from mavplan.link.session import Session  # noqa: E402


def measure(seed: int | None) -> tuple[float, float, str]:
    lossy = Impairment(loss=0.3, duplicate=0.1, reorder=0.1, latency_s=0.002, jitter_s=0.004)
    with ScriptedVehicle(PX4) as vehicle:
        relay = None
        if seed is not None:
            relay = LossyRelay(("127.0.0.1", vehicle.port), up=lossy, down=lossy, seed=seed)
            relay.__enter__()
        try:
            url = f"udpout://127.0.0.1:{relay.front_port}" if relay else vehicle.url
            with Session(url) as session:
                session.wait_vehicle(timeout_s=5.0)
                client = MissionClient(session)
                start = time.monotonic()
                client.upload(survey(50), verify=False)
                upload_s = time.monotonic() - start
                start = time.monotonic()
                assert len(client.download().items) == 50
                download_s = time.monotonic() - start
            note = (f"dropped up/down {relay.stats['up'].dropped}/{relay.stats['down'].dropped}"
                    if relay else "")
            return upload_s, download_s, note
        finally:
            if relay is not None:
                relay.close()


def main() -> None:
    up, down, _ = measure(None)
    print(f"baseline, no loss:        upload {up:6.3f} s  download {down:6.3f} s")
    for seed in range(3):
        up, down, note = measure(seed)
        print(f"30 % loss each way, seed {seed}: upload {up:6.3f} s  download {down:6.3f} s  "
              f"({note})")


if __name__ == "__main__":
    main()
