"""What `pip install .` installs: the example missions as package data (so `mavplan demo`
finds its mission from any folder), and only the runtime dependencies mavplan imports."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SHIPPED = ("missions", "src", "sitl", "pyproject.toml", "README.md")


def test_the_wheel_ships_the_example_missions_and_demo_finds_them_anywhere(tmp_path) -> None:
    tree = tmp_path / "tree"
    tree.mkdir()
    for name in SHIPPED:   # a copy: building writes build/ and *.egg-info next to the sources
        source = REPO / name
        if source.is_dir():
            shutil.copytree(source, tree / name, symlinks=True,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy2(source, tree / name)
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(tmp_path / "dist"), str(tree)], capture_output=True, text=True,
                          timeout=300)
    if done.returncode != 0 and re.search(r"(?i)connection|resolve|network|index", done.stderr):
        pytest.skip(f"pip could not fetch the build backend: {done.stderr.strip()[-200:]}")
    assert done.returncode == 0, done.stderr
    (wheel,) = (tmp_path / "dist").glob("mavplan-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for mission in sorted(p.name for p in (REPO / "missions").iterdir()):
        assert f"mavplan/missions/{mission}" in names
    site = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(site)
    elsewhere = tmp_path / "elsewhere"              # no missions/ folder, no checkout near
    elsewhere.mkdir()
    env = {**os.environ, "PYTHONPATH": str(site)}
    code = ("import mavplan, mavplan.demo as d\n"
            "p = d.default_mission_path()\n"
            "print(mavplan.__file__); print(p)\n")
    found = subprocess.run([sys.executable, "-c", code], cwd=elsewhere, env=env,
                           capture_output=True, text=True, timeout=60)
    assert found.returncode == 0, found.stderr
    module, mission = found.stdout.split()
    assert module.startswith(str(site)) and mission == str(site / "mavplan" / "missions" /
                                                           "paper_three_sections.yaml")
    compiled = subprocess.run([sys.executable, "-m", "mavplan", "compile", mission, "-o",
                               "paper.json", "-q"], cwd=elsewhere, env=env,
                              capture_output=True, text=True, timeout=120)
    assert compiled.returncode == 0 and compiled.stderr == "", compiled.stderr
    assert (elsewhere / "paper.json").stat().st_size > 1000
    demo_help = subprocess.run([sys.executable, "-m", "mavplan", "demo", "--help"],
                               cwd=elsewhere, env=env, capture_output=True, text=True,
                               timeout=60)
    assert demo_help.returncode == 0 and "--mission" in demo_help.stdout


def test_mavsdk_is_a_test_dependency_only_and_tqdm_a_runtime_one() -> None:
    tomllib = pytest.importorskip("tomllib")    # Python 3.11+
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    runtime = {re.split(r"[<>=!~ ]", d)[0].lower() for d in project["dependencies"]}
    test = {re.split(r"[<>=!~ ]", d)[0].lower() for d in project["optional-dependencies"]["test"]}
    assert "mavsdk" not in runtime and "mavsdk" in test and "tqdm" in runtime
    importers = [path for folder in ("src", "sitl", "bench") for path in (REPO / folder).rglob("*.py")
                 if re.search(r"^\s*(import mavsdk|from mavsdk)", path.read_text(), re.M)]
    assert importers == []
    ci = (REPO / ".ci" / "run").read_text()
    assert "'.[test]'" in ci                      # CI still installs mavsdk for its peers
