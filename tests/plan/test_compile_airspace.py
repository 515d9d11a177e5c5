"""Compile against fences and corridors: certified plans, repairs, refusals.

Every certificate is checked against dense sampling of the written trajectory with an
independent distance computation (plain numpy on sampled points): sampling may only find
larger clearances and smaller corridor deviations than the certificate claims.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from mavplan.compiler import compile_mission
from mavplan.errors import InfeasibleError, InputError
from mavplan.mission.airspace import Airspace, FenceCircle, FencePolygon
from mavplan.mission.loader import load_mission
from mavplan.mission.model import EndAction, GeodeticPoint, Limits, Mission, PositionNed, Waypoint
from mavplan.plan import load_plan, plan_to_json, save_plan

HOME = GeodeticPoint(47.397742, 8.545594, 488.0)
SAMPLES_PER_SEGMENT = 4000


def _mission(points, airspace=Airspace(), corridor_m=1000.0, corridor_vertical_m=1000.0,
             waypoint_fields: dict[int, dict] | None = None) -> Mission:
    fields = waypoint_fields or {}
    wps = tuple(Waypoint(PositionNed(n, e, -alt), source_seq=i, **fields.get(i, {}))
                for i, (n, e, alt) in enumerate(points))
    return Mission(home=HOME, waypoints=wps, limits=Limits(), airspace=airspace,
                   corridor_m=corridor_m, corridor_vertical_m=corridor_vertical_m)


def _samples(plan) -> np.ndarray:
    b = plan.trajectory.breakpoints_s
    t = np.concatenate([np.linspace(b[k], b[k + 1], SAMPLES_PER_SEGMENT) for k in range(b.size - 1)])
    return plan.evaluate(t)


def _segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Horizontal distance of `(M, 2)` points to the closed segment a–b."""
    ab = b - a
    lam = np.clip(((points - a) @ ab) / max(ab @ ab, 1e-300), 0.0, 1.0)
    return np.linalg.norm(points - (a + lam[:, None] * ab), axis=1)


def _inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    x, y = points[:, 0], points[:, 1]
    inside = np.zeros(len(points), bool)
    for (x0, y0), (x1, y1) in zip(vertices, np.roll(vertices, -1, axis=0)):
        crosses = (y0 > y) != (y1 > y)
        with np.errstate(divide="ignore", invalid="ignore"):
            xc = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
        inside ^= crosses & (x < xc)
    return inside


def sampled_clearances(plan) -> list[float]:
    """Sampled clearance to each fence of the plan's airspace, in the certificate's order."""
    xyz = _samples(plan)
    ne = xyz[:, :2]
    out = []
    for c in plan.airspace.circles:
        d = np.linalg.norm(ne - np.array(c.center_ne_m), axis=1)
        out.append(float(np.min(c.radius_m - d if c.inclusion else d - c.radius_m)))
    for p in plan.airspace.polygons:
        v = np.array(p.vertices_ne_m)
        d = np.min([_segment_distance(ne, v[i], v[(i + 1) % len(v)]) for i in range(len(v))], axis=0)
        inside = _inside_polygon(ne, v)
        signed = np.where(inside == p.inclusion, d, -d)
        out.append(float(signed.min()))
    if plan.airspace.max_alt_m is not None:
        out.append(float(plan.airspace.max_alt_m - (-xyz[:, 2]).max()))
    return out


def sampled_corridor(plan, mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """Sampled max horizontal deviation of each mission leg from its 2-D segment, and vertical
    deviation from the leg's altitude at the point's projection onto the 3-D leg."""
    legs = len(mission.waypoints) - 1
    p = np.array([w.position.as_tuple() for w in mission.waypoints])
    seqs = plan.waypoint_source_seq
    # Leg j runs from the plan waypoint of mission waypoint j to that of j + 1.
    index = [i for i, q in enumerate(seqs) if q is not None]
    h, v = np.zeros(legs), np.zeros(legs)
    for j in range(legs):
        t0, t1 = plan.waypoint_times_s[index[j]], plan.waypoint_times_s[index[j + 1]]
        t = np.linspace(t0, t1, SAMPLES_PER_SEGMENT * (index[j + 1] - index[j]) + 1)
        x = plan.evaluate(t)
        a, b = p[j], p[j + 1]
        ab = b[:2] - a[:2]
        lam = np.clip(((x[:, :2] - a[:2]) @ ab) / (ab @ ab), 0, 1) if ab @ ab > 1e-12 \
            else np.zeros(len(t))
        h[j] = np.linalg.norm(x[:, :2] - (a[:2] + lam[:, None] * ab), axis=1).max()
        # Vertical: against the leg's altitude at the 3-D projection onto the leg.
        ab3 = b - a
        lam3 = np.clip(((x - a) @ ab3) / (ab3 @ ab3), 0, 1) if ab3 @ ab3 > 1e-12 \
            else np.zeros(len(t))
        v[j] = np.abs(x[:, 2] - (a[2] + lam3 * (b[2] - a[2]))).max()
    return h, v


def assert_certified(plan, mission: Mission) -> None:
    cert = plan.certificate
    assert cert is not None and cert.ok
    sampled = sampled_clearances(plan)
    assert len(sampled) == len(cert.fences)
    for f, s in zip(cert.fences, sampled):
        assert f.clearance_m >= f.required_m - 1e-9
        assert f.clearance_m <= s + 1e-12, (f, s)     # sampling never finds less
        assert s - f.clearance_m < 0.05, (f, s)        # and the certificate is tight
    h, v = sampled_corridor(plan, mission)
    allowed_h = np.array([w.corridor_m or mission.corridor_m for w in mission.waypoints[1:]])
    allowed_v = np.array([w.corridor_vertical_m or mission.corridor_vertical_m
                          for w in mission.waypoints[1:]])
    assert np.all(h <= allowed_h + 1e-9) and np.all(v <= allowed_v + 1e-9)
    for e in cert.worst_legs:
        assert e.horizontal_m >= h[e.leg] - 1e-12 and e.vertical_m >= v[e.leg] - 1e-12
        assert e.horizontal_m - h[e.leg] < 0.05


ZIGZAG = [(0, 0, 10), (60, 0, 20), (60, 80, 20), (140, 80, 25), (140, 0, 25), (0, 0, 8)]


def test_an_unconstrained_zigzag_is_certified_as_it_is() -> None:
    mission = _mission(ZIGZAG)
    plan = compile_mission(mission)
    assert plan.certificate.repairs == ()
    assert_certified(plan, mission)
    assert plan.certificate.legs_checked == len(ZIGZAG) - 1


def test_a_narrow_corridor_is_met_by_repair_and_the_repair_is_reported() -> None:
    free = compile_mission(_mission(ZIGZAG))
    worst = max(e.horizontal_m for e in free.certificate.worst_legs)
    assert worst > 3.0  # the smooth curve leaves the legs when nothing holds it
    mission = _mission(ZIGZAG, corridor_m=1.0, corridor_vertical_m=0.5)
    plan = compile_mission(mission)
    assert plan.certificate.repairs
    assert any("knot" in r or "stop" in r for r in plan.certificate.repairs)
    assert_certified(plan, mission)
    assert plan.duration_s >= free.duration_s  # holding to the line costs time, never less


def test_no_corridor_is_too_narrow_a_leg_flown_from_stop_to_stop_stays_on_its_line() -> None:
    mission = _mission(ZIGZAG, corridor_m=0.001, corridor_vertical_m=0.001)
    plan = compile_mission(mission)
    assert any("stop" in r for r in plan.certificate.repairs)
    assert_certified(plan, mission)
    assert max(e.horizontal_m for e in plan.certificate.worst_legs) <= 0.001


def test_a_per_waypoint_corridor_overrides_the_mission_one() -> None:
    mission = _mission(ZIGZAG, corridor_m=50.0, waypoint_fields={3: {"corridor_m": 0.8}})
    plan = compile_mission(mission)
    assert_certified(plan, mission)
    entry = {e.leg: e for e in plan.certificate.worst_legs}[2]
    assert entry.allowed_horizontal_m == 0.8 and entry.horizontal_m <= 0.8


def test_an_exclusion_circle_the_curve_would_cut_is_kept_clear() -> None:
    free = compile_mission(_mission(ZIGZAG))
    worst = max(free.certificate.worst_legs, key=lambda e: e.horizontal_m)
    assert worst.horizontal_m > 8.0
    # A circle beside the worst leg: the straight leg passes 2 m outside it (1 m margin),
    # the free curve bulges well inside.
    t = np.linspace(free.waypoint_times_s[worst.leg], free.waypoint_times_s[worst.leg + 1], 20001)
    xyz = free.evaluate(t)
    a, b = np.array(ZIGZAG[worst.leg][:2], float), np.array(ZIGZAG[worst.leg + 1][:2], float)
    ab = b - a
    lam = np.clip((xyz[:, :2] - a) @ ab / (ab @ ab), 0, 1)
    foot = a + lam[:, None] * ab
    i = int(np.argmax(np.linalg.norm(xyz[:, :2] - foot, axis=1)))
    out = (xyz[i, :2] - foot[i]) / np.linalg.norm(xyz[i, :2] - foot[i])
    radius = 0.5 * worst.horizontal_m  # the far edge lies beyond the bulge
    centre = foot[i] + out * (radius + 2.0)
    assert np.linalg.norm(xyz[:, :2] - centre, axis=1).min() < radius - 1.0
    airspace = Airspace(circles=(FenceCircle(tuple(map(float, centre)), radius, False, "mast"),),
                        margin_m=1.0)
    mission = _mission(ZIGZAG, airspace)
    plan = compile_mission(mission)
    assert plan.certificate.repairs and "mast" in plan.certificate.repairs[0]
    assert_certified(plan, mission)


def test_inclusion_polygon_and_ceiling_are_certified() -> None:
    airspace = Airspace(polygons=(FencePolygon(((-30, -30), (170, -30), (170, 110), (-30, 110)),
                                               True, "field"),),
                        max_alt_m=27.0, margin_m=0.5)
    mission = _mission(ZIGZAG, airspace)
    plan = compile_mission(mission)
    assert_certified(plan, mission)
    kinds = [f.kind for f in plan.certificate.fences]
    assert kinds == ["polygon", "ceiling"]


def test_a_straight_leg_through_an_exclusion_zone_is_refused_naming_leg_and_fence() -> None:
    airspace = Airspace(circles=(FenceCircle((60.0, 40.0), 5.0, False, "tower"),))
    with pytest.raises(InputError) as error:
        compile_mission(_mission(ZIGZAG, airspace))
    text = str(error.value)
    assert "item 1 → item 2" in text and "tower" in text and "inside" in text
    assert "\n" not in text


def test_a_waypoint_outside_the_inclusion_fence_is_refused() -> None:
    airspace = Airspace(polygons=(FencePolygon(((-30, -30), (100, -30), (100, 110), (-30, 110)),
                                               True, "field"),))
    with pytest.raises(InputError) as error:
        compile_mission(_mission(ZIGZAG, airspace))
    text = str(error.value)
    assert text.startswith(("waypoint item 3", "waypoint item 4"))  # both 40 m outside
    assert "40.00 m outside inclusion polygon 'field'" in text


def test_an_rtl_return_through_an_exclusion_zone_is_a_warning_not_a_refusal() -> None:
    back = [(0, 0, 10), (100, 0, 20), (100, 100, 20)]
    airspace = Airspace(circles=(FenceCircle((50.0, 50.0), 10.0, False, "pond"),))
    mission = dataclasses.replace(_mission(back, airspace), end_action=EndAction.RTL)
    plan = compile_mission(mission)
    assert_certified(plan, mission)
    assert len(plan.certificate.warnings) == 1
    assert "straight return from item 2 to home" in plan.certificate.warnings[0]
    assert "pond" in plan.certificate.warnings[0]
    held = compile_mission(dataclasses.replace(mission, end_action=EndAction.HOLD))
    assert held.certificate.warnings == ()


def test_certificate_and_airspace_survive_the_plan_file(tmp_path: Path) -> None:
    airspace = Airspace(circles=(FenceCircle((72.0, 68.0), 4.0, False, "mast"),),
                        max_alt_m=40.0)
    plan = compile_mission(_mission(ZIGZAG, airspace, corridor_m=2.0))
    loaded = load_plan(save_plan(plan, tmp_path / "z.mavplan.json"))
    assert loaded.airspace == plan.airspace
    assert loaded.certificate == plan.certificate
    # The metrics keep the certificate's headline figures.
    m = loaded.metrics
    assert m == plan.metrics
    assert m.min_fence_clearance_m == min(f.clearance_m for f in plan.certificate.fences)
    assert m.max_corridor_deviation_m == max(e.horizontal_m for e in plan.certificate.worst_legs)
    assert 0 < m.max_corridor_deviation_m <= 2.0


def test_the_geofence_mission_is_certified_clear_of_its_own_fences(testdata: Path) -> None:
    path = testdata / "missions" / "qgc" / "px4_multicopter_mission_geofence_avoid.plan"
    mission = load_mission(path)
    assert len(mission.airspace.circles) == 1 and len(mission.airspace.polygons) == 2
    plan = compile_mission(mission)
    assert plan.certificate.repairs  # today's smooth curve enters the exclusion circle
    assert_certified(plan, mission)
    circle = [f for f in plan.certificate.fences if f.kind == "circle"][0]
    assert circle.clearance_m >= mission.airspace.margin_m
    # Its RTL return, which PX4 flies straight home by itself, cuts through both zones.
    warned = " ".join(plan.certificate.warnings)
    assert "'geoFence circle 0'" in warned and "'geoFence polygon 0'" in warned


@pytest.mark.parametrize("seed", range(12))
def test_random_missions_with_random_fences_are_certified_or_refused(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 9))
    points = np.c_[np.cumsum(rng.uniform(-80, 80, (n, 2)), axis=0), rng.uniform(10, 40, n)]
    points[0] = (0, 0, 10)
    circles = tuple(FenceCircle(tuple(rng.uniform(-150, 150, 2)), float(rng.uniform(3, 25)),
                                False, f"c{i}") for i in range(4))
    airspace = Airspace(circles=circles, max_alt_m=45.0, margin_m=1.0)
    mission = _mission([tuple(p) for p in points], airspace, corridor_m=float(rng.uniform(1, 8)),
                       corridor_vertical_m=2.0)
    try:
        plan = compile_mission(mission)
    except InputError as error:  # a waypoint or straight leg inside a circle: refused
        assert "no smoothing can keep" in str(error)
        return
    except InfeasibleError as error:
        pytest.fail(f"repair failed: {error}")
    assert_certified(plan, mission)


def test_knots_do_not_change_the_mission_legs_the_report_names() -> None:
    mission = _mission(ZIGZAG, corridor_m=0.5)
    plan = compile_mission(mission)
    names = {e.leg_name for e in plan.certificate.worst_legs}
    assert names <= {f"item {j} → item {j + 1}" for j in range(len(ZIGZAG) - 1)}
    assert len(plan.waypoints_ned_m) >= len(ZIGZAG)
    assert dataclasses.replace(mission).waypoints == mission.waypoints


def test_a_version_1_plan_file_still_loads_without_airspace(tmp_path: Path) -> None:
    import json
    plan = compile_mission(_mission(ZIGZAG))
    doc = json.loads(plan_to_json(plan))
    doc["version"] = 1
    for key in ("airspace", "certificate", "corridors"):
        del doc[key]
    for key in ("min_fence_clearance_m", "max_corridor_deviation_m",
                "max_corridor_vertical_deviation_m"):
        del doc["metrics"][key]
    old = tmp_path / "v1.mavplan.json"
    old.write_text(json.dumps(doc))
    loaded = load_plan(old)
    assert loaded.certificate is None and loaded.airspace.empty
    assert loaded.metrics.max_corridor_deviation_m is None
    np.testing.assert_array_equal(loaded.trajectory.coefficients, plan.trajectory.coefficients)


# A random mission of bench/bench_certify.py (inclusion group, seed 500 016): stopping one leg
# in the last knot round re-solved the path and broke another leg, which used to be refused
# "even with a stop at both ends" without ever being stopped.
_STOPPED_LATE_POINTS = [[0.0, 0.0, -10.0], [-37.87335142447082, -53.07145214121709, -17.011434994092355], [-61.58206656989054, 2.6546743621815665, -18.518831042345198], [-32.47746732196158, 43.55957984968158, -18.00030495566804], [8.978577172870018, 6.364207572133829, -16.32482773876585], [49.214741761730345, 38.995363209608264, -12.69960420100055], [90.61196836149148, 83.90470035380878, -10.0]]
_STOPPED_LATE_AIRSPACE = Airspace(
    (FenceCircle(center_ne_m=(58.709055799765224, -71.91399051986576), radius_m=10.229914223384178, inclusion=False, label='c1'), FenceCircle(center_ne_m=(127.52476684497975, 39.256571687695924), radius_m=6.110803777686623, inclusion=False, label='c2'), FenceCircle(center_ne_m=(57.47691032622339, 123.76214886512858), radius_m=17.620720036546565, inclusion=False, label='c3')),
    (FencePolygon(vertices_ne_m=((75.72550617263927, -90.21396056419634), (57.24459984815219, -82.23985185308696), (49.270491137042804, -100.72075817757404), (67.75139746152989, -108.69486688868342)), inclusion=False, label='p0'), FencePolygon(vertices_ne_m=((-63.73575042792232, 2.8883578579847438), (-38.4830688691251, -56.4667830032626), (50.5963682286972, 37.70521900975348), (96.92346165971213, 87.962669295477), (-33.6571574023876, 45.16215776244574)), inclusion=True, label='inclusion-polygon')),
    max_alt_m=76.73212912035137, margin_m=1.362952039946555)


def test_a_leg_broken_by_a_stop_elsewhere_is_stopped_too_not_refused() -> None:
    corridor_h, corridor_v = 14.753271977314956, 3.1697138289345315
    waypoints = tuple(Waypoint(PositionNed(*p), source_seq=i)
                      for i, p in enumerate(_STOPPED_LATE_POINTS))
    mission = Mission(home=HOME, waypoints=waypoints, limits=Limits(),
                      airspace=_STOPPED_LATE_AIRSPACE, corridor_m=corridor_h,
                      corridor_vertical_m=corridor_v)
    plan = compile_mission(mission)
    assert sum("stop at" in r for r in plan.certificate.repairs) >= 2
    assert_certified(plan, mission)
