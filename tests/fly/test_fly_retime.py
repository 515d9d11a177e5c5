"""`fly` fits the plan to the vehicle it flies: the README walkthrough against a default
`mavplan sitl --speed 5`, whose MPC_Z_VEL_MAX_DN (1.5 m/s) is below the paper mission's
peak descent (about 1.7 m/s)."""

from __future__ import annotations

import re

import pytest
from pymavlink import mavutil

from mavplan.cli.main import main
from mavplan.compiler import compile_mission
from mavplan.demo import start_sitl
from mavplan.link.preflight import fit_to_vehicle
from mavplan.link.session import Session
from mavplan.mission import load_mission
from mavplan.plan import load_plan
from mavplan.trajectory.extrema import vertical_speed_peaks

SPEED = 5.0                 # the README's `mavplan sitl --speed 5`
PX4_DEFAULT_DOWN_M_S = 1.5  # MPC_Z_VEL_MAX_DN, left at its default


def test_readme_walkthrough_is_retimed_to_the_default_simulator_and_tracks_within_5_cm(
        tmp_path, missions_dir, capsys) -> None:
    plan_path, tlog = tmp_path / "paper.mavplan.json", tmp_path / "flight.tlog"
    assert main(["compile", str(missions_dir / "paper_three_sections.yaml"),
                 "-o", str(plan_path)]) == 0
    with start_sitl(speed=SPEED) as sitl:   # defaults: no parameter set for the plan
        assert main(["upload", str(plan_path), "--connect", sitl.url]) == 0
        capsys.readouterr()
        status = main(["fly", str(plan_path), "--tlog", str(tlog), "--connect", sitl.url])
    out, err = capsys.readouterr()
    print("\n" + err + out)
    assert status == 0, err
    plan = load_plan(plan_path)
    _, descent_m_s = vertical_speed_peaks(plan.trajectory.coefficients, plan.trajectory.durations_s)
    assert descent_m_s > PX4_DEFAULT_DOWN_M_S   # the plan is faster down than the vehicle
    retimed = re.search(r"re-timed the plan ×(\d\.\d+) to fit the vehicle: it descends at up to "
                        rf"{descent_m_s:.2f} m/s, the vehicle's MPC_Z_VEL_MAX_DN is 1\.5 m/s .*"
                        rf"{plan.duration_s:.1f} s → (\d+\.\d) s, same path", err)
    assert retimed, err
    factor = float(retimed.group(1))
    assert factor == pytest.approx(descent_m_s / (0.9 * PX4_DEFAULT_DOWN_M_S), abs=2e-3)
    assert float(retimed.group(2)) == pytest.approx(plan.duration_s * factor, abs=0.2)
    assert "will lag the plan" not in err                    # today's warning is gone
    rms = float(re.search(r"tracking error RMS (\d+\.\d+) m", out).group(1))
    assert rms <= 0.05
    assert "plan flown, vehicle in land" in out and "re-timed the plan" in out
    # What was streamed never asked for more than 90 % of the vehicle's descent limit.
    log = mavutil.mavlink_connection(str(tlog), dialect="common")
    descents = [m.vz for m in iter(lambda: log.recv_match(type="SET_POSITION_TARGET_LOCAL_NED"),
                                   None)]
    assert 0.9 * PX4_DEFAULT_DOWN_M_S - 0.01 < max(descents) <= 0.9 * PX4_DEFAULT_DOWN_M_S + 1e-4


def test_no_retime_keeps_the_plan_and_warns_of_each_limit_it_exceeds(missions_dir) -> None:
    plan = compile_mission(load_mission(missions_dir / "paper_three_sections.yaml"))
    said: list[str] = []
    with start_sitl(speed=SPEED) as sitl, Session(sitl.url) as session:
        session.wait_vehicle(5.0)
        kept = fit_to_vehicle(session, session.autopilot, plan, retime=False, say=said.append)
        fitted = fit_to_vehicle(session, session.autopilot, plan, retime=True, say=said.append)
    assert kept.plan is plan and kept.factor == 1.0
    _, descent_m_s = vertical_speed_peaks(plan.trajectory.coefficients, plan.trajectory.durations_s)
    assert said[0] == (f"warning: the plan descends at up to {descent_m_s:.2f} m/s but the vehicle's "
                       "MPC_Z_VEL_MAX_DN is 1.5 m/s: it will lag the plan (not re-timed: "
                       "--no-retime)")
    assert fitted.factor > 1.0 and fitted.driver == "down_speed_m_s"
    assert said[1] == fitted.describe() and len(said) == 2
