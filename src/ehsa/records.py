"""The model on a measured record: driven by the measured command (and load), its
outputs compared with the measured channels at the measured times.

The record's first sample is the model's ``t = 0``; the model runs on its own grid
``t[i] = i·dt`` to the last sample, with the scenario's ``solver.method`` (the
reference stepping or the trapezoidal one; the event-located solution would restart
at every sample, and is refused), the measured command and load as table signals,
each held between its samples as the record says (``HOLDS``: by default held at
its jumps, a step command's edges where they were, and linear elsewhere) and delayed
as it says. It keeps its traces every ``k·dt``, the largest
multiple of its step no longer than the record's typical interval (the shortest but
for :data:`GLITCH_SHARE` of them, so that a glitch, two samples a microsecond apart,
does not make it keep every step): where the sampling is uniform and a whole number of
steps, every measured time but a glitch's is a kept row, and otherwise the traces are
interpolated linearly to the measured times.
"""

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ScenarioError, argument_error
from .measurement import Measurement, read_measurement
from .result import TRACES, Result
from .scenario import Scenario, load_scenario
from .scenario.tables import STEPPED_METHODS

#: A jack at rest stays within this fraction of its segment's command change of where
#: the segment ends (for the measured and the model's position alike).
REST_FRACTION = 1e-3

#: The share of a record's intervals that may be shorter than the interval its traces
#: are kept at: isolated glitches, not the sampling.
GLITCH_SHARE = 0.1

#: A hold of the command stays within this many times its noise σ of its level.
HOLD_SIGMAS = 6.0

#: The fewest samples a hold of the command spans: fewer cannot show the jack come to
#: rest, and a smooth command turns (a sine's crest) within its noise band for a few.
MIN_HOLD_SAMPLES = 10

#: How a measured input goes between its samples: ``linear`` interpolation;
#: ``previous``, held until the next sample (a zero-order hold: a digital command);
#: ``steps``, held where it jumps (:func:`jumps`) and linear elsewhere (a step command's
#: edges where they were, its ramps as they were).
HOLDS = ("linear", "previous", "steps")

#: A jump of an input stands out of its sample-to-sample changes by this many times
#: the σ of their noise.
JUMP_SIGMAS = 8.0


@dataclass(frozen=True, eq=False)
class Record:
    """A scenario set up on a measurement: ``scenario`` is driven by the record's
    ``command`` channel (and ``load`` channel, when given), runs over its span and keeps
    traces often enough to be read at its times ``times`` [s from the first sample]."""

    scenario: Scenario
    measurement: Measurement
    command: str
    load: str | None
    hold: Mapping[str, str]
    delay: float = 0.0

    @property
    def times(self) -> np.ndarray:
        return self.measurement.t - self.measurement.t[0]

    def input_overrides(self, delay: float) -> dict[str, Any]:
        """The table signals of the measured inputs, each held between its samples as
        :attr:`hold` says, reaching the model ``delay`` [s] after they were measured."""
        overrides: dict[str, Any] = {}
        for table, name in (("command", self.command), ("load", self.load)):
            if name is not None:
                # delayed before it is held: a hold's step of one rounding step survives
                times, values = held_table(self.times + delay, self.measurement[name], self.hold[name])
                overrides.update(_table_signal(table, times.tolist(), values))
        return overrides

    @property
    def inputs(self) -> tuple[str, ...]:
        return (self.command,) if self.load is None else (self.command, self.load)

    def comparable(self) -> list[str]:
        """The measured channels the model makes, besides its inputs."""
        from .simulation import servo_channels

        made = servo_channels(self.scenario)
        return [name for name in self.measurement.channels if name in made and name not in self.inputs]

    def sampled(self, result: Result, names: list[str]) -> dict[str, np.ndarray]:
        """The channels ``names`` of a run of :attr:`scenario` at the measured times."""
        t = result.channels["t"]
        return {name: np.interp(self.times, t, result.channels[name]) for name in names}


def on_record(
    scenario: Scenario,
    measurement: Measurement,
    command: str = "com",
    load: str | None = None,
    hold: str | Mapping[str, str] = "steps",
    delay: float = 0.0,
) -> Record:
    """``scenario`` driven by ``measurement``'s channel ``command`` [m] (and ``load`` [N],
    when given), over its span, with its solver method, traces kept no coarser than
    its typical sampling interval; each input held between its samples as ``hold`` says
    (one of ``HOLDS``, or one per channel) and reaching the model ``delay`` [s]
    after it was measured."""
    for argument, name in (("command", command), ("load", load)):
        if not (isinstance(name, str) or (argument == "load" and name is None)):
            raise argument_error(argument, name, "must be the name of one of the record's channels")
    measurement.require([command] + ([load] if load else []), "driving the model")
    holds = input_holds(hold, [command] + ([load] if load else []))
    if not (isinstance(delay, (int, float)) and not isinstance(delay, bool) and math.isfinite(delay)):
        raise ScenarioError(f"inputs.delay = {delay!r}: must be a finite number of seconds")
    if not np.all(np.diff((measurement.t - measurement.t[0]) + delay) > 0):
        raise ScenarioError(
            f"inputs.delay = {delay!r}: added to the record's times, it rounds two of them to one "
            "(a delay is at most a small multiple of the record's span)"
        )
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"scenario: a {scenario.kind!r} scenario; a record drives the servomechanism")
    if not scenario.solver.chosen.stepped:  # (the event-located solution restarts at every kink)
        raise ScenarioError(
            f"solver.method = {scenario.solver.method!r}: a record's {measurement.t.size} samples drive "
            f"the model as a table, each a restart of the event-located solution; on a record use "
            f"{' or '.join(map(repr, STEPPED_METHODS))}"
        )
    dt = scenario.solver.dt
    duration = measurement.duration
    if duration < 2 * dt:
        raise ScenarioError(
            f"measurement {measurement.path!r}: spans {duration:.6g} s, shorter than two steps "
            f"of the model (solver.dt = {dt!r})"
        )
    typical = float(np.quantile(np.diff(measurement.t), GLITCH_SHARE, method="lower"))
    every = max(int(np.floor(typical / dt * (1 + 1e-9))), 1)
    record = Record(scenario, measurement, command, load, holds, float(delay))
    overrides = {"solver.duration": duration, "solver.output_dt": every * dt, **record.input_overrides(delay)}
    return replace(record, scenario=scenario.updated(overrides))


def input_holds(hold: str | Mapping[str, str], channels: list[str]) -> dict[str, str]:
    """Each input channel's hold from one for all or one per channel (``steps`` for a
    channel not named), refusing what is not one of ``HOLDS``."""
    given = dict(hold) if isinstance(hold, Mapping) else dict.fromkeys(channels, hold)
    for name in given:
        if name not in channels:
            raise ScenarioError(
                f"inputs.hold.{name}: not an input channel (the inputs: {', '.join(channels)})"
            )
    holds = {name: given.get(name, "steps") for name in channels}
    for name, value in holds.items():
        if value not in HOLDS:
            where = f"inputs.hold.{name}" if isinstance(hold, Mapping) else "inputs.hold"
            raise ScenarioError(f"{where} = {value!r}: allowed: {', '.join(map(repr, HOLDS))}")
    return holds


def jumps(values: np.ndarray) -> np.ndarray:
    """Which intervals of a sampled input hold a jump (``jumps[k]``: from sample ``k`` to
    ``k + 1``): a change larger than twice its neighbours' and than :data:`JUMP_SIGMAS`
    times the σ of the changes' noise (``√2·σ`` of the input's, :func:`noise_level`) or
    the rounding of the values. A ramp changes as its neighbours do and is no jump; a
    jump that the sampling caught half-way spreads over two intervals and is left linear
    through its middle sample."""
    values = values / _magnitude(values)  # (a difference of values near 1e308 overflows)
    change = np.abs(np.diff(values))
    floor = max(JUMP_SIGMAS * np.sqrt(2.0) * noise_level(values), 64 * np.finfo(float).eps)
    neighbours = np.maximum(np.r_[0.0, change[:-1]], np.r_[change[1:], 0.0])
    return change > np.maximum(2.0 * neighbours, floor)


def held_table(times: np.ndarray, values: np.ndarray, hold: str) -> tuple[np.ndarray, np.ndarray]:
    """A sampled input as the table signal the model interpolates linearly: each held
    interval (all of them for ``previous``, the :func:`jumps` for ``steps``, none for
    ``linear``) keeps its first sample's value up to one rounding step before the next
    sample, where it jumps."""
    held = {"linear": np.zeros(values.size - 1, bool), "previous": np.ones(values.size - 1, bool)}.get(hold)
    held = jumps(values) if held is None else held
    before = np.nextafter(times[1:], -np.inf)
    held &= before > times[:-1]
    k = np.flatnonzero(held)
    return np.insert(times, k + 1, before[k]), np.insert(values, k + 1, values[k])


def _table_signal(table: str, times: list, values: np.ndarray) -> dict[str, Any]:
    return {
        f"{table}.kind": "table",
        f"{table}.file": None,
        f"{table}.times": times,
        f"{table}.values": values.tolist(),
    }


# ------------------------------------------------------------------ a replay
@dataclass(frozen=True)
class Segment:
    """A stretch between two moves of the command: when the jack comes to rest [s from
    the record's start] and the error ``Com − XJ`` [m] at its end, measured and modelled
    (``nan`` where it does not rest)."""

    start: float
    end: float
    measured_rest: float
    model_rest: float
    measured_final_error: float
    model_final_error: float


@dataclass(frozen=True, eq=False)
class Replay:
    """A run of the model on a record: ``result`` (its traces on its grid), ``model``
    (its channels at the measured times), the RMS and largest error of each compared
    channel [SI] and the rest ``segments`` side by side."""

    record: Record
    result: Result
    model: dict[str, np.ndarray]
    rms: dict[str, float]
    max_error: dict[str, float]
    segments: list[Segment]

    @property
    def measurement(self) -> Measurement:
        return self.record.measurement

    @property
    def segments_note(self) -> str:
        """Why ``segments`` is empty (``""`` when it is not)."""
        if self.segments:
            return ""
        if "xj" not in self.measurement:
            return "no rest segments: the record has no measured jack position xj"
        command = self.record.command
        sigma = noise_level(self.measurement[command])
        return (
            f"no rest segments: the command {command!r} holds nowhere after a move for "
            f"{MIN_HOLD_SAMPLES} samples or more within ±{HOLD_SIGMAS:g}σ of its level "
            f"(σ = {sigma:.3g} m, its noise estimated from the record)"
        )

    def plot(self, path: str | Path | None = None):
        """The measured and modelled channels and their differences (a matplotlib
        Figure, saved to ``path`` when given, by its suffix)."""
        from .plotting import plot_replay, save_figure

        figure = plot_replay(self)
        if path is not None:
            save_figure(figure, path, self.result.header())
        return figure

    def table(self) -> tuple[list[str], list[list[str]]]:
        """The errors per channel: a header and rows (channel, unit, RMS, max)."""
        rows = [
            [name, TRACES[name][0], repr(self.rms[name]), repr(self.max_error[name])] for name in self.rms
        ]
        return ["channel", "unit", "rms", "max"], rows


def replay(
    scenario: Scenario | str | Path,
    measurement: Measurement | str | Path,
    overrides: Mapping[str, Any] | None = None,
    command: str = "com",
    load: str | None = None,
    hold: str | Mapping[str, str] = "steps",
    delay: float = 0.0,
) -> Replay:
    """Drive ``scenario`` with a measured record and compare it with what was measured.

    Parameters
    ----------
    scenario : Scenario, str or pathlib.Path
        The model, or a preset name or TOML path to load with ``overrides``.
    measurement : Measurement, str or pathlib.Path
        From :func:`read_measurement`, or a file to read.
    overrides : mapping, optional
        Dotted scenario keys, as for :func:`load_scenario`.
    command : str, optional
        The measured channel that is the command ``Com`` [m].
    load : str, optional
        The measured channel that is the external load ``FR`` [N]; by default ``fr``
        when the record has it, else the scenario's load.
    hold : str or mapping, optional
        How the inputs go between their samples (``HOLDS``; one for all, or one
        per channel): ``steps`` (default) holds them where they jump and interpolates
        them linearly elsewhere.
    delay : float, optional
        The inputs reach the model this long [s] after they were measured.

    Returns
    -------
    Replay
        The run, its channels at the measured times and the errors.
    """
    from .simulation import simulate

    if not isinstance(scenario, Scenario) or overrides:
        scenario = (
            load_scenario(scenario, overrides)
            if not isinstance(scenario, Scenario)
            else scenario.updated(overrides)
        )
    if not isinstance(measurement, Measurement):
        measurement = read_measurement(measurement)
    if load is None and "fr" in measurement and command != "fr":
        load = "fr"
    record = on_record(scenario, measurement, command, load, hold, delay)
    compared = record.comparable()
    if not compared:
        raise ScenarioError(
            f"measurement {measurement.path!r}: no measured channel to compare with the model "
            f"(it has {', '.join(measurement.channels)}; the model makes xj, dxj, xs, p12, qj, cor…)"
        )
    result = simulate(record.scenario)
    model = record.sampled(result, compared if "xj" in compared else [*compared, "xj"])
    errors = {name: model[name] - measurement[name] for name in compared}
    return Replay(
        record,
        result,
        model,
        {name: root_mean_square(e) for name, e in errors.items()},
        {name: float(np.max(np.abs(e))) for name, e in errors.items()},
        rest_segments(record.times, measurement[command], measurement["xj"], model["xj"])
        if "xj" in measurement
        else [],
    )


def root_mean_square(e: np.ndarray) -> float:
    """``√(mean(e²))``, as ``m·√(mean((e/m)²))`` with ``m = max|e|``: finite for every
    finite ``e`` (the square of an error beyond 1e154 overflows)."""
    largest = float(np.max(np.abs(e)))
    return largest * float(np.sqrt(np.mean((e / largest) ** 2))) if largest > 0 else 0.0


def rest_segments(t: np.ndarray, com: np.ndarray, measured: np.ndarray, model: np.ndarray) -> list[Segment]:
    """The holds of the command (:func:`command_holds`) that follow a move, and in each
    when the measured and the modelled jack come to rest: from then to the hold's end
    they stay within :data:`REST_FRACTION` of the move of where they end."""
    holds = command_holds(com)
    segments = []
    before = com[0]  # the command's level before the next move
    for a, b in holds:
        level = float(np.median(com[a : b + 1]))
        if a > 0:
            band = max(REST_FRACTION * abs(level - before), 1e-12)
            segments.append(
                Segment(
                    float(t[a]),
                    float(t[b]),
                    _rest_time(t[a : b + 1], measured[a : b + 1], band),
                    _rest_time(t[a : b + 1], model[a : b + 1], band),
                    float(com[b] - measured[b]),
                    float(com[b] - model[b]),
                )
            )
        before = level
    return segments


def command_holds(com: np.ndarray) -> list[tuple[int, int]]:
    """The holds of a sampled command, as the first and last sample of each: runs of
    :data:`MIN_HOLD_SAMPLES` or more samples of its running median
    (:func:`running_median`) whose changes from sample to sample stay within ``√2·nσ``
    and whose values within a band ``2·nσ`` wide, ``n =`` :data:`HOLD_SIGMAS` and ``σ``
    the command's noise (:func:`noise_level`); a clean command (``σ = 0``) holds where
    it does not change."""
    com = com / _magnitude(com)  # (a difference of values near 1e308 overflows)
    level = running_median(com)
    band = HOLD_SIGMAS * noise_level(com, level)
    still = np.abs(np.diff(level)) <= np.sqrt(2.0) * band  # still[i]: from sample i to i + 1
    edges = np.flatnonzero(np.diff(np.r_[0, still.astype(np.int8), 0]))
    return [
        (int(a), int(b))
        for a, b in zip(edges[::2], edges[1::2])  # still[a:b]: the samples a … b
        if b - a + 1 >= MIN_HOLD_SAMPLES and np.ptp(level[a : b + 1]) <= 2.0 * band
    ]


def running_median(x: np.ndarray) -> np.ndarray:
    """The median of each ``MIN_HOLD_SAMPLES + 1`` samples around each sample: it keeps
    a hold of :data:`MIN_HOLD_SAMPLES` and the edges of the moves where they are, and
    removes the excursions less than half as long (a spike, a quantised command's
    flicker between two levels)."""
    from scipy.ndimage import median_filter

    return median_filter(x, size=MIN_HOLD_SAMPLES + 1, mode="nearest")


def noise_level(x: np.ndarray, level: np.ndarray | None = None) -> float:
    """The σ of white noise on a sampled signal [its unit], from its second differences
    ``Δ²x``, which a ramp leaves at zero and a jump changes at two samples only: their
    variance is ``6σ²``, and their median absolute deviation (MAD) times 1.4826
    estimates their standard deviation robustly (Rousseeuw & Croux, J. Am. Stat. Assoc.
    88 (1993) 1273, doi:10.1080/01621459.1993.10476408). Where most of them are zero
    (a clean signal, or a quantised one that flickers now and then), the MAD is zero, or
    the rounding of the values: then their RMS where the running median ``level`` is flat (none for a clean
    signal, the flicker of a quantised one)."""
    if x.size < 3:
        return 0.0
    scale = _magnitude(x)  # σ of x/scale, then times scale: no difference overflows
    second = np.diff(x / scale, 2)
    deviation = float(np.median(np.abs(second - np.median(second))))
    if deviation > 64 * np.finfo(float).eps:  # beyond the rounding of x
        return scale * (1.4826 * deviation / np.sqrt(6.0))
    level = running_median(x) if level is None else level
    flat = (level[:-2] == level[1:-1]) & (level[1:-1] == level[2:])
    return scale * float(np.sqrt(np.mean(second[flat] ** 2) / 6.0)) if flat.any() else 0.0


def _magnitude(x: np.ndarray) -> float:
    """``max|x|``, or 1 for a signal of zeros."""
    largest = float(np.max(np.abs(x))) if x.size else 0.0
    return largest if largest > 0 else 1.0


def _rest_time(t: np.ndarray, x: np.ndarray, band: float) -> float:
    """The first time from which ``x`` stays within ``band`` of its last value (nan if
    only the last sample does)."""
    away = np.flatnonzero(np.abs(x - x[-1]) > band)
    first = away[-1] + 1 if away.size else 0
    return float(t[first]) if first < t.size - 1 else float("nan")
