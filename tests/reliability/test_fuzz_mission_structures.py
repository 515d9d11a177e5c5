"""Generated native missions (any number of waypoints, positions, speeds, holds, yaws,
limits and end actions, sane and absurd) through load_mission and compile_mission.

Either the mission is refused with one line naming the file (InputError, InfeasibleError),
or the plan really holds: sampled independently of the compiler's own peak computation,
speeds and accelerations stay within the limits, the streamer's scalar setpoints equal the
vectorised evaluation, the trajectory passes through every waypoint, and the plan file
reads back as the same plan.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
from fuzz_bounds import bounded_memory
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from mavplan.compiler import compile_mission
from mavplan.errors import MavplanError
from mavplan.mission import load_mission
from mavplan.plan import load_plan, save_plan

SECONDS_PER_EXAMPLE = 10.0
_ABSURD = [0.0, -1.0, 1e-9, 0.005, 0.999, 89.9, 90.0, 5e4, -2e5, 1e6, 1e9, 1e12, "x", None]


def _sane(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, allow_nan=False)


@st.composite
def _mission(draw: st.DrawFn) -> dict:
    """A flyable-looking mission, then zero to two fields replaced by absurd values."""
    waypoints = []
    for _ in range(draw(st.integers(2, 6))):
        wp = {"north_m": draw(_sane(-300, 300)), "east_m": draw(_sane(-300, 300)),
              "alt_m": draw(_sane(2, 80))}
        if draw(st.booleans()):
            wp["speed_m_s"] = draw(_sane(0, 12))
        if draw(st.integers(0, 3)) == 0:
            wp["hold_s"] = draw(st.sampled_from([0.0, 0.5, 3.0]))
        if draw(st.integers(0, 3)) == 0:
            wp["yaw_deg"] = draw(_sane(-720, 720))
        waypoints.append(wp)
    doc: dict = {"home": {"lat_deg": draw(st.sampled_from([47.397742, 89.9, -60.0, 0.0])),
                          "lon_deg": draw(st.sampled_from([8.545594, 179.9999, -180.0])),
                          "alt_m": draw(st.sampled_from([488.0, -400.0, 8000.0]))},
                 "waypoints": waypoints}
    limits = {}
    for key, lo, hi in (("horizontal_speed_m_s", 0.5, 20), ("vertical_speed_m_s", 0.3, 6),
                        ("horizontal_acceleration_m_s2", 0.3, 10),
                        ("vertical_acceleration_m_s2", 0.3, 8), ("tilt_max_deg", 5, 60)):
        if draw(st.booleans()):
            limits[key] = draw(_sane(lo, hi))
    if limits:
        doc["limits"] = limits
    if draw(st.booleans()):
        doc["end"] = draw(st.sampled_from(["hold", "land", "rtl"]))
    leaves = [(wp, key) for wp in waypoints for key in wp] + [(limits, key) for key in limits]
    for _ in range(draw(st.integers(0, 2))):
        node, key = draw(st.sampled_from(leaves))
        node[key] = draw(st.sampled_from(_ABSURD))
    return doc


@settings(max_examples=150, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(doc=_mission())
def test_fuzz_generated_missions_compile_within_limits_or_are_refused(tmp_path: Path,
                                                                     doc: dict) -> None:
    file = tmp_path / "generated.yaml"
    file.write_text(json.dumps(doc))          # JSON is YAML
    started = time.monotonic()
    try:
        with bounded_memory("loading and compiling the mission"):
            plan = compile_mission(load_mission(file))
    except MavplanError as error:
        text = str(error)
        assert "\n" not in text and str(file) in text, text
        event(f"refused: {type(error).__name__}")
        return
    finally:
        assert time.monotonic() - started < SECONDS_PER_EXAMPLE
    event("compiled")
    limits = plan.limits
    samples = plan.sample(100.0)
    v, a = samples.velocity_ned_m_s, samples.acceleration_ned_m_s2
    slack = 1e-6
    assert np.all(np.isfinite(samples.position_ned_m))
    assert np.hypot(v[:, 0], v[:, 1]).max() <= limits.horizontal_speed_m_s * (1 + slack) + slack
    assert np.abs(v[:, 2]).max() <= limits.vertical_speed_m_s * (1 + slack) + slack
    assert np.hypot(a[:, 0], a[:, 1]).max() <= \
        limits.effective_horizontal_acceleration_m_s2 * (1 + slack) + slack
    assert np.abs(a[:, 2]).max() <= limits.vertical_acceleration_m_s2 * (1 + slack) + slack
    # the streamer's scalar path gives the same finite setpoints as the vectorised one
    times = np.linspace(0.0, plan.duration_s, 8)
    expected = [plan.evaluate(times, k) for k in range(3)]
    for k, t in enumerate(times):
        sp = plan.setpoint_at(float(t))
        for got, want in zip((sp.position_ned_m, sp.velocity_ned_m_s, sp.acceleration_ned_m_s2),
                             expected):
            np.testing.assert_allclose(got, want[k], rtol=1e-9, atol=1e-9)
        assert np.isfinite(sp.yaw_rad) and np.isfinite(sp.yaw_rate_rad_s)
    at_waypoints = plan.evaluate(plan.waypoint_times_s)
    np.testing.assert_allclose(at_waypoints, plan.waypoints_ned_m, atol=1e-6)
    save_plan(plan, tmp_path / "p.mavplan.json")
    again = load_plan(tmp_path / "p.mavplan.json")
    assert again.duration_s == plan.duration_s
    np.testing.assert_array_equal(again.sample(10.0).position_ned_m, plan.sample(10.0).position_ned_m)


def test_fuzz_found_sub_nanometre_offsets_do_not_hang_the_compiler(tmp_path: Path) -> None:
    """Found by the fuzzer above: horizontal offsets of ~1e-100 m (squares near the float
    underflow) made the exact-extrema root isolation split noise without end (minutes)."""
    import signal

    doc = {"home": {"lat_deg": 47.397742, "lon_deg": -180.0, "alt_m": 488.0},
           "waypoints": [{"north_m": -1.37e-100, "east_m": -4.2e-101, "alt_m": 32.46},
                         {"north_m": -9.7e-101, "east_m": 1.5e-101, "alt_m": 61.38, "hold_s": 3.0}],
           "limits": {"vertical_speed_m_s": 0.3, "vertical_acceleration_m_s2": 0.3}}
    file = tmp_path / "tiny.yaml"
    file.write_text(json.dumps(doc))

    def too_slow(*_: object) -> None:
        raise TimeoutError("compile_mission still running after 20 s")

    previous = signal.signal(signal.SIGALRM, too_slow)
    signal.alarm(20)
    try:
        plan = compile_mission(load_mission(file))
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
    assert np.all(plan.waypoints_ned_m[:, :2] == 0.0)
    assert abs(plan.waypoints_ned_m[-1, 2] + 61.38) < 1e-9
