"""`report --geojson`: the flown track as a valid GeoJSON file beside the report."""

from __future__ import annotations

import json
from pathlib import Path

import geojson
import numpy as np
import pytest

from mavplan.cli.main import main
from mavplan.tlog.synthetic import flight_packets
from mavplan.tlog.writer import tlog_bytes


def test_the_flown_track_as_geojson(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    packets = flight_packets(30.0)
    log = tmp_path / "circle.tlog"
    log.write_bytes(tlog_bytes(packets))
    out = tmp_path / "r"
    assert main(["report", str(log), "-o", str(out), "--geojson", "--no-plots", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["files"]["geojson"] == "track.geojson"
    text = (out / "track.geojson").read_text()
    assert geojson.loads(text).is_valid
    features = json.loads(text)["features"]
    [track] = [f for f in features if f["properties"]["kind"] == "track"]
    line = np.array(track["geometry"]["coordinates"])
    # every GLOBAL_POSITION_INT sample of the vehicle, in order, [lon, lat, alt]
    from pymavlink.dialects.v20 import ardupilotmega as apm
    mav = apm.MAVLink(None)
    fixes = [m for m in (mav.decode(bytearray(p)) for _, p in packets)
             if m.get_type() == "GLOBAL_POSITION_INT"]
    assert line.shape == (len(fixes), 3) == (report["flight"]["track_samples"], 3)
    np.testing.assert_allclose(line[:, 0], [m.lon * 1e-7 for m in fixes], atol=1e-7)
    np.testing.assert_allclose(line[:, 1], [m.lat * 1e-7 for m in fixes], atol=1e-7)
    np.testing.assert_allclose(line[:, 2], [m.alt * 1e-3 for m in fixes], atol=0.006)
    names = {f["properties"]["name"] for f in features if f["geometry"]["type"] == "Point"}
    assert names == {"home", "start", "end"}


def test_a_log_without_gps_cannot_go_on_a_map(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    packets = [(t, p) for t, p in flight_packets(10.0) if p[7] != 33]   # no GLOBAL_POSITION_INT
    log = tmp_path / "local.tlog"
    log.write_bytes(tlog_bytes(packets))
    out = tmp_path / "r"
    assert main(["report", str(log), "-o", str(out), "--geojson"]) == 2
    assert "no GLOBAL_POSITION_INT track to put on a map" in capsys.readouterr().err
    assert not out.exists()
