"""The aircraft condition a scenario imposes at one instant: what icing, damage or a misaligned
stabilizer has done to the *truth*. The estimator never reads it, except in oracle mode."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class AircraftCondition:
    lift_scale: float = 1.0  # multiplies CL0, CLa (seed 000 Sec. 4.1.1)
    drag_scale: float = 1.0  # multiplies CD0, CDa, CDa2
    alpha_max_rad: float | None = None  # stall angle override (None: the aircraft's own)
    alpha_min_rad: float | None = None  # lower alpha bound of the envelope (None: the aircraft's own)
    i_h_rad: float = 0.0  # stabilizer incidence (Sec. 4.2; negative = nose-down misalignment)
    thrust_max_fraction: float = 1.0  # available fraction of T_max
    tail_loss_percent: float = 0.0  # Citation II vertical-tail tip loss (seed 001)
