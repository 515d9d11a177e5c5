"""Fuzzing the command line with mutated real files: `mavplan compile` (missions from
../shared/testdata and missions/), `export` (plan files), `upload` (up to the point it
would need a vehicle) and `report` (slices of real tlogs).

Properties, for every input: no traceback (only MavplanError reaches the user), bounded
time and memory (`run_cli`: 10 s, and the cap of `fuzz_bounds`); a refusal
is exit status 2 with exactly one stderr line that names the offending file, and the
output folder is left exactly as it was; a success writes what it says and it reads back.
"""

from __future__ import annotations

import io
import json
import math
import socket
import time
import warnings
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from fuzz_bounds import bounded_memory, limit_address_space
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from mavplan.cli.main import main
from mavplan.tlog import Tlog
from mavplan.compiler import compile_mission
from mavplan.mission import load_mission
from mavplan.plan import load_plan, plan_to_json

SECONDS_PER_EXAMPLE = 10.0   # "no hang": far above the few ms each example takes
FUZZ = dict(deadline=None, derandomize=True, database=None,
            suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow,
                                   HealthCheck.data_too_large])
NASTY_NUMBERS = ["nan", "NaN", "inf", "-inf", "1e400", "-1e400", "1e308", "0", "-0", "-1",
                 "99999999999999999999999", "4294967296", "65535", "-2147483649", "0.0000001",
                 "1e-320", "", "x", "null", "[]", "{}", "true", "\"\""]
NASTY_JSON = [None, True, False, 0, -1, 1e308, -1e308, 2**64, -(2**63) - 1, 1e-320, "", "nan",
              "Infinity", [], {}, [[]], [None] * 3, {"a": 1}, "x" * 300, 0.5, 65536]


# ------------------------------------------------------------------------- running
_LIBRARY_NOISE = (DeprecationWarning, PendingDeprecationWarning, ImportWarning)


def run_cli(argv: list[str], seconds: float = SECONDS_PER_EXAMPLE) -> tuple[int, str, str]:
    """`mavplan ARGV` in-process: (exit status, stdout, stderr). Anything but a clean exit
    (an exception escaping main) fails the test with its traceback, and so does any warning
    (e.g. numpy's RuntimeWarning) the command raised: every one is recorded, not only the
    first of each place, which is all a user would see. The command must finish within
    `seconds` and peak below `fuzz_bounds.MEMORY_CAP_BYTES`."""
    out, err = io.StringIO(), io.StringIO()
    started = time.monotonic()
    with redirect_stdout(out), redirect_stderr(err), warnings.catch_warnings(record=True) as seen, \
            bounded_memory(f"mavplan {argv}"):
        warnings.simplefilter("always")
        try:
            status = main(argv)
        except SystemExit as exit_:   # argparse
            status = int(exit_.code or 0)
    assert time.monotonic() - started < seconds, f"mavplan {argv} took too long"
    leaked = [f"{w.category.__name__}: {w.message}" for w in seen
              if not issubclass(w.category, _LIBRARY_NOISE)]
    assert not leaked, f"mavplan {argv} warned: {leaked[:3]}"
    return status, out.getvalue(), err.getvalue()


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p.relative_to(folder)): (p.stat().st_size, p.stat().st_mtime_ns)
            for p in folder.rglob("*")} if folder.exists() else {}


def assert_refusal(status: int, err: str, named: Path | str, out_dir: Path,
                   before: dict[str, tuple[int, int]]) -> None:
    lines = err.strip().splitlines()
    assert status == 2, err
    assert len(lines) == 1 and lines[0].startswith("mavplan: error: "), err
    assert str(named) in lines[0], f"refusal does not name {named}: {lines[0]}"
    assert snapshot(out_dir) == before, "a refused command wrote something"


def fresh_dirs(root: Path) -> tuple[Path, Path]:
    """A new (input folder, output folder) pair under `root` for one example."""
    k = len(list(root.iterdir()))
    src, out = root / f"in{k}", root / f"out{k}"
    src.mkdir()
    out.mkdir()
    return src, out


# ------------------------------------------------------------------------ mutations
def _mutate_bytes(data: bytes, draw) -> bytes:
    buf = bytearray(data)
    for _ in range(draw(st.integers(1, 4))):
        op = draw(st.sampled_from(["flip", "insert", "delete", "truncate", "dup_line",
                                   "drop_line", "number", "swap_lines"]))
        pos = draw(st.integers(0, max(len(buf) - 1, 0)))
        if op == "flip" and buf:
            buf[pos] ^= draw(st.integers(1, 255))
        elif op == "insert":
            buf[pos:pos] = draw(st.binary(min_size=1, max_size=8) |
                                st.text(max_size=6).map(lambda t: t.encode()))
        elif op == "delete":
            del buf[pos:pos + draw(st.integers(1, 40))]
        elif op == "truncate":
            del buf[pos:]
        else:
            lines = bytes(buf).split(b"\n")
            i = min(pos * len(lines) // max(len(buf), 1), len(lines) - 1)
            if op == "dup_line":
                lines.insert(i, lines[i])
            elif op == "drop_line":
                del lines[i]
            elif op == "swap_lines":
                j = draw(st.integers(0, len(lines) - 1))
                lines[i], lines[j] = lines[j], lines[i]
            else:   # replace the n-th number on the line by a nasty token
                words = lines[i].replace(b"\t", b" \t").split(b" ")
                numeric = [w for w, text in enumerate(words)
                           if text.strip(b"\t,[]{}:") and text.strip(b"\t,[]{}:-+.eE0123456789") == b""]
                if numeric:
                    w = draw(st.sampled_from(numeric))
                    words[w] = draw(st.sampled_from(NASTY_NUMBERS)).encode()
                    lines[i] = b" ".join(words).replace(b" \t", b"\t")
            buf = bytearray(b"\n".join(lines))
    return bytes(buf)


def _paths(tree, prefix=()):
    yield prefix
    if isinstance(tree, dict):
        for key, value in tree.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(tree, list):
        for index, value in enumerate(tree[:6]):
            yield from _paths(value, prefix + (index,))


def _mutate_tree(tree, draw):
    """Replace, delete or duplicate one node of a parsed JSON/YAML document."""
    tree = json.loads(json.dumps(tree, allow_nan=True))
    paths = [p for p in _paths(tree) if p]
    if not paths:
        return draw(st.sampled_from(NASTY_JSON))
    path = draw(st.sampled_from(paths))
    parent = tree
    for key in path[:-1]:
        parent = parent[key]
    op = draw(st.sampled_from(["replace", "replace", "delete", "duplicate"]))
    if op == "replace":
        parent[path[-1]] = draw(st.sampled_from(NASTY_JSON))
    elif op == "delete":
        del parent[path[-1]]
    elif isinstance(parent, list):
        parent.insert(path[-1], parent[path[-1]])
    else:
        parent[path[-1]] = [parent[path[-1]]] * 2
    return tree


def mutated_mission(draw, source: Path) -> bytes:
    data = source.read_bytes()
    if draw(st.booleans()):
        return _mutate_bytes(data, draw)
    if source.suffix == ".plan":
        return json.dumps(_mutate_tree(json.loads(data), draw)).encode()
    if source.suffix in (".yaml", ".yml"):
        import yaml
        return json.dumps(_mutate_tree(yaml.safe_load(data), draw)).encode()  # JSON is YAML
    return _mutate_bytes(data, draw)


@pytest.fixture(scope="module")
def real_missions(testdata: Path, missions_dir: Path) -> list[Path]:
    files = sorted(p for p in (testdata / "missions").rglob("*") if p.is_file())
    return files + sorted(missions_dir.iterdir())


class Quiet(list):
    """A list whose repr stays short in hypothesis' failure reports (files' contents)."""

    def __repr__(self) -> str:
        return f"<{len(self)} items>"


@pytest.fixture(scope="module")
def real_plans(missions_dir: Path) -> list[str]:
    return Quiet(plan_to_json(compile_mission(load_mission(p))) for p in sorted(missions_dir.iterdir()))


# ---------------------------------------------------------------------------- compile
@settings(max_examples=250, **FUZZ)
@given(data=st.data())
def test_fuzz_compile_mutated_real_missions(real_missions: list[Path], tmp_path: Path,
                                            data: st.DataObject) -> None:
    source = data.draw(st.sampled_from(real_missions))
    src, out = fresh_dirs(tmp_path)
    mission = src / source.name
    mission.write_bytes(mutated_mission(data.draw, source))
    plan = out / "plan.json"
    before = snapshot(out)
    status, stdout, err = run_cli(["compile", str(mission), "-o", str(plan), "-q"])
    if status == 0:
        assert err == "" and stdout == ""
        assert sorted(snapshot(out)) == ["plan.json"]
        reloaded = load_plan(plan)
        assert math.isfinite(reloaded.duration_s) and reloaded.duration_s > 0
    else:
        assert_refusal(status, err, mission, out, before)


# ----------------------------------------------------------------------------- export
@settings(max_examples=150, **FUZZ)
@given(data=st.data())
def test_fuzz_export_mutated_plan_files(real_plans: list[str], tmp_path: Path,
                                        data: st.DataObject) -> None:
    text = real_plans[data.draw(st.integers(0, len(real_plans) - 1), label="plan")]
    how = data.draw(st.sampled_from(["tree", "tree", "truncate", "bytes"]))
    if how == "tree":
        doc = json.loads(text)
        for _ in range(data.draw(st.integers(1, 2))):
            doc = _mutate_tree(doc, data.draw)
        raw = json.dumps(doc).encode()
    elif how == "truncate":
        raw = text.encode()[:data.draw(st.integers(0, len(text) - 1))]
    else:
        raw = _mutate_bytes(text.encode(), data.draw)
    src, out = fresh_dirs(tmp_path)
    plan = src / "p.mavplan.json"
    plan.write_bytes(raw)
    csv = out / "sp.csv"
    before = snapshot(out)
    status, stdout, err = run_cli(["export", str(plan), "--csv", str(csv), "--rate", "5"])
    if status == 0:
        assert sorted(snapshot(out)) == ["sp.csv"] and err == ""
        rows = csv.read_text().splitlines()
        assert rows[0] == "t,x,y,z,vx,vy,vz,ax,ay,az,yaw" and len(rows) >= 2
        table = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
        assert np.all(np.isfinite(table)), "a plan file that loads gave non-finite setpoints"
        assert np.all(np.abs(table[:, 1:4]) < 1e6), "setpoints far beyond any mission"

    else:
        assert_refusal(status, err, plan, out, before)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


# ----------------------------------------------------------------------------- upload
@settings(max_examples=30, **FUZZ)
@given(data=st.data())
def test_fuzz_upload_reads_files_before_any_vehicle(real_missions: list[Path], real_plans: list[str],
                                                    tmp_path: Path, data: st.DataObject) -> None:
    src, out = fresh_dirs(tmp_path)
    if data.draw(st.booleans()):
        source = data.draw(st.sampled_from(real_missions))
        file = src / source.name
        file.write_bytes(mutated_mission(data.draw, source))
    else:
        file = src / "p.mavplan.json"
        text = real_plans[data.draw(st.integers(0, len(real_plans) - 1), label="plan")]
        file.write_text(json.dumps(_mutate_tree(json.loads(text), data.draw)))
    before = snapshot(src)
    status, stdout, err = run_cli(["upload", str(file), "--connect",
                                   f"udpin://127.0.0.1:{_free_udp_port()}", "--timeout", "0.05"])
    if status == 2:
        assert_refusal(status, err, file, src, {k: v for k, v in before.items()})
    else:   # the file was fine: nobody answered, or there was nothing to send
        lines = err.strip().splitlines()
        assert (status, len(lines)) in ((1, 1), (0, 1)), err
        assert "no vehicle heartbeat" in err or "nothing to upload" in err
        assert snapshot(src) == before


def test_fuzz_cli_help_and_argument_errors_are_clean(tmp_path: Path) -> None:
    for argv in (["upload", "--help"], ["compile", "--help"], ["report", "--help"]):
        status, stdout, err = run_cli(argv)
        assert status == 0 and "usage: mavplan" in stdout and err == ""
    for argv in (["compile"], ["export", "x.json"], ["upload", "m.yaml", "--sysid", "0"],
                 ["export", "x", "--csv", "y", "--rate", "fast"]):
        status, stdout, err = run_cli(argv)
        assert status == 2 and "Traceback" not in err and ": error: " in err.strip().splitlines()[-1]
    mission = tmp_path / "m.yaml"
    mission.write_text("home: {lat_deg: 47, lon_deg: 8, alt_m: 400}\nwaypoints: []\n")
    for argv, named in ((["compile", str(mission), "-o", str(tmp_path / "no" / "p.json")], "no"),
                        (["compile", str(mission), "-o", str(tmp_path)], str(tmp_path)),
                        (["compile", str(tmp_path / "absent.yaml"), "-o", str(tmp_path / "p.json")],
                         "absent.yaml"),
                        (["export", str(tmp_path), "--csv", str(tmp_path / "x.csv")], str(tmp_path)),
                        (["report", str(tmp_path / "absent.tlog"), "-o", str(tmp_path / "r")],
                         "absent.tlog")):
        before = snapshot(tmp_path)
        status, stdout, err = run_cli(argv)
        assert_refusal(status, err, named, tmp_path, before)


# ----------------------------------------------------------------------------- report
@pytest.fixture(scope="module")
def real_tlogs(testdata: Path) -> list[bytes]:
    return Quiet(p.read_bytes() for p in sorted((testdata / "tlogs").glob("*.tlog")))


@settings(max_examples=60, **FUZZ)
@given(data=st.data())
def test_fuzz_report_on_damaged_real_tlogs(real_tlogs: list[bytes], real_plans: list[str],
                                           tmp_path: Path, data: st.DataObject) -> None:
    log = real_tlogs[data.draw(st.integers(0, len(real_tlogs) - 1), label="tlog")]
    start = data.draw(st.integers(0, len(log) - 1))   # usually mid-record
    piece = log[start:start + data.draw(st.integers(0, 60_000))]
    if piece and data.draw(st.booleans()):
        piece = _mutate_bytes(piece, data.draw)
    src, out = fresh_dirs(tmp_path)
    tlog = src / "flight.tlog"
    tlog.write_bytes(piece)
    argv = ["report", str(tlog), "-o", str(out / "r"), "--no-plots", "--json"]
    # (a whole plan with a log that has no track: see test_fuzz_tlog's xfail)
    with_plan = data.draw(st.sampled_from(["none", "cut"]))
    bad_plan = with_plan == "cut"
    if with_plan != "none":
        plan = src / "p.mavplan.json"
        text = real_plans[data.draw(st.integers(0, len(real_plans) - 1), label="plan")]
        if bad_plan:
            text = text[:data.draw(st.integers(0, len(text) - 1))]
        plan.write_text(text)
        argv += ["--plan", str(plan)]
    before = snapshot(out)
    status, stdout, err = run_cli(argv)
    if bad_plan:
        assert_refusal(status, err, plan, out, before)
        return
    # A damaged log is skipped over and counted; what is not a tlog (empty, no valid
    # record, valid records under a tenth of the bytes) is refused.
    if Tlog(piece).stats().not_a_tlog() is not None:
        assert_refusal(status, err, tlog, out, before)
        assert "tlog" in err
        return
    assert status == 0, err
    summary = json.loads(stdout)
    assert summary == json.loads((out / "r" / "summary.json").read_text())
    assert summary["link"]["records"] >= summary["link"]["good_packets"] >= 0
    assert (out / "r" / "summary.md").is_file()
    assert (summary["plan"] is not None) == (with_plan == "whole")


# ------------------------------------------------------- inputs the fuzzers once broke on
_BASE_PLAN = {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
              "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2,
                          "plannedHomePosition": [47.397742, 8.545594, 488.0],
                          "items": [{"type": "ComplexItem", "complexItemType": [],
                                     "version": 5}]}}


@pytest.mark.parametrize("kind", [[], {}, ["survey"], 5, None])
def test_fuzz_found_complex_item_type_of_any_json_type(tmp_path: Path, kind) -> None:
    doc = json.loads(json.dumps(_BASE_PLAN))
    doc["mission"]["items"][0]["complexItemType"] = kind
    mission = tmp_path / "m.plan"
    mission.write_text(json.dumps(doc))
    out = tmp_path / "out"
    out.mkdir()
    status, _, err = run_cli(["compile", str(mission), "-o", str(out / "p.json")])
    assert_refusal(status, err, mission, out, {})
    assert "ComplexItem" in err


def _edit(doc: dict, path: tuple, value) -> dict:
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value(node[path[-1]]) if callable(value) else value
    return doc


@pytest.mark.parametrize("path, value, problem", [
    (("trajectory", "coefficients", 0, 0, 0), 1e308, "position not finite"),
    (("trajectory", "coefficients", 0, 1, 2), lambda c: c + 1e-4, "jumps between segments 1 and 2"),
    (("trajectory", "coefficients", 5, 2, 0), lambda c: c + 3.0, "position jumps between segments"),
    (("trajectory", "breakpoints_s", -1), 1e308, "breakpoints_s: must be within [0, 86 400] s"),
    (("trajectory", "breakpoints_s", -1), 86_000.0, "duration"),
    (("trajectory", "breakpoints_s", -1), lambda t: t + 50.0, "does not end"),
    (("waypoints", 1, "time_s"), lambda t: t + 1.0, "misses waypoint"),
    (("waypoints", -1, "hold_s"), -5.0, "waypoints.hold_s: must be within [0, 86 400] s"),
])
def test_fuzz_found_plan_files_whose_trajectory_is_not_their_own(
        real_plans: list[str], tmp_path: Path, path: tuple, value, problem: str) -> None:
    """Found by the export fuzzer: plan files with absurd or inconsistent trajectories used
    to load and export infinite setpoints (or hang sampling a near-endless trajectory)."""
    plan = tmp_path / "p.mavplan.json"
    plan.write_text(json.dumps(_edit(json.loads(real_plans[0]), path, value)))
    out = tmp_path / "out"
    out.mkdir()
    status, _, err = run_cli(["export", str(plan), "--csv", str(out / "x.csv")])
    assert_refusal(status, err, plan, out, {})
    assert problem in err


def test_fuzz_refusals_as_separate_processes(real_missions: list[Path], real_plans: list[str],
                                             tmp_path: Path) -> None:
    """The same refusals from `python -m mavplan` itself: exit 2, one line, no traceback,
    within a 1 GiB address space (`fuzz_bounds.limit_address_space`)."""
    import subprocess
    import sys
    src, out = fresh_dirs(tmp_path)
    cut = src / "cut.mavplan.json"
    cut.write_text(real_plans[0][: len(real_plans[0]) // 2])
    flipped = src / "flipped.waypoints"
    flipped.write_bytes(next(p for p in real_missions if p.suffix == ".waypoints")
                        .read_bytes().replace(b"\t16\t", b"\t1e400\t", 1))
    binary = src / "binary.plan"
    binary.write_bytes(bytes(range(256)) * 4)
    runs = [(["compile", str(flipped), "-o", str(out / "p.json")], flipped),
            (["compile", str(binary), "-o", str(out / "p.json")], binary),
            (["export", str(cut), "--csv", str(out / "x.csv")], cut)]
    for argv, named in runs:
        before = snapshot(out)
        done = subprocess.run([sys.executable, "-m", "mavplan", *argv], capture_output=True,
                              text=True, timeout=60, preexec_fn=limit_address_space)
        assert "Traceback" not in done.stderr
        assert_refusal(done.returncode, done.stderr, named, out, before)
        assert done.stdout == ""


def test_fuzz_found_endless_holds_are_refused_before_anything_is_written(tmp_path: Path) -> None:
    """Found while fuzzing: a hold of 10⁹ s compiled into a plan whose every export sampled
    for ever (5·10¹⁰ rows). Now compile refuses flights over a day, and export refuses more
    than MAX_ROWS setpoints."""
    mission = tmp_path / "m.yaml"
    text = ("home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_m: 488.0}\nframe: local\n"
            "waypoints:\n  - {north_m: 0, east_m: 0, alt_m: 5}\n"
            "  - {north_m: 15, east_m: 0, alt_m: 5, hold_s: HOLD}\n"
            "  - {north_m: 30, east_m: 0, alt_m: 5}\n")
    out = tmp_path / "out"
    out.mkdir()
    mission.write_text(text.replace("HOLD", "1000000000.0"))
    status, _, err = run_cli(["compile", str(mission), "-o", str(out / "p.json")])
    assert_refusal(status, err, mission, out, {})
    assert "hold_s: must be within [0, 86 400] s, got 1e+09" in err   # a hold is at most a day
    mission.write_text(text.replace("HOLD", "50000.0").replace("alt_m: 5}\n", "alt_m: 5, hold_s: 50000.0}\n", 1))
    status, _, err = run_cli(["compile", str(mission), "-o", str(out / "p.json")])
    assert_refusal(status, err, mission, out, {})
    assert "more than a day (86400 s): its holds add up to 100000 s; shorten them" in err
    mission.write_text(text.replace("HOLD", "80000.0"))   # long, but a plan
    assert run_cli(["compile", str(mission), "-o", str(tmp_path / "p.json"), "-q"])[0] == 0
    status, _, err = run_cli(["export", str(tmp_path / "p.json"), "--csv", str(out / "x.csv"),
                              "--rate", "10000"])
    assert_refusal(status, err, tmp_path / "p.json", out, {})
    assert "lower --rate" in err


@pytest.mark.parametrize("command, name, text", [
    ("compile", "deep.plan", "[" * 5000 + "]" * 5000),
    ("compile", "deep.yaml", "home: " + "[" * 1100 + "]" * 1100 + "\n"),
    ("export", "deep.mavplan.json", '{"format": "mavplan.plan", "version": 1, "x": '
     + "[" * 5000 + "]" * 5000 + "}"),
    ("upload", "deep.mavplan.json", '{"format": "mavplan.plan", "version": 1, "x": '
     + "[" * 5000 + "]" * 5000 + "}"),
])
def test_fuzz_found_deeply_nested_files(tmp_path: Path, command: str, name: str, text: str) -> None:
    """Found while fuzzing: nesting beyond Python's recursion limit escaped the readers as a
    RecursionError traceback."""
    file = tmp_path / name
    file.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    argv = {"compile": ["compile", str(file), "-o", str(out / "p.json")],
            "export": ["export", str(file), "--csv", str(out / "x.csv")],
            "upload": ["upload", str(file), "--connect", "udpout://127.0.0.1:9"]}[command]
    status, _, err = run_cli(argv)
    assert_refusal(status, err, file, out, {})
    assert "nested too deeply" in err


# ------------------------------------------------------- every numeric option of every command
# (command argv before the option, option, documented range: low, high, low open, high open,
# whole numbers only). Each command is given an input that fails right after the arguments
# are parsed (a missing file, or for `clear` a bad URL naming "absent"), so a valid number ends in the
# input's refusal and an invalid one in the option's: either way exit 2, one line, nothing
# written, and no valid-looking absurd number (nan, inf, 1e308, 400 digits) ever passes.
def _numeric_options(missing: str) -> list[tuple[list[str], str, tuple]]:
    link = [(["--sysid"], (1, 255, False, False, True)), (["--compid"], (1, 255, False, False, True)),
            (["--target-system"], (1, 255, False, False, True)),
            (["--timeout"], (0, 3600, True, False, False))]
    table: list[tuple[list[str], str, tuple]] = [
        (["export", missing, "--csv", f"{missing}.csv"], "--rate", (0, 10_000, True, False, False)),
        (["upload", missing, "--densify"], "--tolerance", (0.01, 1000, False, False, False)),
        (["fly", missing], "--link-timeout", (0, 600, True, False, False)),
        (["fly", missing], "--connect-timeout", (0, 3600, True, False, False)),
        (["fly", missing], "--replan-threshold", (0, 1000, True, False, False)),
        (["replay", missing, "--to", "udpout://127.0.0.1:9"], "--speed", (0, 10_000, True, False, False)),
        (["replay", missing, "--to", "udpout://127.0.0.1:9"], "--sysid", (1, 255, False, False, True)),
        (["replay", missing, "--to", "udpout://127.0.0.1:9"], "--max-gap", (0, 86_400, False, False, False)),
        (["demo", "--mission", missing, "--out", f"{missing}.d"], "--speed", (0, 1000, True, False, False)),
        (["demo", "--mission", missing, "--out", f"{missing}.d"], "--gusts", (0, 100, False, True, False)),
        (["sitl", "--signing-key", missing], "--speed", (0, 1000, False, False, False)),
        (["sitl", "--signing-key", missing], "--gusts", (0, 100, False, True, False)),
        (["sitl", "--signing-key", missing], "--seed", (0, 2**32 - 1, False, False, True)),
        (["sitl", "--signing-key", missing], "--sysid", (1, 254, False, False, True)),
    ]
    for options, bounds in link:
        table.append((["upload", missing], options[0], bounds))
        table.append((["download", f"{missing}/out.plan"], options[0], bounds))
        table.append((["clear", "--connect", "bogus://absent"], options[0], bounds))
    return table


def _in_range(text: str, bounds: tuple) -> bool:
    low, high, low_open, high_open, integer = bounds
    try:
        value = float(text.strip())
    except ValueError:
        return False
    if "_" in text or len(text.strip()) > 40 or not math.isfinite(value):
        return False
    if text.strip().lower().startswith(("nan", "inf", "+inf", "-inf", "+nan", "-nan")):
        return False
    if integer and value != int(value):
        return False
    return (low < value if low_open else low <= value) and (value < high if high_open else value <= high)


_NUMBER_TEXTS = (st.sampled_from(NASTY_NUMBERS + ["NAN", "-nan", "+inf", "Infinity", "1e308",
                                                  "-1e308", "9" * 400, "-0.0", "1_000", "0x10",
                                                  " 5 ", "1e-320", "2.5", "3", "255", "256"])
                 | st.floats(allow_nan=True, allow_infinity=True).map(repr)
                 | st.integers(-(2**70), 2**70).map(str)
                 | st.floats(-2000, 2000).map(lambda v: f"{v:.6g}"))


@settings(max_examples=300, **FUZZ)
@given(data=st.data())
def test_fuzz_every_numeric_option_of_every_command(tmp_path: Path, data: st.DataObject) -> None:
    missing = str(tmp_path / "absent")
    table = _numeric_options(missing)
    prefix, option, bounds = data.draw(st.sampled_from(table), label="option")
    text = data.draw(_NUMBER_TEXTS, label="value")
    before = snapshot(tmp_path)
    status, stdout, err = run_cli(prefix + [f"{option}={text}"])
    lines = err.strip().splitlines()
    assert "Traceback" not in err
    assert status == 2, (prefix, option, text, err)
    assert len(lines) == 1 and ": error: " in lines[0], err
    assert snapshot(tmp_path) == before
    if _in_range(text, bounds):
        assert "absent" in lines[0], (option, text, lines[0])     # the input's refusal
    else:
        assert option in lines[0], (option, text, lines[0])       # the option's refusal


@settings(max_examples=120, **FUZZ)
@given(data=st.data())
def test_fuzz_vector_options_refuse_every_non_finite_component(tmp_path: Path,
                                                               data: st.DataObject) -> None:
    missing = str(tmp_path / "absent")
    prefix, option, size = data.draw(st.sampled_from([
        (["sitl", "--signing-key", missing], "--wind", 3),
        (["sitl", "--signing-key", missing], "--home", 3),
        (["demo", "--mission", missing, "--out", f"{missing}.d"], "--wind", 3)]), label="option")
    parts = data.draw(st.lists(_NUMBER_TEXTS, min_size=1, max_size=size + 1), label="values")
    before = snapshot(tmp_path)
    status, stdout, err = run_cli(prefix + [f"{option}={','.join(parts)}"])
    lines = err.strip().splitlines()
    assert "Traceback" not in err and status == 2, err
    assert len(lines) == 1 and ": error: " in lines[0], err
    assert snapshot(tmp_path) == before
    finite = all(p.strip() and math.isfinite(float(p)) if _is_float(p) else False for p in parts)
    if not finite:
        assert option in lines[0], lines[0]


def _is_float(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
