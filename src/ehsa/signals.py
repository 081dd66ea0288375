"""Time signals for the command ``Com`` [m], the load ``FR`` [N] and the bench's force.

Each signal samples itself on the fixed-step grid (``sample``), evaluates at any time
(``value``, for the event-located reference) and names the times where it jumps or
kinks (``breakpoints``), where an exact solver must restart.
"""

import math
from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from ._table import Table


class StepSignal(Table):
    """``initial`` before ``time`` [s], ``amplitude`` (the final value) from it on.

    On the grid ``t[i] = i·dt`` the new value holds from index ``round(time/dt)``.
    """

    kind: Literal["step"] = Field(description="signal shape")
    initial: float = Field(description="value before the step [SI unit of the signal]")
    amplitude: float = Field(description="final value [SI unit of the signal]")
    time: float = Field(ge=0, description="switching time [s]")

    def sample(self, steps: int, dt: float) -> np.ndarray:
        """Values at ``t[i] = i·dt`` for ``i = 0 … steps``."""
        values = np.full(steps + 1, self.initial)
        values[round(self.time / dt) :] = self.amplitude
        return values

    def value(self, t: float) -> float:
        return self.amplitude if t >= self.time else self.initial

    def breakpoints(self) -> list[float]:
        return [self.time]


class _ContinuousSignal(Table):
    """A signal given by a formula ``_at(t)``, sampled at the grid times themselves."""

    def sample(self, steps: int, dt: float) -> np.ndarray:
        """Values at ``t[i] = i·dt`` for ``i = 0 … steps``."""
        return self._at(np.arange(steps + 1) * dt)

    def value(self, t: float) -> float:
        return float(self._at(np.asarray(t)))

    def _at(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class RampSignal(_ContinuousSignal):
    """``initial`` until ``time`` [s], then linear to ``amplitude`` (the final value)
    over ``duration`` [s], then constant."""

    kind: Literal["ramp"] = Field(description="signal shape")
    initial: float = Field(description="value before the ramp")
    amplitude: float = Field(description="final value")
    time: float = Field(ge=0, description="start of the ramp [s]")
    duration: float = Field(gt=0, description="length of the ramp [s]")

    def _at(self, t: np.ndarray) -> np.ndarray:
        fraction = np.clip((t - self.time) / self.duration, 0.0, 1.0)
        return self.initial + (self.amplitude - self.initial) * fraction

    def breakpoints(self) -> list[float]:
        return [self.time, self.time + self.duration]


class SineSignal(_ContinuousSignal):
    """``offset`` until ``time`` [s], then
    ``offset + amplitude·sin(2π·frequency·(t − time) + phase)``."""

    kind: Literal["sine"] = Field(description="signal shape")
    offset: float = Field(description="mean value")
    amplitude: float = Field(description="amplitude")
    frequency: float = Field(gt=0, description="frequency [Hz]")
    phase: float = Field(description="phase at the start [rad]")
    time: float = Field(ge=0, description="start [s]")

    def _at(self, t: np.ndarray) -> np.ndarray:
        started = t >= self.time
        wave = np.sin(2 * math.pi * self.frequency * (t - self.time) + self.phase)
        return self.offset + np.where(started, self.amplitude * wave, 0.0)

    def breakpoints(self) -> list[float]:
        return [self.time]


Signal = Annotated[StepSignal | RampSignal | SineSignal, Field(discriminator="kind")]
