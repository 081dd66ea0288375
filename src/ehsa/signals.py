"""Time signals for the command ``Com`` [m] and the load ``FR`` [N]."""

from typing import Literal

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
