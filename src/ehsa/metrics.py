"""The metrics of a run, each defined once: its unit, its meaning, the scenario kinds
that report it and how it comes out of the stepping core's summary.

The core computes every metric on every step (docs: theory/stepping), whatever the trace sampling,
into a summary of step indices and values (``ehsa.core.stepping.SERVO_SUMMARY``,
``MECHANISM_SUMMARY``); :func:`from_summary` turns it into the metrics by these
definitions. ``Result.metrics``, the sweep tables, the command line and the reports all
read their names and units here.
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

#: The settling band of ``settling_time``: a fraction of the way to the final command.
SETTLING_BAND = 0.02


def _time(field: str) -> Callable:
    """A step index of the summary as a time [s] (None: -1, it never happened)."""
    return lambda s, dt, steps: int(s[field]) * dt if s[field] >= 0 else None


def _value(field: str) -> Callable:
    return lambda s, dt, steps: float(s[field])


def _count(field: str) -> Callable:
    return lambda s, dt, steps: int(s[field])


def _rise(s, dt, steps):
    moved = s["rise_start_step"] >= 0 and s["rise_end_step"] >= 0
    return (s["rise_end_step"] - s["rise_start_step"]) * dt if moved else None


def _overshoot(s, dt, steps):
    return float(s["overshoot"]) if s["rise_start_step"] >= 0 else None


def _settling(s, dt, steps):
    settled = s["rise_start_step"] >= 0 and s["settling_step"] <= steps
    return int(s["settling_step"]) * dt if settled else None


@dataclass(frozen=True)
class Metric:
    """A metric: its SI ``unit``, its ``description``, the scenario ``kinds`` that
    report it, whether it counts (``integer``), ``read(summary, dt, steps)``, how it
    comes out of the core's summary (None: from the traces), and whether it describes a
    step response (``step_response``: None for a command that does not make one move
    to a final value, such as a sine)."""

    unit: str
    description: str
    kinds: tuple[str, ...]
    read: Callable | None = None
    integer: bool = False
    step_response: bool = False


SERVO, BENCH, BOTH = ("ehsa",), ("mechanism",), ("ehsa", "mechanism")

#: Every metric, in the order results list them (the bench's velocity is the one
#: relative to its belt).
METRICS: dict[str, Metric] = {
    "final_error": Metric("m", "Com − XJ at the last step", SERVO, _value("final_error")),
    "final_position": Metric("m", "bench mass position at the last step", BENCH),
    "error_sign_change_time": Metric(
        "s", "first time the position error changes sign (None: never)", SERVO, _time("sign_change_step")
    ),
    "rest_time": Metric(
        "s",
        "start of the final run of zero velocity, exactly (None: moving at the end)",
        BOTH,
        _time("rest_step"),
    ),
    "velocity_reversals": Metric(
        "-",
        "changes of the direction of motion: a velocity of the sign opposite to the last "
        "non-zero one, straight across zero or after a stop",
        BOTH,
        _count("reversals"),
        integer=True,
    ),
    "friction_work": Metric(
        "J",
        "Σ FF·v·dt, the energy friction dissipates; never negative for the laws without memory",
        BOTH,
        _value("friction_work"),
    ),
    "rise_time": Metric(
        "s",
        "from 10 % to 90 % of the way from XJ(0) to the final command (None: no way to go, "
        "or a command that is not one move)",
        SERVO,
        _rise,
        step_response=True,
    ),
    "overshoot": Metric(
        "-",
        "the largest excursion beyond the final command, a fraction of the way (None: as rise_time)",
        SERVO,
        _overshoot,
        step_response=True,
    ),
    "settling_time": Metric(
        "s",
        f"from when XJ stays within {SETTLING_BAND:.0%} of the way around the final command "
        "(None: never, or as rise_time)",
        SERVO,
        _settling,
        step_response=True,
    ),
    "peak_velocity": Metric(
        "m/s", "the largest |DXJ|: the no-load velocity of a saturated step", SERVO, _value("peak_velocity")
    ),
    "steps": Metric(
        "-",
        "integration steps N = duration/dt (the event reference: its accepted steps)",
        BOTH,
        lambda s, dt, steps: steps,
        integer=True,
    ),
}

#: The metrics of each scenario kind, in order.
KIND_METRICS: dict[str, tuple[str, ...]] = {
    kind: tuple(name for name, metric in METRICS.items() if kind in metric.kinds) for kind in BOTH
}

#: The metrics that count (whole numbers); the others are floats, or None where the
#: event they time never happens.
INTEGER_METRICS = {name for name, metric in METRICS.items() if metric.integer}


def from_summary(
    kind: str,
    names: tuple[str, ...],
    summary,
    dt: float,
    steps: int,
    traced: Mapping[str, Any] | None = None,
    one_move: bool = True,
) -> dict[str, Any]:
    """The metrics of a ``kind`` run from the core's summary (its values in the order of
    ``names``), its step ``dt`` [s] and its ``steps``; ``traced`` holds the metrics
    that come from the traces (the bench's final position); ``one_move``: whether the
    command makes one move, without which the step-response metrics are None."""
    values = dict(zip(names, (float(x) for x in summary)))
    metrics = {}
    for name in KIND_METRICS[kind]:
        metric = METRICS[name]
        if metric.step_response and not one_move:
            metrics[name] = None
        else:
            metrics[name] = (traced or {})[name] if metric.read is None else metric.read(values, dt, steps)
    return metrics


def ordered(kind: str, values: Mapping[str, Any]) -> dict[str, Any]:
    """``values`` as a ``kind`` run's metrics: every one of them, in their order."""
    return {name: values[name] for name in KIND_METRICS[kind]}


def step_response(
    final_command: float, t: np.ndarray, xj: np.ndarray, dxj: np.ndarray, one_move: bool = True
) -> dict:
    """``rise_time``, ``overshoot``, ``settling_time`` and ``peak_velocity`` of sampled
    traces, by the definitions the core applies on every step: the way runs from
    ``XJ(0)`` to ``final_command``; the first three need a way to go and a command that
    makes ``one_move``."""
    peak = float(np.max(np.abs(dxj)))
    way = float(final_command - xj[0])
    if not abs(way) * np.finfo(float).max > 1.0 or not one_move:  # no way, or one its reciprocal overflows
        return {"rise_time": None, "overshoot": None, "settling_time": None, "peak_velocity": peak}
    covered = (xj - xj[0]) / way
    low, high = np.flatnonzero(covered >= 0.1), np.flatnonzero(covered >= 0.9)
    outside = np.flatnonzero(np.abs(xj - xj[0] - way) > SETTLING_BAND * abs(way))
    settles = outside.size == 0 or outside[-1] < t.size - 1
    return {
        "rise_time": float(t[high[0]] - t[low[0]]) if high.size else None,
        "overshoot": max(float(np.max(covered)) - 1.0, 0.0),
        "settling_time": (float(t[outside[-1] + 1]) if outside.size else 0.0) if settles else None,
        "peak_velocity": peak,
    }
