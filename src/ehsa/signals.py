"""Time signals for the command ``Com`` [m], the load ``FR`` [N] and the bench's force.

Each signal samples itself on the fixed-step grid (``sample``), evaluates at any time
(``value``, for the event-located reference) and names the times where it jumps or
kinks (``breakpoints``), where an exact solver must restart.
"""

from __future__ import annotations

import hashlib
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Literal

from pydantic import Field, PrivateAttr, model_validator

from ._table import Table, key

if TYPE_CHECKING:  # numpy is imported where a signal is sampled: reading scenarios stays quick
    import numpy as np


class _Signal(Table):
    """What every signal shape shares: an identity by content."""

    @property
    def content_key(self) -> str:
        """Equal for two signals exactly when they give the same values."""
        return self.model_dump_json()

    def breakpoint_count(self, until: float) -> int:
        """How many breakpoints the signal has before ``until`` [s] (without making them)."""
        return len(self.breakpoints(until))

    @property
    def one_move(self) -> bool:
        """Whether the signal makes a single monotone move to its final value, as a
        step or a ramp does: a command the step-response metrics have a meaning for."""
        return False


class StepSignal(_Signal):
    """``initial`` before ``time`` [s], ``amplitude`` (the final value) from it on.

    On the grid ``t[i] = i·dt`` the new value holds from index ``round(time/dt)``.
    """

    kind: Literal["step"] = key("signal shape")
    initial: float = key("value before the step", unit="signal", allowed="any")
    amplitude: float = key("final value", unit="signal", allowed="any")
    time: float = key("switching time", unit="s", ge=0)

    def sample(self, steps: int, dt: float) -> np.ndarray:
        """Values at ``t[i] = i·dt`` for ``i = 0 … steps``."""
        import numpy as np

        values = np.full(steps + 1, self.initial)
        values[round(min(self.time / dt, steps + 1)) :] = self.amplitude
        return values

    def value(self, t: float) -> float:
        return self.amplitude if t >= self.time else self.initial

    def breakpoints(self, until: float) -> list[float]:
        return [self.time]

    @property
    def one_move(self) -> bool:
        return True


class _ContinuousSignal(_Signal):
    """A signal given by a formula ``_at(t)``, sampled at the grid times themselves."""

    def sample(self, steps: int, dt: float) -> np.ndarray:
        """Values at ``t[i] = i·dt`` for ``i = 0 … steps``."""
        import numpy as np

        return self._at(np.arange(steps + 1) * dt)

    def value(self, t: float) -> float:
        import numpy as np

        return float(self._at(np.asarray(t)))

    def _at(self, t: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class RampSignal(_ContinuousSignal):
    """``initial`` until ``time`` [s], then linear to ``amplitude`` (the final value)
    over ``duration`` [s], then constant."""

    kind: Literal["ramp"] = key("signal shape")
    initial: float = key("value before the ramp", unit="signal", allowed="any")
    amplitude: float = key("final value", unit="signal", allowed="any")
    time: float = key("start of the ramp", unit="s", ge=0)
    duration: float = key("length of the ramp", unit="s", gt=0)

    def _at(self, t: np.ndarray) -> np.ndarray:
        import numpy as np

        fraction = np.clip((t - self.time) / self.duration, 0.0, 1.0)
        return self.initial + (self.amplitude - self.initial) * fraction

    def breakpoints(self, until: float) -> list[float]:
        return [self.time, self.time + self.duration]

    @property
    def one_move(self) -> bool:
        return True


class SineSignal(_ContinuousSignal):
    """``offset`` until ``time`` [s], then
    ``offset + amplitude·sin(2π·frequency·(t − time) + phase)``."""

    kind: Literal["sine"] = key("signal shape")
    offset: float = key("mean value", unit="signal", allowed="any")
    amplitude: float = key("amplitude", unit="signal", allowed="any")
    frequency: float = key("frequency", unit="Hz", gt=0)
    phase: float = key("phase at the start", unit="rad", allowed="any")
    time: float = key("start", unit="s", ge=0)

    def _at(self, t: np.ndarray) -> np.ndarray:
        import numpy as np

        started = t >= self.time
        wave = np.sin(2 * math.pi * self.frequency * (t - self.time) + self.phase)
        return self.offset + np.where(started, self.amplitude * wave, 0.0)

    def breakpoints(self, until: float) -> list[float]:
        return [self.time]


class ChirpSignal(_ContinuousSignal):
    """A linear frequency sweep from ``start_frequency`` to ``end_frequency`` [Hz] over
    ``duration`` [s] from ``time`` [s]: ``offset + amplitude·sin(2π·(f0·τ + (f1 −
    f0)·τ²/(2·duration)))``, ``τ = t − time``; ``offset`` outside the sweep."""

    kind: Literal["chirp"] = key("signal shape")
    offset: float = key("mean value", unit="signal", allowed="any")
    amplitude: float = key("amplitude", unit="signal", allowed="any")
    start_frequency: float = key("frequency at the start", "f0", "Hz", gt=0)
    end_frequency: float = key("frequency at the end", "f1", "Hz", gt=0)
    duration: float = key("sweep length", unit="s", gt=0)
    time: float = key("start", unit="s", ge=0)

    def _at(self, t):
        import numpy as np

        tau = t - self.time
        inside = (tau >= 0) & (tau <= self.duration)
        rate = (self.end_frequency - self.start_frequency) / (2 * self.duration)
        wave = np.sin(2 * math.pi * (self.start_frequency * tau + rate * tau**2))
        return self.offset + np.where(inside, self.amplitude * wave, 0.0)

    def breakpoints(self, until: float) -> list[float]:
        return [self.time, self.time + self.duration]


class SquareSignal(_ContinuousSignal):
    """From ``time`` [s], ``offset + amplitude`` for the first ``duty`` fraction of each
    period ``1/frequency``, ``offset − amplitude`` for the rest; ``offset`` before."""

    kind: Literal["square"] = key("signal shape")
    offset: float = key("mean level", unit="signal", allowed="any")
    amplitude: float = key("half the peak-to-peak", unit="signal", allowed="any")
    frequency: float = key("frequency", unit="Hz", gt=0)
    duty: float = key("fraction of the period at the high level", unit="-", gt=0, lt=1)
    time: float = key("start", unit="s", ge=0)

    def _at(self, t):
        import numpy as np

        phase = np.mod((t - self.time) * self.frequency, 1.0)
        level = np.where(phase < self.duty, self.amplitude, -self.amplitude)
        return self.offset + np.where(t >= self.time, level, 0.0)

    def breakpoint_count(self, until: float) -> int:
        return 2 * (max(0, math.ceil((until - self.time) * self.frequency)) + 1)

    def breakpoints(self, until: float) -> list[float]:
        import numpy as np

        periods = max(0, math.ceil((until - self.time) * self.frequency)) + 1
        starts = self.time + np.arange(periods) / self.frequency
        return sorted([*starts, *(starts + self.duty / self.frequency)])


class TableSignal(_ContinuousSignal):
    """A tabulated time series, linearly interpolated and held at its ends: inline
    ``times`` [s] and ``values``, or ``file``, a CSV of two columns (time, value; ``#``
    lines are comments, a first line of column names is skipped; a relative path is
    taken from the scenario's folder). The file is read when the scenario is loaded:
    the run uses the data of that moment."""

    kind: Literal["table"] = key("signal shape")
    times: list[float] | None = key("sample times", unit="s", default=None, allowed="increasing strictly")
    values: list[float] | None = key("sample values", unit="signal", default=None, allowed="finite")
    file: str | None = key(
        "CSV file of two columns, time and value (instead of times and values)",
        default=None,
        allowed="a file",
    )

    _table: tuple = PrivateAttr(default=())
    _digest: str = PrivateAttr(default="")

    @model_validator(mode="after")
    def _one_source(self):
        import numpy as np

        inline = self.times is not None or self.values is not None
        if inline == (self.file is not None):
            raise ValueError("a table signal needs either times and values, or file")
        times, values = self._read()
        if len(times) != len(values) or len(times) < 2:
            raise ValueError(
                f"table signal: times and values must have the same length ≥ 2 "
                f"(got {len(times)} and {len(values)})"
            )
        finite = np.isfinite(times) & np.isfinite(values)
        if not finite.all():
            raise ValueError(
                f"table signal: row {int(np.argmin(finite))} is not finite "
                f"(time {float(times[~finite][0])!r}, value {float(values[~finite][0])!r})"
            )
        if not np.all(np.diff(times) > 0):
            row = int(np.argmax(np.diff(times) <= 0)) + 1
            raise ValueError(
                f"table signal: times must increase strictly (row {row}: "
                f"{float(times[row])!r} after {float(times[row - 1])!r})"
            )
        self._table = (times, values)
        self._digest = hashlib.sha256(times.tobytes() + values.tobytes()).hexdigest()
        return self

    @property
    def content_key(self) -> str:
        return f"table:{self._digest}"

    def data(self) -> tuple[np.ndarray, np.ndarray]:
        """The table's (times [s], values)."""
        return self._table

    def _read(self) -> tuple[np.ndarray, np.ndarray]:
        import numpy as np

        if self.file is None:
            return np.asarray(self.times, float), np.asarray(self.values, float)
        from ._memory import require_memory, size_text

        path = Path(self.file)
        name = f"table signal file {self.file!r}"
        if not path.is_file():
            raise ValueError(f"{name}: not a file" if path.exists() else f"{name}: no such file")
        size = path.stat().st_size
        # the parsed floats and numpy's buffers, for rows of at least 4 bytes ("0,0\n")
        require_memory(8 * size, f"{name} ({size_text(size)})", "use a shorter table or resample it")
        try:
            with path.open(encoding="utf-8") as lines:
                skip = _header_lines(lines)
            with warnings.catch_warnings():  # an empty file is said below, in one line
                warnings.simplefilter("ignore", UserWarning)
                table = np.loadtxt(
                    path, delimiter=",", comments="#", skiprows=skip, ndmin=2, encoding="utf-8"
                )
        except (OSError, ValueError, UnicodeDecodeError) as error:
            raise ValueError(f"{name}: {error}") from None
        if table.shape[0] < 2 or table.shape[1] != 2:
            raise ValueError(
                f"{name}: needs two comma-separated columns (time, value) and at least "
                f"two rows; it has {table.shape[1] if table.size else 0} columns and "
                f"{table.shape[0] if table.size else 0} rows"
            )
        return table[:, 0].copy(), table[:, 1].copy()

    def _at(self, t):
        import numpy as np

        times, values = self.data()
        return np.interp(t, times, values)

    def breakpoints(self, until: float) -> list[float]:
        return list(self.data()[0])

    @property
    def one_move(self) -> bool:
        """A table whose values never turn back (non-decreasing or non-increasing)."""
        import numpy as np

        rises = np.diff(self.data()[1])
        return bool(np.all(rises >= 0) or np.all(rises <= 0))


def _header_lines(lines) -> int:
    """How many lines precede the data: comments, blank lines and a first line of
    column names (one that does not read as numbers)."""
    for count, line in enumerate(lines):
        text = line.split("#", 1)[0].strip()
        if not text:
            continue
        if "," not in text and any(sep in text for sep in (";", "\t", " ")):
            raise ValueError(f"line {count + 1}, {text[:40]!r}: its columns must be separated by commas")
        try:
            [float(cell) for cell in text.split(",")]
        except ValueError:
            return count + 1  # the column names
        return count
    return 0


Signal = Annotated[
    StepSignal | RampSignal | SineSignal | ChirpSignal | SquareSignal | TableSignal,
    Field(discriminator="kind"),
]
