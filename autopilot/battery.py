"""A simple battery: charge drawn by a current that grows with thrust; voltage from the
state of charge (linear open-circuit curve per cell) minus the internal-resistance drop."""

from __future__ import annotations

CELL_FULL = 4.2  # V
CELL_EMPTY = 3.5  # V
R_INTERNAL = 0.05  # ohm, whole pack
I_IDLE = 0.3  # A, electronics
I_HOVER = 9.0  # A at hover thrust (a 0.65 kg quad on 3S)
FAULT_OFF, FAULT_WRONG = 1, 4  # FAILURE_TYPE


class Battery:
    def __init__(self, capacity_mah: float = 2200.0, cells: int = 3) -> None:
        self.capacity_mah = capacity_mah
        self.cells = cells
        self.consumed_mah = 0.0
        self.current = I_IDLE
        self.fault = 0  # an injected FAILURE_TYPE: 1 off (reads empty), 4 wrong (reads half)

    @property
    def charge(self) -> float:
        """True state of charge, 0..1."""
        return max(0.0, 1.0 - self.consumed_mah / self.capacity_mah)

    @property
    def remaining(self) -> float:
        """State of charge as the flight stack reads it, 0..1."""
        if self.fault == FAULT_OFF:
            return 0.0
        return self.charge * (0.5 if self.fault == FAULT_WRONG else 1.0)

    @property
    def voltage(self) -> float:
        if self.fault == FAULT_OFF:
            return 0.0
        ocv = self.cells * (CELL_EMPTY + (CELL_FULL - CELL_EMPTY) * self.remaining)
        return max(0.0, ocv - R_INTERNAL * self.current)

    def update(self, dt: float, thrust_ratio: float, drain: float = 1.0) -> None:
        """Advance ``dt`` s with thrust ``thrust_ratio`` = U1/(m g) (0 when the motors are off)."""
        self.current = I_IDLE + I_HOVER * max(0.0, thrust_ratio) ** 1.5
        self.consumed_mah += self.current * dt / 3.6 * drain
