"""Campaign conditions: ranges parsed strictly, drawn from the run's seed alone."""

from __future__ import annotations

import math

import pytest

from mavplan.campaign.conditions import (ConditionSpec, parse_latency, parse_wind_random,
                                         run_seeds)
from mavplan.errors import InputError


def test_wind_random_parses_keys_and_ranges() -> None:
    assert parse_wind_random("speed=0:8, direction=90:270,gusts=1:2") == {
        "speed": (0.0, 8.0), "direction": (90.0, 270.0), "gusts": (1.0, 2.0)}


@pytest.mark.parametrize("text, problem", [
    ("sped=0:8", "unknown key 'sped'"), ("speed=8:0", "LOW"), ("speed=0:80", "≤ 30"),
    ("speed", "KEY=LOW:HIGH"), ("speed=0:1,speed=1:2", "twice"), ("gusts=a:b", "LOW:HIGH")])
def test_wind_random_refuses_with_one_line(text: str, problem: str) -> None:
    with pytest.raises(InputError) as error:
        parse_wind_random(text)
    assert problem in str(error.value) and "--wind-random" in str(error.value)


def test_latency_forms() -> None:
    assert parse_latency("40") == (40.0, 0.0)
    assert parse_latency("40±10") == (40.0, 10.0)
    assert parse_latency("40+-10") == (40.0, 10.0)
    for bad in ("-5", "40±50", "nan", "3000", "40ms"):
        with pytest.raises(InputError):
            parse_latency(bad)


def test_a_seed_draws_the_same_conditions_and_others_differ() -> None:
    spec = ConditionSpec(wind_random={"speed": (2.0, 8.0), "direction": (0.0, 360.0),
                                      "gusts": (0.0, 3.0)}, latency_ms=30, loss=0.01)
    first = [spec.draw(seed) for seed in run_seeds(5, 50)]
    again = [spec.draw(seed) for seed in run_seeds(5, 50)]
    assert first == again
    speeds = [c.wind_speed_m_s for c in first]
    assert all(2.0 <= s <= 8.0 for s in speeds) and len(set(speeds)) == 50
    assert all(0.0 <= c.gusts_w20_m_s <= 3.0 and c.latency_ms == 30 for c in first)
    assert len(set(run_seeds(5, 50))) == 50 and run_seeds(5, 3) != run_seeds(6, 3)


def test_drawn_direction_is_where_the_wind_comes_from() -> None:
    spec = ConditionSpec(wind_random={"speed": (5.0, 5.0), "direction": (90.0, 90.0)})
    north, east, down = spec.draw(1).wind_ned_m_s   # from the east: the air moves west
    assert math.isclose(east, -5.0) and abs(north) < 1e-9 and down == 0.0


def test_fixed_wind_stays_when_nothing_is_drawn() -> None:
    assert ConditionSpec(wind_ne_m_s=(3.0, -1.0), gusts_w20_m_s=2.0).draw(9).wind_ned_m_s \
        == (3.0, -1.0, 0.0)
