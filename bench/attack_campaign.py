"""Adversarial campaign against the `mavplan` command line: one table of attack classes.

    PYTHONPATH=src:. python bench/attack_campaign.py [--quick]

Classes: absurd magnitudes and NaN spellings in every numeric option, hostile mission files
(YAML alias bombs, duplicate keys, 10^6 waypoints, /dev/zero, a FIFO, NaN and absurd values,
coerced .plan integers, out-of-range WPL fields, bad fences and corridors), resource bombs
(garbage tlogs, densify and export work, replay gaps), output aliasing (an output that is an
input, another output, a device, a FIFO, a symlink to a device, an unwritable folder) and
hostile peers (vehicles that keep a transfer busy for ever, a signed ARM replayed after a
simulator restart). An attack passes when the command ends within its bound with the
expected exit status, prints at most one error line and no traceback, and (for refusals)
leaves the folder as it was. Prints, per class: attacks tried, passed, and the slowest.
"""

from __future__ import annotations

import argparse
import io
import os
import random
import sys
import tempfile
import time
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "src"), str(ROOT), str(ROOT / "tests" / "link")]

from mavplan.cli.main import main  # noqa: E402

MISSION = ROOT / "missions" / "paper_three_sections.yaml"
NAN_SPELLINGS = ["nan", "NaN", "NAN", "-nan", "+nan", "inf", "-inf", "+inf", "Infinity",
                 "-Infinity", "infinity"]
MAGNITUDES = ["1e308", "-1e308", "1e400", "9" * 400, "-" + "9" * 400, "1e-300", "4294967296",
              "-2147483649", "18446744073709551616", "1_000", "0x10"]


@dataclass
class Tally:
    tried: int = 0
    passed: int = 0
    slowest_s: float = 0.0
    failures: list[str] = field(default_factory=list)


def run_cli(argv: list[str]) -> tuple[int, str, str, float]:
    out, err = io.StringIO(), io.StringIO()
    start = time.monotonic()
    with redirect_stdout(out), redirect_stderr(err):
        try:
            status = main([str(a) for a in argv])
        except SystemExit as exit_:
            status = int(exit_.code or 0)
        except BaseException as error:  # noqa: BLE001 (an escape is a failed attack)
            status = -1
            err.write(f"Traceback (escaped: {type(error).__name__}: {error})\n")
    return status, out.getvalue(), err.getvalue(), time.monotonic() - start


def listing(folder: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.lstat().st_size, p.lstat().st_mtime_ns) for p in folder.iterdir()}


class Campaign:
    def __init__(self, work: Path) -> None:
        self.work = work
        self.tallies: dict[str, Tally] = {}

    def attack(self, klass: str, name: str, argv: list[str], *, expect: tuple[int, ...] = (2,),
               bound_s: float = 30.0, unchanged: Path | None = None,
               check: Callable[[], bool] | None = None) -> None:
        tally = self.tallies.setdefault(klass, Tally())
        tally.tried += 1
        before = listing(unchanged) if unchanged is not None else None
        status, _out, err, took = run_cli(argv)
        lines = err.strip().splitlines()
        errors = [line for line in lines if ": error: " in line or "Traceback" in line]
        ok = (status in expect and took <= bound_s and "Traceback" not in err
              and len(errors) <= 1 and (status == 0 or len(errors) == 1)
              and (before is None or listing(unchanged) == before)
              and (check is None or check()))
        tally.slowest_s = max(tally.slowest_s, took)
        if ok:
            tally.passed += 1
        else:
            tally.failures.append(f"{name}: exit {status} in {took:.1f} s: "
                                  f"{(lines or [''])[-1][:160]}")

    def record(self, klass: str, name: str, ok: bool, took: float, detail: str = "") -> None:
        tally = self.tallies.setdefault(klass, Tally())
        tally.tried += 1
        tally.slowest_s = max(tally.slowest_s, took)
        if ok:
            tally.passed += 1
        else:
            tally.failures.append(f"{name}: {detail}")


# ------------------------------------------------------------------------------- attacks
def numeric_options(missing: str) -> list[list[str]]:
    """Argv prefixes and their numeric options; each input fails right after parsing."""
    link = ["--sysid", "--compid", "--target-system", "--timeout"]
    table = [(["export", missing, "--csv", missing + ".csv"], ["--rate"]),
             (["upload", missing, "--densify"], ["--tolerance", *link]),
             (["download", missing + "/o.plan"], link),
             (["clear", "--connect", "bogus://absent"], link),
             (["fly", missing], ["--link-timeout", "--connect-timeout", "--replan-threshold"]),
             (["replay", missing, "--to", "udpout://127.0.0.1:9"], ["--speed", "--sysid",
                                                                   "--max-gap"]),
             (["demo", "--mission", missing, "--out", missing + ".d"], ["--speed", "--gusts",
                                                                        "--wind"]),
             (["sitl", "--signing-key", missing], ["--speed", "--gusts", "--seed", "--sysid",
                                                   "--wind", "--home"])]
    return [prefix + [option] for prefix, options in table for option in options]


def value_for(option: str, text: str) -> str:
    return f"{text},0" if option == "--wind" else (f"{text},8,400" if option == "--home" else text)


def numbers(c: Campaign, quick: bool) -> None:
    folder = c.work / "numbers"
    folder.mkdir()
    missing = str(folder / "absent")
    for klass, texts in (("absurd magnitudes", MAGNITUDES), ("NaN spellings", NAN_SPELLINGS)):
        for argv in numeric_options(missing):
            for text in (texts[::3] if quick else texts):
                option = argv[-1]
                c.attack(klass, f"{' '.join(argv[:1])} {option}={text}",
                         argv[:-1] + [f"{option}={value_for(option, text)}"], unchanged=folder)


def bombs(c: Campaign, quick: bool) -> None:
    from mavplan.tlog.synthetic import flight_packets
    from mavplan.tlog.writer import tlog_bytes

    folder = c.work / "bombs"
    folder.mkdir()
    size = 1_000_000 if quick else 5_000_000
    for name, data in (("0xFD", b"\xfd" * size), ("0xFE", b"\xfe" * size),
                       ("alternating", b"\xfd\xfe" * (size // 2)),
                       ("random", random.Random(1).randbytes(size))):
        path = folder / f"{name}.tlog"
        path.write_bytes(data)
        c.attack("resource bombs", f"report {size // 10**6} MB of {name}",
                 ["report", path, "-o", folder / f"{name}_report", "--no-plots"], expect=(0,),
                 bound_s=60.0)
    c.attack("resource bombs", "upload --densify --tolerance 1e-9",
             ["upload", MISSION, "--densify", "--tolerance", "1e-9"], bound_s=5.0)
    c.attack("resource bombs", "upload --densify --tolerance 0.01 (work cap)",
             ["upload", MISSION, "--densify", "--tolerance", "0.01", "--timeout", "0.2"],
             expect=(1, 2), bound_s=60.0)
    packets = flight_packets(20.0)
    stamps = [t for t, _ in packets]
    future = list(stamps)
    future[len(future) // 2] += 31 * 365 * 86_400 * 10**6
    shuffled = list(stamps)
    random.Random(2).shuffle(shuffled)
    for name, times in (("a record 31 years ahead", future), ("shuffled timestamps", shuffled)):
        path = folder / f"{name.replace(' ', '_')}.tlog"
        path.write_bytes(tlog_bytes(zip(times, (p for _, p in packets))))
        c.attack("resource bombs", f"replay {name}",
                 ["replay", path, "--to", "udpout://127.0.0.1:9", "--speed", "50", "--quiet"],
                 expect=(0,), bound_s=30.0)


YAML_HEAD = "home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\nframe: local\n"
WAYPOINTS = "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 10}\n  - {north_m: 40, east_m: 0, alt_m: 10}\n"
WPL_HOME = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t{lat}\t{lon}\t488\t1\n"
WPL_ITEM = "{seq}\t0\t3\t{cmd}\t0\t0\t0\t0\t{lat}\t8.545594\t{alt}\t{auto}\n"


def _plan_json(command: str = "16", radius: str = "50", frame: str = "3") -> str:
    item = (f'{{"type": "SimpleItem", "command": {command}, "frame": {frame}, '
            '"autoContinue": true, "doJumpId": 1, '
            '"params": [0, 0, 0, null, 47.3980, 8.5456, 15]}')
    return ('{"fileType": "Plan", "version": 1, "groundStation": "QGroundControl", '
            '"mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, '
            '"hoverSpeed": 5, "plannedHomePosition": [47.397742, 8.545594, 488], '
            f'"items": [{item}]}}, '
            '"geoFence": {"version": 2, "polygons": [], "circles": [{"version": 1, '
            f'"inclusion": false, "circle": {{"center": [47.3990, 8.5470], "radius": {radius}}}}}]}}, '
            '"rallyPoints": {"version": 2, "points": []}}')


def files(c: Campaign, quick: bool) -> None:
    """Hostile mission files: resource bombs, NaN and absurd values in fields, coercion, bad
    fences and corridors. Each must be refused in one line with exit 2 and nothing written."""
    folder = c.work / "files"
    folder.mkdir()
    out = folder / "out.json"
    laughs = "a0: &a0 [x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"a{k}: &a{k} [*a{k - 1}, *a{k - 1}, *a{k - 1}, *a{k - 1}, *a{k - 1}, *a{k - 1}, "
        f"*a{k - 1}, *a{k - 1}, *a{k - 1}]\n" for k in range(1, 10))
    many = 10**5 if quick else 10**6
    cases: list[tuple[str, str, str]] = [
        ("YAML alias bomb in a list", "bomb.yaml", laughs + YAML_HEAD + WAYPOINTS),
        ("YAML alias in a scalar (name)", "alias.yaml", "x: &n paper\nname: *n\n" + YAML_HEAD
         + WAYPOINTS),
        ("duplicate YAML key", "dup.yaml", YAML_HEAD + "stream_rate_hz: 50\nstream_rate_hz: 1\n"
         + WAYPOINTS),
        (f"{many} YAML waypoints", "many.yaml", YAML_HEAD + "waypoints:\n" + "".join(
            f"  - {{north_m: {20 * k}, east_m: 0, alt_m: 10}}\n" for k in range(many))),
        ("empty file", "empty.yaml", ""),
        ("binary junk", "junk.plan", "\x00\xff" * 1000),
    ]
    for field, value in (("north_m", "9" * 400), ("north_m", "1e308"), ("alt_m", ".nan"),
                         ("alt_m", ".inf"), ("north_m", "1e-300x")):
        cases.append((f"YAML {field}: {value[:12]}", f"f{len(cases)}.yaml",
                      YAML_HEAD + f"waypoints:\n  - {{north_m: 0, east_m: 0, alt_m: 10}}\n"
                      f"  - {{north_m: 40, east_m: 0, alt_m: 10, {field}: {value}}}\n"))
    for key, value in (("stream_rate_hz", "1.0e-300"), ("stream_rate_hz", "1.0e+300"),
                       ("weights", "{c3: 0}"), ("limits", "{horizontal_speed_m_s: 5.0e-324}"),
                       ("home", "{lat_deg: 47.39, lon_deg: 8.54, alt_m: 1.0e+308}"),
                       ("corridor_m", "0"), ("corridor_m", ".nan"),
                       ("fence", "{circles: [{center: [47.397742, 8.545594], radius_m: 5, "
                                 "inclusion: false}]}"),
                       ("fence", "{circles: [{center: [47.3990, 8.5470], radius_m: -1, "
                                 "inclusion: false}]}"),
                       ("fence", "{polygons: [{points: [[47.39, 8.54], [47.40, 8.55], "
                                 "[47.39, 8.55], [47.40, 8.54]], inclusion: true}]}")):
        text = YAML_HEAD + WAYPOINTS + f"{key}: {value}\n"
        if key == "home":
            text = text.replace(YAML_HEAD, f"home: {value}\nframe: local\n")
        cases.append((f"YAML {key}: {value[:30]}", f"k{len(cases)}.yaml", text))
    for name, command, radius, frame in (("command true", "true", "50", "3"),
                                         ("command 16.5", "16.5", "50", "3"),
                                         ("command \"16\"", '"16"', "50", "3"),
                                         ("command 1e30", "1e30", "50", "3"),
                                         ("command 70000", "70000", "50", "3"),
                                         ("frame -1", "16", "50", "-1"),
                                         ("fence radius 0", "16", "0", "3"),
                                         ("fence radius 1e308", "16", "1e308", "3")):
        cases.append((f".plan {name}", f"p{len(cases)}.plan", _plan_json(command, radius, frame)))
    for name, lat, cmd, alt, auto in (("home NaN", "nan", 16, 20, 1), ("autocontinue 2", "47.398",
                                      16, 20, 2), ("command 70000", "47.398", 70000, 20, 1),
                                      ("altitude 1e308", "47.398", 16, "1e308", 1)):
        home = WPL_HOME.format(lat="nan" if lat == "nan" else 47.397742, lon=8.545594)
        cases.append((f"WPL {name}", f"w{len(cases)}.waypoints",
                      home + WPL_ITEM.format(seq=1, cmd=cmd, lat=47.398 if lat == "nan" else lat,
                                             alt=alt, auto=auto)))
    for name, filename, text in cases:
        path = folder / filename
        path.write_text(text, encoding="utf-8", errors="surrogateescape") if "\x00" not in text \
            else path.write_bytes(text.encode("latin-1"))
        c.attack("hostile files", name, ["compile", path, "-o", out], unchanged=folder,
                 bound_s=30.0)
    for name, source in (("/dev/zero", "/dev/zero"), ("a folder", str(folder))):
        c.attack("hostile files", f"compile {name}", ["compile", source, "-o", out],
                 unchanged=folder)
    fifo = folder / "mission.fifo"
    os.mkfifo(fifo)
    c.attack("hostile files", "compile a FIFO", ["compile", fifo, "-o", out], unchanged=folder,
             bound_s=10.0)


def aliasing(c: Campaign, quick: bool) -> None:
    folder = c.work / "alias"
    folder.mkdir()
    mission = folder / "m.yaml"
    mission.write_bytes(MISSION.read_bytes())
    plan = folder / "p.json"
    assert run_cli(["compile", mission, "-o", plan, "-q"])[0] == 0
    tlog = folder / "f.tlog"
    from mavplan.tlog.synthetic import flight_packets
    from mavplan.tlog.writer import tlog_bytes
    tlog.write_bytes(tlog_bytes(flight_packets(2.0)))
    os.mkfifo(folder / "fifo")
    os.symlink("/dev/null", folder / "null-link")
    os.link(plan, folder / "hard-link.png")
    os.symlink(plan, folder / "plan-link.csv")
    (folder / "dir").mkdir()
    attacks = [
        ("compile -o ok --plot /proc/x.png", ["compile", mission, "-o", folder / "ok.json",
                                              "--plot", "/proc/x.png"]),
        ("compile -o X --plot X", ["compile", mission, "-o", folder / "x", "--plot",
                                   folder / "x"]),
        ("compile -o MISSION", ["compile", mission, "-o", mission]),
        ("compile -o /dev/null", ["compile", mission, "-o", "/dev/null"]),
        ("compile -o FIFO", ["compile", mission, "-o", folder / "fifo"]),
        ("compile -o link-to-device", ["compile", mission, "-o", folder / "null-link"]),
        ("compile --plot hard link of -o", ["compile", mission, "-o", plan, "--plot",
                                            folder / "hard-link.png"]),
        ("compile -o DIR", ["compile", mission, "-o", folder / "dir"]),
        ("compile -o missing/folder", ["compile", mission, "-o", folder / "no" / "p.json"]),
        ("export PLAN --csv PLAN", ["export", plan, "--csv", plan]),
        ("export --csv symlink to PLAN", ["export", plan, "--csv", folder / "plan-link.csv"]),
        ("export --csv /dev/full", ["export", plan, "--csv", "/dev/full"]),
        ("report -o its tlog's folder file", ["report", tlog, "-o", folder / "f.tlog",
                                              "--no-plots"]),
        ("fly --tlog FIFO", ["fly", plan, "--tlog", folder / "fifo"]),
        ("fly --tlog PLAN", ["fly", plan, "--tlog", plan]),
        ("replay --setpoints --record TLOG", ["replay", tlog, "--to", "udpout://127.0.0.1:9",
                                              "--setpoints", "--record", tlog]),
        ("download to /dev/null.plan", ["download", "/dev/null/x.plan", "--timeout", "0.1"]),
        ("download to DIR.plan", ["download", folder / "dir", "--timeout", "0.1"]),
    ]
    for name, argv in attacks:
        c.attack("output aliasing", name, argv, unchanged=folder)


def peers(c: Campaign, quick: bool) -> None:
    from link_scripted_vehicle import PX4, ScriptedVehicle

    from mavplan.link._mavlink import mavlink

    class AskZero(ScriptedVehicle):
        def _on_mission_count(self, m):  # noqa: ANN001
            self._request(0, m.mission_type)

        def _on_mission_item_int(self, m):  # noqa: ANN001
            self._request(0, m.mission_type)

    class StaleAcks(ScriptedVehicle):
        flooding = None

        def _on_mission_count(self, m):  # noqa: ANN001
            self.flooding = m.mission_type

        def _upload_tick(self, now):  # noqa: ANN001
            if self.flooding is not None:
                self._mission_ack(mavlink.MAV_MISSION_ACCEPTED, self.flooding)

    class WrongItem(ScriptedVehicle):
        asked = False

        def _on_mission_request_int(self, m):  # noqa: ANN001
            self.asked = True

        def _upload_tick(self, now):  # noqa: ANN001
            if self.asked:
                self._send(self.conn.mav.mission_item_int_encode(
                    255, 190, 0, 6, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 10.0, 0))

    folder = c.work / "peers"
    folder.mkdir()
    for name, factory, argv in (
            ("upload to a vehicle asking for item 0 for ever", AskZero,
             ["upload", MISSION, "--type", "mission", "--no-verify"]),
            ("upload to a vehicle flooding stale ACKs", StaleAcks,
             ["upload", MISSION, "--type", "mission", "--no-verify"]),
            ("download from a vehicle sending the wrong item for ever", WrongItem,
             ["download", folder / "out.waypoints"])):
        vehicle = factory(PX4)
        if isinstance(vehicle, WrongItem):
            vehicle.missions[0] = [None] * 20
        with vehicle:
            c.attack("hostile peers", name, argv + ["--connect", vehicle.url, "--timeout", "5"],
                     expect=(1,), bound_s=60.0, unchanged=folder)
    signed_replay(c, folder)


def signed_replay(c: Campaign, folder: Path) -> None:
    from tests.reliability.test_security_signing import (KEY, _arm_and_capture, vehicle,
                                                         vehicle_state, wait_sim_s)

    from mavplan.link.session import Session
    start = time.monotonic()
    state = folder / "key.state"
    with vehicle(signing_state_path=state) as sitl:
        port = sitl.ports[0]
        gcs = Session(f"udpout://127.0.0.1:{port}", signing_key=KEY)
        gcs.open()
        gcs.wait_vehicle(timeout_s=5.0)
        arm = _arm_and_capture(sitl, gcs)
        gcs.close()
    with vehicle(port=port, signing_state_path=state) as rebooted:
        wait_sim_s(rebooted, 0.6)
        import socket
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for _ in range(3):
            sock.sendto(arm, ("127.0.0.1", port))
        sock.close()
        wait_sim_s(rebooted, 0.5)
        armed = vehicle_state(rebooted)[0]
    c.record("hostile peers", "signed ARM replayed after a restart", not armed,
             time.monotonic() - start, "the restarted vehicle armed")


def main_(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer values, 1 MB bombs")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mavplan-attacks-") as tmp:
        work = Path(tmp)
        cwd = os.getcwd()
        os.chdir(work)   # default outputs (reports, tlogs) land in the scratch folder
        try:
            campaign = Campaign(work)
            for stage in (numbers, files, bombs, aliasing, peers):
                stage(campaign, args.quick)
        finally:
            os.chdir(cwd)
    print(f"{'attack class':<20} {'tried':>6} {'passed':>7} {'slowest':>9}")
    for klass, tally in campaign.tallies.items():
        print(f"{klass:<20} {tally.tried:>6} {tally.passed:>7} {tally.slowest_s:>8.2f}s")
    failures = [f for t in campaign.tallies.values() for f in t.failures]
    for failure in failures:
        print(f"  FAILED {failure}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main_())
