"""A pinned flight: the simulator core's physics and cascade give the same flight, to float
rounding, as the reference values recorded from the implementation they were checked against.

One 26 s flight in 5 m/s wind with Dryden gusts exercises every branch of the step: take-off
from the ground, a smooth path with position, velocity, acceleration and yaw-rate
feedforward, an aggressive step that saturates the rotors, an invalid setpoint (stop and
hold), velocity-only control, and a descent into the ground that lands. The golden values
were computed by the code before the hot path was rewritten for speed; a change of physics
moves them by far more than the tolerance (1e-9), a reordering of float operations does not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.core.params import VehicleParams
from sitl.core.sim import Setpoint, SimResult, SimStatus, simulate
from sitl.core.wind import WindParams

WIND = WindParams(steady_ned_m_s=(5.0, 0.0, 0.0), turbulence_w20_m_s=3.0)
SAMPLE_TIMES_S = (6.0, 12.5, 13.5, 15.0)  # then the final sample at 26 s
TOLERANCE = 1e-9


def _smoothstep(x: float) -> tuple[float, float, float]:
    x = min(max(x, 0.0), 1.0)
    return 10 * x**3 - 15 * x**4 + 6 * x**5, 30 * x**2 - 60 * x**3 + 30 * x**4, 60 * x - 180 * x**2 + 120 * x**3


def setpoint_at(t: float) -> Setpoint:
    if t < 4.0:
        return Setpoint(position_ned_m=(0.0, 0.0, -5.0))  # take-off
    if t < 12.0:
        duration_s, move = 8.0, (20.0, 10.0, -3.0)
        s, ds, dds = _smoothstep((t - 4.0) / duration_s)
        return Setpoint(
            position_ned_m=(move[0] * s, move[1] * s, -5.0 + move[2] * s),
            velocity_ned_m_s=tuple(c * ds / duration_s for c in move),  # type: ignore[arg-type]
            acceleration_ned_m_s2=tuple(c * dds / duration_s**2 for c in move),  # type: ignore[arg-type]
            yaw_rad=0.2 * (t - 4.0),
            yaw_rate_rad_s=0.2,
        )
    if t < 13.0:
        return Setpoint(position_ned_m=(35.0, 10.0, -8.0), yaw_rad=-1.0)  # saturates the rotors
    if t < 14.0:
        return Setpoint()  # invalid: PX4 stops and holds
    if t < 16.0:
        return Setpoint(velocity_ned_m_s=(1.0, -1.0, 0.0))
    return Setpoint(position_ned_m=(38.0, 8.0, 1.0))  # below the ground: lands


def _fly(rate_hz: float) -> SimResult:
    return simulate(setpoint_at, 26.0, wind=WIND, seed=11, rate_hz=rate_hz, setpoint_rate_hz=50.0)


GOLDEN = {
    1000.0: {
        'position_ned_m': (
            (2.2031024729851425, 1.0540045853612314, -5.2848058398063795),
            (20.529518912077428, 10.156630358226614, -8.098505740918457),
            (27.48903092384007, 10.379902940091494, -8.138781651591549),
            (31.944082096291353, 9.892438297887741, -7.981361948223634),
            (37.825387528740826, 8.060578948478524, 0.0),
        ),
        'velocity_ned_m_s': (
            (2.599947816446759, 1.3022788806926946, -0.4266714110837199),
            (3.104142996836889, 0.6703917328357041, 0.030565370099463907),
            (7.466077589102305, 0.03939775422113271, -0.3000562871722875),
            (1.210930797741515, -0.9274059721056045, 0.06450415402331024),
            (0.0, 0.0, 0.0),
        ),
        'attitude_wxyz': (
            (0.9771630012545368, 0.03842628540584824, -0.07234607471415573, 0.19606614966023098),
            (0.8094580135698124, -0.20573164831743382, -0.35949866039849276, 0.416188570626218),
            (0.9082003361923892, -0.05123437077544634, 0.38914839432587983, -0.14529527103407278),
            (0.9832176023234495, -0.04061418029484734, 0.06525814389673809, -0.1654539497729125),
            (0.9870370763136787, 0.0, 0.0, -0.16049239851826383),
        ),
        'body_rates_frd_rad_s': (
            (0.007291526153421959, -0.005649958487024804, 0.20857541595589488),
            (-0.14980401929821752, 0.936593277977784, -1.8972593759904073),
            (-0.3874407713057909, 1.1937798711475782, -0.16546890020001673),
            (0.10507276187316479, -0.1354974085994866, -0.00481996382770796),
            (0.0, 0.0, 0.0),
        ),
        'motor_thrust_n': (
            (3.842003782940023, 3.8232560316080764, 3.808704606735451, 3.787812850210068),
            (4.2418448800556705, 4.7976548549819436, 5.180502661143212, 5.331938074129373),
            (3.519522006124034, 5.3821750180815755, 3.4201244944281353, 4.861384895228639),
            (3.807674559225643, 3.7628255937443886, 3.798650866790171, 3.7627812604416713),
            (1.0431317446896186e-79, 6.215815207467291e-80, 8.455712130589348e-80, 8.091602961533657e-80),
        ),
        'touchdown_s': 21.42,
        'position_sum_m': 60877.16165202833,
        'thrust_sum_n': 32748.452992388065,
    },
    500.0: {
        'position_ned_m': (
            (2.2038115591493597, 1.054361811767317, -5.284911991382518),
            (20.530411744898093, 10.156034708558625, -8.099067358031128),
            (27.488884246624167, 10.378916781744103, -8.139291730605233),
            (31.9397467296725, 9.891150589656167, -7.981151063311254),
            (37.82520038549897, 8.060435903558842, 0.0),
        ),
        'velocity_ned_m_s': (
            (2.59959041190027, 1.3020239256897446, -0.42655976088764763),
            (3.101707487136402, 0.6677595732985719, 0.028457535024560377),
            (7.465115690166967, 0.038873961538181415, -0.3005815774479962),
            (1.2098786689414849, -0.9274336844322691, 0.06487168214054077),
            (0.0, 0.0, 0.0),
        ),
        'attitude_wxyz': (
            (0.9771656339191428, 0.03842474666577057, -0.07231620425840923, 0.19606434997910002),
            (0.8098737321848093, -0.20520245003175594, -0.35917948467291916, 0.4159165664025764),
            (0.9085255499987431, -0.05097803606697568, 0.38859966646981126, -0.14482010930042452),
            (0.9833202784141752, -0.040541015888162724, 0.06529619686716628, -0.1648455724759045),
            (0.9871922429123422, 0.0, 0.0, -0.15953518587979015),
        ),
        'body_rates_frd_rad_s': (
            (0.007279707364022111, -0.005623087067711867, 0.2085746555514782),
            (-0.1535927145723476, 0.9239220341304604, -1.8959886543693298),
            (-0.3862600119325662, 1.1942136385583744, -0.16566355651751832),
            (0.10496028774550968, -0.13495089881813896, -0.0048213848855432565),
            (0.0, 0.0, 0.0),
        ),
        'motor_thrust_n': (
            (3.8419190641826213, 3.8232074771575353, 3.8086040312569795, 3.7877486717678197),
            (4.238340608418219, 4.788964894968287, 5.175922684745451, 5.322914995572455),
            (3.5252062231985093, 5.374257563610405, 3.4217824544418827, 4.855720694622859),
            (3.8069353937305803, 3.763917634566505, 3.797938618703755, 3.7639632772314293),
            (1.0572327974350022e-79, 6.110066831398689e-80, 8.438964712092271e-80, 8.110142739662868e-80),
        ),
        'touchdown_s': 21.42,
        'position_sum_m': 60875.62717008448,
        'thrust_sum_n': 32747.5968910242,
    },
}


@pytest.mark.parametrize("rate_hz", [1000.0, 500.0])
def test_pinned_flight_is_unchanged(rate_hz: float) -> None:
    r = _fly(rate_hz)
    golden = GOLDEN[rate_hz]
    assert r.status is SimStatus.COMPLETED and bool(r.landed[-1])
    rows = [int(np.searchsorted(r.time_s, t)) for t in SAMPLE_TIMES_S] + [len(r.time_s) - 1]
    for name in ("position_ned_m", "velocity_ned_m_s", "attitude_wxyz", "body_rates_frd_rad_s", "motor_thrust_n"):
        got = getattr(r, name)[rows]
        np.testing.assert_allclose(got, np.array(golden[name]), rtol=0.0, atol=TOLERANCE, err_msg=name)
    touchdown_s = float(r.time_s[np.argmax(r.landed & (r.time_s > 5.0))])
    assert touchdown_s == golden["touchdown_s"]
    # the whole history, not only the samples
    assert float(np.sum(r.position_ned_m)) == pytest.approx(golden["position_sum_m"], abs=1e-6)
    assert float(np.sum(r.motor_thrust_n)) == pytest.approx(golden["thrust_sum_n"], abs=1e-6)


def test_the_pinned_flight_is_demanding() -> None:
    """The flight reaches the branches the golden values are meant to cover."""
    r = _fly(1000.0)
    tilt_cos = 1.0 - 2.0 * (r.attitude_wxyz[:, 1] ** 2 + r.attitude_wxyz[:, 2] ** 2)
    assert math.degrees(math.acos(tilt_cos.min())) > 40.0  # the step tilts hard
    assert r.motor_thrust_n.max() >= VehicleParams().rotor_thrust_max_n * 0.99  # a rotor saturates
    assert not r.landed[300] and r.landed[-1]  # took off, then landed
