"""A simple battery: constant hover-like drain while armed, linear voltage sag per cell."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Battery:
    """State of charge from drawn charge; voltage linear between empty and charged.

    capacity_mah: rated capacity; current_a: drain while armed (≈ a 1.5 kg quad hovering);
    idle_current_a: drain while disarmed (avionics).
    """

    capacity_mah: float = 5000.0
    cells: int = 4
    v_charged: float = 4.05
    v_empty: float = 3.5
    current_a: float = 18.0
    idle_current_a: float = 0.3
    consumed_mah: float = 0.0
    armed: bool = False

    def step(self, dt_s: float) -> None:
        current = self.current_a if self.armed else self.idle_current_a
        self.consumed_mah = min(self.capacity_mah, self.consumed_mah + current * dt_s / 3.6)

    @property
    def remaining_fraction(self) -> float:
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def voltage_v(self) -> float:
        cell = self.v_empty + (self.v_charged - self.v_empty) * self.remaining_fraction
        # load sag while armed
        return self.cells * cell - (0.3 if self.armed else 0.0)

    @property
    def current_now_a(self) -> float:
        return self.current_a if self.armed else self.idle_current_a
