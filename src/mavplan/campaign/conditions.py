"""The conditions of a campaign's runs: what is asked (`ConditionSpec`) and what each run
draws from its seed (`Conditions`).

A run's conditions come from its own seed alone (`ConditionSpec.draw(seed)`), so
`--only-seed S` flies exactly the run that had seed S, wherever it ran. Run seeds are
derived from the campaign seed and the run index with numpy's SeedSequence
(`run_seeds`).

`--wind-random` takes comma-separated KEY=LOW:HIGH ranges (uniform), e.g.
`speed=0:8,direction=0:360,gusts=0:3`:

    speed       steady wind speed, m/s, [0, 30]
    direction   where the wind comes from, degrees clockwise from north, [0, 360]
    gusts       Dryden turbulence intensity W20, m/s, [0, 25]

A drawn speed and direction replace `--wind`; drawn gusts replace `--gusts`.

`--outage RATE_PER_MIN,MEAN_S` adds bursts to the link (link.memory_transport's
OutageSchedule, drawn from the run's seed): it goes down RATE_PER_MIN times per simulated
minute on average, for spells of MEAN_S seconds on average (both exponential), and loses
every packet both ways meanwhile; `--loss` still applies between them.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, field

import numpy as np

from mavplan.errors import InputError

WIND_SPEED_M_S = (0.0, 30.0)
WIND_DIRECTION_DEG = (0.0, 360.0)
GUSTS_W20_M_S = (0.0, 25.0)
LATENCY_MS = (0.0, 2000.0)
OUTAGE_RATE_PER_MIN = (0.0, 60.0)
OUTAGE_MEAN_S = (0.0, 600.0)    # open at 0
RANDOM_KEYS = {"speed": WIND_SPEED_M_S, "direction": WIND_DIRECTION_DEG,
               "gusts": GUSTS_W20_M_S}
_RANGE = re.compile(r"^([+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?):([+-]?\d+(?:\.\d*)?(?:[eE][+-]?\d+)?)$")
_LATENCY = re.compile(r"^(\d+(?:\.\d*)?)(?:(?:±|\+-|\+/-)(\d+(?:\.\d*)?))?$")
_MAX_SPEC = 200   # characters of a --wind-random or --latency text


@dataclass(frozen=True)
class Conditions:
    """What one run flies in. wind_ned_m_s: the air's velocity (north, east, down), m/s;
    gusts_w20_m_s: Dryden W20 (0 none); latency_ms / jitter_ms: one-way link delay and the
    half-width of its uniform spread; loss: probability each packet (each way) is lost;
    outage_rate_per_min / outage_mean_s: the link's spells down (how often per simulated
    minute, how long on average; rate 0: none)."""

    seed: int
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gusts_w20_m_s: float = 0.0
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    loss: float = 0.0
    outage_rate_per_min: float = 0.0
    outage_mean_s: float = 0.0

    @property
    def wind_speed_m_s(self) -> float:
        return math.hypot(self.wind_ned_m_s[0], self.wind_ned_m_s[1])

    def as_row(self) -> dict[str, float]:
        row = asdict(self)
        north, east, _ = row.pop("wind_ned_m_s")
        return {"seed": self.seed, "wind_north_m_s": north, "wind_east_m_s": east,
                **{k: v for k, v in row.items() if k != "seed"}}


@dataclass(frozen=True)
class ConditionSpec:
    """The campaign's conditions: fixed values and the ranges drawn per run."""

    wind_ne_m_s: tuple[float, float] = (0.0, 0.0)
    gusts_w20_m_s: float = 0.0
    wind_random: dict[str, tuple[float, float]] = field(default_factory=dict)
    latency_ms: float = 0.0
    jitter_ms: float = 0.0
    loss: float = 0.0
    outage_rate_per_min: float = 0.0
    outage_mean_s: float = 0.0

    def draw(self, seed: int) -> Conditions:
        """The conditions of the run with this seed (the same on every machine)."""
        rng = np.random.default_rng(np.random.SeedSequence([seed, 0xC0DE]))
        north, east = self.wind_ne_m_s
        gusts = self.gusts_w20_m_s
        drawn = {key: float(rng.uniform(low, high))
                 for key, (low, high) in sorted(self.wind_random.items())}
        if "speed" in drawn or "direction" in drawn:
            speed = drawn.get("speed", math.hypot(north, east))
            # direction the wind comes from; the air moves the opposite way
            come_from = math.radians(drawn.get("direction", math.degrees(
                math.atan2(-east, -north)) % 360.0))
            north, east = -speed * math.cos(come_from), -speed * math.sin(come_from)
        gusts = drawn.get("gusts", gusts)
        return Conditions(seed=int(seed), wind_ned_m_s=(float(north), float(east), 0.0),
                          gusts_w20_m_s=float(gusts), latency_ms=self.latency_ms,
                          jitter_ms=self.jitter_ms, loss=self.loss,
                          outage_rate_per_min=self.outage_rate_per_min,
                          outage_mean_s=self.outage_mean_s)


def run_seeds(campaign_seed: int, runs: int) -> list[int]:
    """The seed of each run (31-bit, so they print and re-enter as plain integers)."""
    state = np.random.SeedSequence(campaign_seed).generate_state(runs, dtype=np.uint32)
    return [int(value) >> 1 for value in state]


def parse_wind_random(text: str) -> dict[str, tuple[float, float]]:
    """`KEY=LOW:HIGH[,KEY=LOW:HIGH...]` → {key: (low, high)}; InputError naming the problem."""
    item = "--wind-random"
    if len(text) > _MAX_SPEC:
        raise InputError(None, f"a {len(text)}-character text is not a range list", item=item)
    ranges: dict[str, tuple[float, float]] = {}
    for part in text.split(","):
        key, sep, value = part.strip().partition("=")
        if not sep:
            raise InputError(None, f"{part.strip()!r} is not KEY=LOW:HIGH", item=item)
        if key not in RANDOM_KEYS:
            raise InputError(None, f"unknown key {key[:40]!r} (use {', '.join(RANDOM_KEYS)})",
                             item=item)
        if key in ranges:
            raise InputError(None, f"{key} given twice", item=item)
        match = _RANGE.match(value.strip())
        low_limit, high_limit = RANDOM_KEYS[key]
        if not match:
            raise InputError(None, f"{key}: {value[:40]!r} is not LOW:HIGH", item=item)
        low, high = float(match[1]), float(match[2])
        if not (low_limit <= low <= high <= high_limit):
            raise InputError(None, f"{key}: {low:g}:{high:g} must satisfy {low_limit:g} ≤ LOW "
                             f"≤ HIGH ≤ {high_limit:g}", item=item)
        ranges[key] = (low, high)
    return ranges


def parse_latency(text: str) -> tuple[float, float]:
    """`MS[±JITTER]` (also `MS+-JITTER`) → (latency ms, jitter ms); InputError otherwise."""
    item = "--latency"
    match = _LATENCY.match(text.strip()) if len(text) <= _MAX_SPEC else None
    if not match:
        raise InputError(None, f"{text[:40]!r} is not MS or MS±JITTER (milliseconds)",
                         item=item)
    latency, jitter = float(match[1]), float(match[2] or 0.0)
    low, high = LATENCY_MS
    if not (low <= latency <= high and low <= jitter <= latency):
        raise InputError(None, f"latency must be in [{low:g}, {high:g}] ms and the jitter "
                         f"in [0, latency], not {latency:g}±{jitter:g}", item=item)
    return latency, jitter


def parse_outage(text: str) -> tuple[float, float]:
    """`RATE_PER_MIN,MEAN_S` → (outages per simulated minute, mean length s); InputError
    otherwise."""
    item = "--outage"
    parts = text.split(",") if len(text) <= _MAX_SPEC else []
    try:
        rate, mean = (float(part) for part in parts) if len(parts) == 2 else (math.nan,) * 2
    except ValueError:
        rate = mean = math.nan
    if not (math.isfinite(rate) and math.isfinite(mean)):
        raise InputError(None, f"{text[:40]!r} is not RATE_PER_MIN,MEAN_S", item=item)
    if not (OUTAGE_RATE_PER_MIN[0] <= rate <= OUTAGE_RATE_PER_MIN[1]
            and OUTAGE_MEAN_S[0] < mean <= OUTAGE_MEAN_S[1]):
        raise InputError(None, f"the rate must be in [{OUTAGE_RATE_PER_MIN[0]:g}, "
                         f"{OUTAGE_RATE_PER_MIN[1]:g}] per minute and the mean length in "
                         f"({OUTAGE_MEAN_S[0]:g}, {OUTAGE_MEAN_S[1]:g}] s, not {rate:g},{mean:g}",
                         item=item)
    return rate, mean
