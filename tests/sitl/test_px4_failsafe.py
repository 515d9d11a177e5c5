"""PX4's failsafe decisions (sitl.px4.failsafe) on their own: what fires, and what it asks for."""

from __future__ import annotations

from sitl.px4.failsafe import Failsafe, manual_control_loss, offboard_loss
from sitl.px4.tuning import PX4_TUNING
from sitl.vehicle.flight.land_detector import LANDED, PREFLIGHT, LandDetector
from sitl.vehicle.flight.tuning import Tuning
from sitl.px4.modes import Mode
from sitl.px4.params import Px4Params


def test_offboard_loss_follows_com_obl_act() -> None:
    lost = "Failsafe: offboard control lost"
    assert offboard_loss(Px4Params(), Mode.OFFBOARD, True, False) == Failsafe("offboard", lost, Mode.LAND)
    assert offboard_loss(Px4Params({"COM_OBL_ACT": 1}), Mode.OFFBOARD, True, False) == \
        Failsafe("offboard", lost, Mode.LOITER)
    assert offboard_loss(Px4Params({"COM_OBL_ACT": 2}), Mode.OFFBOARD, True, False) == \
        Failsafe("offboard", lost, Mode.RTL)
    assert offboard_loss(Px4Params({"COM_OBL_ACT": 3}), Mode.OFFBOARD, True, False) == \
        Failsafe("offboard", lost, None, "Failsafe: terminate")
    assert offboard_loss(Px4Params({"COM_OBL_ACT": -1}), Mode.OFFBOARD, True, False) is None
    # only armed, in offboard, with the signal lost
    assert offboard_loss(Px4Params(), Mode.OFFBOARD, True, True) is None
    assert offboard_loss(Px4Params(), Mode.OFFBOARD, False, False) is None
    assert offboard_loss(Px4Params(), Mode.LOITER, True, False) is None


def test_manual_control_loss_follows_nav_rcl_act_in_the_air() -> None:
    lost = "Failsafe activated: manual control lost"
    params = Px4Params({"NAV_RCL_ACT": 3})
    assert manual_control_loss(params, Mode.POSCTL, True, False, False) == \
        Failsafe("manual control", lost, Mode.LAND)
    assert manual_control_loss(params, Mode.POSCTL, True, False, True) is None      # landed
    assert manual_control_loss(params, Mode.POSCTL, True, True, False) is None      # sticks heard
    assert manual_control_loss(params, Mode.MISSION, True, False, False) is None    # not stick-flown
    assert manual_control_loss(Px4Params({"NAV_RCL_ACT": 6}), Mode.POSCTL, True, False, False) == \
        Failsafe("manual control", lost, None, "Disarmed by failsafe")


def test_land_detector_disarms_after_com_disarm_land_and_prflt() -> None:
    params = Tuning(Px4Params({"COM_DISARM_LAND": 2.0, "COM_DISARM_PRFLT": 10.0}), PX4_TUNING)
    detector = LandDetector()
    detector.armed()
    assert detector.update(params, 0.0, True).disarm == ""
    assert detector.update(params, 9.99, True).disarm == ""
    assert detector.update(params, 10.0, True).disarm == PREFLIGHT
    detector.armed()
    first = detector.update(params, 20.0, False)
    assert first.took_off and not first.landed
    assert not detector.update(params, 25.0, False).took_off            # announced once
    touchdown = detector.update(params, 30.0, True)
    assert touchdown.landed and touchdown.disarm == ""
    assert detector.update(params, 31.99, True).disarm == ""
    assert detector.update(params, 32.0, True).disarm == LANDED
