"""Figures of a response in readable units (mm, mm/s, MPa, N), with a zoom on the rest
phase where the friction models part ways. matplotlib is imported only here."""

import math
import textwrap
import warnings
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import NullFormatter, ScalarFormatter

from ._io import write_atomically
from .errors import ScenarioError
from .scenario.tables import SOLVER_METHODS

MM, UM, MPA = 1e3, 1e6, 1e-6


def _label(result) -> str:
    return result.scenario.friction.model


def _zoom(result, values, start=None):
    keep = result.t >= (result.rest_phase_start if start is None else start)
    return result.t[keep], values[keep]


def plot_response(result) -> Figure:
    """Com, XJ, DXJ, XS, P12 (and P1, P2 of a compressible fluid), Fatt, FF and FR
    against time (left), the same over the rest phase (middle; the position as the error
    Com − XJ in µm), and, where the friction law chatters, a window of a few hundred
    output rows at the end that shows the per-step reversals (right). A dotted line
    marks ``rest_time``; FF is drawn wide and pale under Fatt, so both show where
    they are equal (at rest)."""
    s = result.scenario
    pressures = {"P12": result.p12 * MPA}
    if "p1" in result.channels:
        pressures.update(P1=result.p1 * MPA, P2=result.p2 * MPA)
    forces = {"FF": result.ff, "Fatt": result.fatt}
    if np.any(result.fr != 0.0):
        forces["FR"] = result.fr
    panels = [
        ("position [mm]", {"Com": result.com * MM, "XJ": result.xj * MM}),
        ("DXJ [mm/s]", {"DXJ": result.dxj * MM}),
        ("XS [mm]", {"XS": result.xs * MM}),
        ("pressure [MPa]", pressures),
        ("force [N]", forces),
    ]
    zoom_panels = [("error Com − XJ [µm]", {"Com − XJ": result.err * UM}), *panels[1:]]
    chattering = result.metrics["velocity_reversals"] > CHATTER_REVERSALS
    figure = Figure(figsize=(18 if chattering else 12, 13), layout="constrained")
    axes = figure.subplots(len(panels), 3 if chattering else 2, sharex="col")
    windows = [(result.t, None), (result.t, result.rest_phase_start)]
    if chattering:
        windows.append((result.t, result.t[max(result.t.size - CHATTER_WINDOW, 0)]))
    for column, (_, start) in enumerate(windows):
        for ax, (ylabel, curves) in zip(axes[:, column], panels if column == 0 else zoom_panels):
            for name, values in curves.items():
                t, y = (result.t, values) if start is None else _zoom(result, values, start)
                style = _CURVE_STYLE.get(name, {})
                if column == 2:
                    style = {**style, "marker": ".", "ms": 3}
                ax.plot(*_drawn(t, y), label=name, **style)
            ax.set_ylabel(ylabel)
            if result.metrics.get("rest_time") is not None and (
                start is None or start <= result.metrics["rest_time"]
            ):
                ax.axvline(
                    result.metrics["rest_time"],
                    color="0.4",
                    ls=":",
                    lw=1,
                    label="rest_time" if ax is axes[0, column] else None,
                )
    axes[0, 1].set_title("rest phase (zoom)")
    if chattering:
        every = s.solver.output_every
        aliased = (
            f"\nsampled every {every} steps, the step-by-step reversals alias: "
            "solver.output_dt = solver.dt shows them"
            if every > 1
            else ""
        )
        axes[0, 2].set_title(
            f"the last {min(CHATTER_WINDOW, result.t.size)} output rows "
            f"(every {s.solver.output_dt:g} s): {result.metrics['velocity_reversals']} "
            f"velocity reversals in the run{aliased}",
            fontsize=9,
        )
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1:
            ax.legend(fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    figure.suptitle(
        f"{s.source}: friction model {s.friction.model}, dt = {s.solver.dt:g} s, "
        f"traces every {s.solver.output_dt:g} s"
    )
    return figure


#: More velocity reversals than this make the response figure show a per-step window.
CHATTER_REVERSALS = 100
#: Output rows in that window.
CHATTER_WINDOW = 40
#: Most points a curve is drawn with; longer traces are drawn by their min–max envelope.
MAX_DRAWN = 200_000

_CURVE_STYLE = {
    "Com": {"color": "k", "ls": "--"},
    "FF": {"lw": 4, "alpha": 0.45},
    "Fatt": {"lw": 1},
}


def _drawn(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` as drawn: as it is up to :data:`MAX_DRAWN` points, else each bucket
    of consecutive samples by its minimum and maximum, so chattering keeps its band."""
    if t.size <= MAX_DRAWN:
        return t, y
    per = -(-t.size // (MAX_DRAWN // 2))
    whole = t.size // per * per
    buckets = y[:whole].reshape(-1, per)
    times = t[:whole].reshape(-1, per)[:, [0, -1]].ravel()
    envelope = np.column_stack([buckets.min(axis=1), buckets.max(axis=1)]).ravel()
    return np.append(times, t[whole:]), np.append(envelope, y[whole:])


def plot_result(result) -> Figure:
    """The figure of a result, by its scenario's kind."""
    with drawable("the response figure"):
        if not result.scenario.servo:
            return plot_mechanism(result)
        return plot_response(result)


@contextmanager
def drawable(what: str) -> Iterator[None]:
    """Draw in the block with numpy's and matplotlib's warnings silenced; values that
    matplotlib cannot scale (1e308 N…) are one ``ScenarioError`` naming ``what``."""
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")
        try:
            yield
        except (ValueError, OverflowError, np.linalg.LinAlgError) as error:
            if isinstance(error, ScenarioError):
                raise
            raise ScenarioError(
                f"{what} cannot be drawn: its values are beyond what matplotlib can "
                f"scale ({type(error).__name__}: {error})"
            ) from None


def plot_mechanism(result) -> Figure:
    """The friction bench: position, velocity and forces against time (left); friction
    against position and against the velocity relative to the belt, and the phase
    portrait (right)."""
    s = result.scenario
    relative = result.v - s.mechanism.belt_velocity
    figure = Figure(figsize=(12, 9), layout="constrained")
    axes = figure.subplots(3, 2)
    axes[0, 0].plot(result.t, result.x * MM)
    axes[0, 0].set_ylabel("x [mm]")
    axes[1, 0].plot(result.t, result.v * MM, label="v")
    if s.mechanism.belt_velocity:
        axes[1, 0].axhline(s.mechanism.belt_velocity * MM, color="k", ls="--", label="belt")
    axes[1, 0].set_ylabel("v [mm/s]")
    for name in ("force", "fatt", "ff"):
        axes[2, 0].plot(
            result.t, result.channels[name], label={"force": "force", "fatt": "Fatt", "ff": "FF"}[name]
        )
    axes[2, 0].set_ylabel("force [N]")
    for ax in axes[:, 0]:
        ax.set_xlabel("time [s]")
    axes[0, 1].plot(result.x * MM, result.ff)
    axes[0, 1].set_xlabel("x [mm]")
    axes[0, 1].set_ylabel("FF [N]")
    axes[1, 1].plot(relative * MM, result.ff)
    axes[1, 1].set_xlabel("v − belt [mm/s]")
    axes[1, 1].set_ylabel("FF [N]")
    axes[2, 1].plot(result.x * MM, result.v * MM)
    axes[2, 1].set_xlabel("x [mm]")
    axes[2, 1].set_ylabel("v [mm/s]")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1:
            ax.legend()
    figure.suptitle(f"{s.source}: friction bench, friction model {s.friction.model}, dt = {s.solver.dt:g} s")
    return figure


def plot_comparison(cases: Mapping[str, Sequence]) -> Figure:
    """One row per case, the friction models overlaid. ``cases`` maps a title to the
    results to overlay; the first result of a case sets its zoom window. A
    servomechanism row shows XJ, the rest-phase error and the rest-phase velocity; a
    bench row shows x, the velocity relative to the belt and the friction force."""
    figure = Figure(figsize=(14, 4.2 * len(cases)), layout="constrained")
    axes = np.atleast_2d(figure.subplots(len(cases), 3))
    for row, (title, results) in zip(axes, cases.items()):
        if not results[0].scenario.servo:
            _bench_comparison(row, results)
        else:
            _servo_comparison(row, results)
        row[0].set_title(title)
        row[0].legend()
        for ax in row:
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("time [s]")
    return figure


def _servo_comparison(row, results) -> None:
    start = results[0].rest_phase_start
    for result in results:
        row[0].plot(result.t, result.xj * MM, label=_label(result))
        row[1].plot(*_zoom(result, result.err * UM, start), label=_label(result))
        row[2].plot(*_zoom(result, result.dxj * MM, start), label=_label(result), lw=0.8)
    row[0].plot(results[0].t, results[0].com * MM, "k--", label="Com")
    row[0].set_ylabel("XJ [mm]")
    row[1].set_ylabel("error Com − XJ [µm]")
    row[1].set_title("rest phase (zoom)")
    row[2].set_ylabel("DXJ [mm/s]")
    row[2].set_title("rest phase (zoom)")


def _bench_comparison(row, results) -> None:
    for result in results:
        belt = result.scenario.mechanism.belt_velocity
        row[0].plot(result.t, result.x * MM, label=_label(result))
        row[1].plot(result.t, (result.v - belt) * MM, label=_label(result), lw=0.8)
        row[2].plot(result.t, result.ff, label=_label(result), lw=0.8)
    row[0].set_ylabel("x [mm]")
    row[1].set_ylabel("v − belt [mm/s]")
    row[2].set_ylabel("FF [N]")


def plot_convergence(rows, title: str) -> Figure:
    """Errors against the exact reference versus the step and versus CPU time, per
    model and method (log-log), with first- and second-order guides."""
    figure = Figure(figsize=(14, 4.5), layout="constrained")
    axes = figure.subplots(1, 3)
    for model, method in dict.fromkeys((r.model, r.method) for r in rows):
        mine = [r for r in rows if (r.model, r.method) == (model, method)]
        dt = np.array([r.dt for r in mine])
        position = np.array([r.deviation.position for r in mine])
        rest = np.array(
            [np.nan if r.deviation.rest_time in (None, np.inf) else r.deviation.rest_time for r in mine]
        )
        cpu = np.array([r.cpu_time for r in mine])
        label, style = f"{model}, {method}", "s--" if SOLVER_METHODS[method].in_step_events else "o-"
        (line,) = axes[0].loglog(dt, position, style, label=label)
        axes[1].loglog(dt, rest, style, color=line.get_color(), label=label)
        axes[2].loglog(np.maximum(cpu, 1e-6), position, style, color=line.get_color(), label=label)
    dt_all = np.array(sorted({r.dt for r in rows}))
    worst = max(r.deviation.position for r in rows if r.dt == dt_all[-1])
    for order, style in ((1, "k:"), (2, "k-.")):
        guide = worst * (dt_all / dt_all[-1]) ** order
        axes[0].loglog(dt_all, guide, style, label=("first" if order == 1 else "second") + " order")
    axes[2].xaxis.set_minor_formatter(NullFormatter())
    axes[0].set_xlabel("dt [s]")
    axes[0].set_ylabel("max |position − reference| [m]")
    axes[1].set_xlabel("dt [s]")
    axes[1].set_ylabel("|rest_time − reference| [s]")
    axes[2].set_xlabel("CPU time [s]")
    axes[2].set_ylabel("max |position − reference| [m]")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    figure.suptitle(title)
    return figure


def plot_friction_map(friction_map) -> Figure:
    """The steady friction–velocity curve with the static band at rest, and the
    hysteresis loops (friction against position and against velocity)."""
    figure = Figure(figsize=(12, 8.5), layout="constrained")
    axes = figure.subplots(2, 2)
    ax = axes[0, 0]
    ax.plot(friction_map.velocity * MM, friction_map.steady_force, label="steady state")
    if friction_map.static_force:
        ax.plot(
            [0, 0],
            [-friction_map.static_force, friction_map.static_force],
            "r-",
            lw=3,
            label="static band at v = 0",
        )
    ax.set_xlabel("v [mm/s]")
    ax.set_ylabel("FF [N]")
    ax.set_title("steady friction–velocity curve")
    amplitudes = sorted(friction_map.loops)
    for ax, amplitude in zip((axes[0, 1], axes[1, 0]), amplitudes[:2]):
        x, _, ff = friction_map.loops[amplitude]
        ax.plot(x * UM, ff)
        ax.set_xlabel("x [µm]")
        ax.set_ylabel("FF [N]")
        ax.set_title(
            f"loop, amplitude {amplitude * UM:.4g} µm: ∮FF dx = {friction_map.loop_energy(amplitude):.3g} J"
        )
    for amplitude in amplitudes:
        x, v, ff = friction_map.loops[amplitude]
        axes[1, 1].plot(v * MM, ff, label=f"{amplitude * UM:.4g} µm")
    axes[1, 1].set_xlabel("v [mm/s]")
    axes[1, 1].set_ylabel("FF [N]")
    axes[1, 1].set_title("friction against velocity under the loops")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1:
            ax.legend(fontsize=8)
    figure.suptitle(f"friction map: {friction_map.model}")
    return figure


def plot_valve_curves(curves) -> Figure:
    """The blocked-load pressure and no-load flow against the spool position, orifice
    and linearised, as in the paper's Fig. 4."""
    figure = Figure(figsize=(12, 4.8), layout="constrained")
    left, right = figure.subplots(1, 2)
    left.plot(curves.xs * MM, curves.orifice_pressure * MPA, "r", label="orifice")
    left.plot(curves.xs * MM, curves.linear_pressure * MPA, "k", label="linear, GP")
    left.set_ylabel("DePC, blocked load [MPa]")
    left.set_title(f"pressure gain at null {curves.null_pressure_gain:.4g} Pa/m")
    right.plot(curves.xs * MM, curves.orifice_flow * 6e4, "r", label="orifice")
    right.plot(curves.xs * MM, curves.linear_flow * 6e4, "k", label="linear, GQ")
    right.set_ylabel("QJ, no load [L/min]")
    right.set_title(f"flow gain at null {curves.null_flow_gain:.4g} m²/s")
    for ax in (left, right):
        ax.set_xlabel("XS [mm]")
        ax.grid(True, alpha=0.3)
        ax.legend()
    figure.suptitle("servovalve characteristic (paper Fig. 4)")
    return figure


def plot_bode(bode, title: str) -> Figure:
    """Gain [dB] and phase [deg] of XJ/Com: the nonlinear sweep beside the linearised
    model, with the −3 dB bandwidths marked."""
    figure = Figure(figsize=(9, 7.5), layout="constrained")
    gain, phase = figure.subplots(2, 1, sharex=True)
    label = f"nonlinear, amplitude {bode.amplitude * MM:g} mm"
    gain.semilogx(bode.frequency, bode.db(bode.gain), "o-", label=label)
    gain.semilogx(bode.dense_frequency, bode.db(bode.dense_gain), "k--", label="linearised")
    phase.semilogx(bode.frequency, bode.phase, "o-", label=label)
    phase.semilogx(bode.dense_frequency, bode.dense_phase, "k--", label="linearised")
    for linear, colour in ((False, "C0"), (True, "k")):
        band = bode.bandwidth(linear)
        if band:
            gain.axvline(
                band,
                color=colour,
                ls=":",
                lw=1,
                label=f"{'linearised' if linear else 'nonlinear'} −3 dB: {band:.4g} Hz",
            )
    gain.axhline(bode.db(bode.gain)[0] - 3, color="grey", lw=0.8)
    gain.set_ylabel("|XJ/Com| [dB]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel("frequency [Hz]")
    for ax in (gain, phase):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    figure.suptitle(title)
    return figure


#: How a channel is drawn: its factor from SI and the unit then shown.
CHANNEL_UNITS = {
    "com": (MM, "mm"),
    "xj": (MM, "mm"),
    "xs": (MM, "mm"),
    "dxj": (MM, "mm/s"),
    "p12": (MPA, "MPa"),
    "p1": (MPA, "MPa"),
    "p2": (MPA, "MPa"),
    "qj": (6e4, "L/min"),
    "cor": (1e3, "mA"),
    "fr": (1.0, "N"),
    "fatt": (1.0, "N"),
    "ff": (1.0, "N"),
}


#: How a channel's error is drawn (positions in µm, the rest as the channel).
ERROR_UNITS = {**CHANNEL_UNITS, "com": (UM, "µm"), "xj": (UM, "µm"), "xs": (UM, "µm")}


def plot_replay(replay) -> Figure:
    """Each compared channel, measured and modelled (left), and the model's error
    (right), against the record's time; the command beside the position."""
    names = list(replay.rms)
    t = replay.record.times
    figure = Figure(figsize=(11, 2.4 * len(names) + 0.6), layout="constrained")
    axes = figure.subplots(len(names), 2, squeeze=False, sharex=True)
    for (left, right), name in zip(axes, names):
        factor, unit = CHANNEL_UNITS[name]
        measured = replay.measurement[name]
        left.plot(*_drawn(t, measured * factor), color="0.55", lw=2.2, label="measured")
        left.plot(*_drawn(t, replay.model[name] * factor), color="C0", lw=1.0, label="model")
        if name == "xj":
            command = replay.measurement[replay.record.command]
            left.plot(*_drawn(t, command * factor), color="C3", lw=0.8, ls="--", label="command")
        left.set_ylabel(f"{name} [{unit}]")
        left.legend(fontsize=7, loc="best")
        factor, unit = ERROR_UNITS[name]
        right.plot(*_drawn(t, (replay.model[name] - measured) * factor), color="C1", lw=0.9)
        right.axhline(0.0, color="0.7", lw=0.6)
        right.set_ylabel(f"model − measured [{unit}]")
        right.set_title(
            f"RMS {replay.rms[name] * factor:.3g} {unit}, max {replay.max_error[name] * factor:.3g} {unit}",
            fontsize=8,
        )
    for ax in axes[-1]:
        ax.set_xlabel("t [s] from the record's start")
    figure.suptitle(
        f"replay of {Path(replay.measurement.path).name} ({replay.result.scenario.source})", fontsize=10
    )
    return figure


def plot_identification(fit) -> Figure:
    """Each output, measured, from the start and fitted (left), and the fitted
    residuals in units of the stated σ with the ±2σ band (right); a row per output of
    each record where the fit has several; a held-out window shaded."""
    names = list(fit.fit.spec.outputs)
    rows = [(k, record, name) for k, record in enumerate(fit.records, 1) for name in names]
    several = len(fit.records) > 1
    validation = fit.fit.spec.validation
    window = None if validation is None or validation.window is None else validation.window
    figure = Figure(figsize=(11, 2.4 * len(rows) + 0.9), layout="constrained")
    axes = figure.subplots(len(rows), 2, squeeze=False, sharex=not several)
    for (left, right), (k, record, name) in zip(axes, rows):
        factor, unit = CHANNEL_UNITS[name]
        sigma = fit.fit.spec.outputs[name]
        t = record.record.times
        measured = record.record.measurement[name]
        fitted = record.output(name)
        left.plot(*_drawn(t, measured * factor), color="0.55", lw=2.2, label="measured")
        if record.start_result is not None:
            start = record.output(name, start=True)
            left.plot(*_drawn(t, start * factor), color="C3", lw=0.8, ls="--", label="start")
        left.plot(*_drawn(t, fitted * factor), color="C0", lw=1.0, label="fitted")
        where = f" (record {k})" if several else ""
        left.set_ylabel(f"{name} [{unit}]{where}")
        left.legend(fontsize=7, loc="best")
        right.plot(*_drawn(t, (fitted - measured) / sigma), color="C1", lw=0.7)
        for level in (-2.0, 2.0):
            right.axhline(level, color="0.6", lw=0.6, ls=":")
        right.set_ylabel(f"{name} residual [σ = {sigma:.3g}]")
        if several and name == names[0]:
            left.set_title(record.record.measurement.path, fontsize=8, loc="left")
        if window is not None:
            for ax in (left, right):
                ax.axvspan(*(np.array(window) - record.record.measurement.t[0]), color="0.9", zorder=0)
    for ax in axes[-1]:
        ax.set_xlabel("t [s] from the record's start")
    values = ", ".join(
        f"{key.rpartition('.')[2]} = {e.value:.5g} ± {e.std:.2g}{'' if e.identifiable else ' (?)'}"
        for key, e in fit.parameters.items()
    )
    verdict = "converged" if fit.converged else "NOT converged"
    verdict += ", model adequate" if fit.quality.adequate else ", model INADEQUATE"
    if window is not None:
        verdict += f" (shaded: {fit.quality.held_out})"
    lines = textwrap.wrap(values, 150)  # many parameters (a joint fit's offsets) on several lines
    figure.suptitle("\n".join([*lines, f"χ²/N = {fit.chi2_per_point:.3g}, {verdict}"]), fontsize=9)
    return figure


def plot_diagnosis(found, chi2_limit: float) -> Figure:
    """Each output's residuals in units of its σ for the healthy model and the model the
    verdict rests on (left), and every model's χ²/N against the adequacy limit
    ``chi2_limit`` (right)."""
    spec = found.fit.spec
    names = list(spec.outputs)
    healthy, chosen = found.models[0], found._model
    figure = Figure(figsize=(11, 2.2 * len(names) + 1.0), layout="constrained")
    grid = figure.add_gridspec(len(names), 3)
    for k, name in enumerate(names):
        ax = figure.add_subplot(grid[k, :2])
        sigma = spec.outputs[name]
        t = found.record.t - found.record.t[0]
        for model, color in [(healthy, "C3")] + ([(chosen, "C0")] if chosen is not healthy else []):
            residual = (model.outputs[name] - found.record[name]) / sigma
            ax.plot(*_drawn(t, residual), color=color, lw=0.7, label=model.name)
        for level in (-2.0, 2.0):
            ax.axhline(level, color="0.6", lw=0.6, ls=":")
        ax.set_ylabel(f"{name} residual [σ = {sigma:.3g}]")
        ax.legend(fontsize=7, loc="best")
    ax.set_xlabel("t [s] from the record's start")
    bars = figure.add_subplot(grid[:, 2])
    labels = [m.name.replace("degradation.", "") for m in found.models]
    values = [m.chi2_per_point for m in found.models]
    bars.barh(range(len(values)), values, color=["C0" if m.adequate else "0.6" for m in found.models])
    bars.set_yticks(range(len(values)), labels, fontsize=7)
    bars.set_xscale("log")
    bars.axvline(chi2_limit, color="C3", lw=0.8, ls="--")
    bars.set_xlabel("χ²/N (blue: adequate)")
    bars.invert_yaxis()
    figure.suptitle(f"diagnosis: {found.verdict} — {found.explanation[:140]}", fontsize=9)
    return figure


def axis_label(table, name: str) -> str:
    """A swept parameter's or metric's name with its unit: ``final_error [m]``."""
    from .metrics import METRICS
    from .scenario import key_unit

    unit = METRICS[name].unit if name in METRICS else key_unit(table.kind, name)
    return f"{name} [{unit}]" if unit else name


#: The units the sweep report draws a quantity in, by its SI unit: each with its factor,
#: from the largest; the first in which the largest value is at least 1 (else the last).
#: Positions and errors in mm or µm, times in s, ms or µs, as ehsa's other outputs.
REPORT_UNITS = {
    "m": (("mm", 1e3), ("µm", 1e6)),
    "s": (("s", 1.0), ("ms", 1e3), ("µs", 1e6)),
    "m/s": (("mm/s", 1e3),),
    "Pa": (("MPa", 1e-6),),
}


def in_report_units(table, name: str, values: np.ndarray) -> tuple[np.ndarray, str]:
    """``values`` of a swept parameter or metric [SI] in the unit the sweep report draws
    it in (:data:`REPORT_UNITS`), and the axis label with that unit, ``final_error [µm]``."""
    si = axis_label(table, name).removeprefix(name).strip(" []")
    finite = np.abs(values[np.isfinite(values)])
    largest = finite.max() if finite.size else 0.0
    units = REPORT_UNITS.get(si, ((si, 1.0),))
    unit, factor = next(((u, f) for u, f in units if largest * f >= 1), units[-1])
    return values * factor, f"{name} [{unit}]" if unit else name


def _plain_numbers(*axes) -> None:
    """Tick labels of each axis (``ax.xaxis``…) that read as values: no offset added to
    them (``1e−6+2.223e−2``)."""
    for axis in axes:
        formatter = axis.get_major_formatter()
        if isinstance(formatter, ScalarFormatter):
            formatter.set_useOffset(False)


def varying_metrics(table) -> tuple[list[str], dict[str, float]]:
    """The kept metrics that vary over the ok runs, and the constant ones with their
    value (left out of the plots, named in their title)."""
    varying, constant = [], {}
    for metric in table.metrics:
        values = table.numeric(metric)
        finite = values[np.isfinite(values)]
        if finite.size and np.all(finite == finite[0]) and finite.size == values.size:
            constant[metric] = float(finite[0])
        elif finite.size:
            varying.append(metric)
    return varying, constant


def _grid(figure: Figure, count: int, width: float = 4.2, height: float = 3.4):
    """``count`` axes in a near-square grid, the figure sized to hold them."""
    columns = max(1, math.ceil(math.sqrt(count)))
    rows = max(1, math.ceil(count / columns))
    figure.set_size_inches(width * columns, height * rows + 0.6)
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False)).ravel()
    for spare in axes[count:]:
        spare.set_visible(False)
    return axes[:count]


def _constant_note(figure: Figure, constant: dict[str, float]) -> None:
    if constant:
        figure.suptitle(
            "constant over the runs: " + ", ".join(f"{k} = {v:.6g}" for k, v in constant.items()), fontsize=9
        )


def plot_sweep_histograms(table) -> Figure:
    """One histogram per kept metric that varies, over the successful runs that have a
    value, in a near-square grid; the constant metrics are named in the title."""
    metrics, constant = varying_metrics(table)
    figure = Figure(layout="constrained")
    for ax, metric in zip(_grid(figure, max(len(metrics), 1)), metrics):
        values = table.numeric(metric)
        finite, label = in_report_units(table, metric, values[np.isfinite(values)])
        ax.hist(finite, bins=30)
        ax.set_title(f"{finite.size} of {table.ok.size} runs have a value", fontsize=9)
        ax.set_xlabel(label)
        ax.set_ylabel("runs")
        ax.grid(True, alpha=0.3)
        _plain_numbers(ax.xaxis, ax.yaxis)
    _constant_note(figure, constant)
    return figure


def plot_sweep_scatter(table) -> Figure:
    """Each varying kept metric against each numeric swept parameter, with units."""
    parameters = [p for p in table.parameters if table.is_numeric(p)]
    metrics, constant = varying_metrics(table)
    figure = Figure(
        figsize=(3.8 * max(len(parameters), 1), 3.2 * max(len(metrics), 1) + 0.6), layout="constrained"
    )
    axes = np.atleast_2d(figure.subplots(max(len(metrics), 1), max(len(parameters), 1), squeeze=False))
    for i, metric in enumerate(metrics):
        for j, parameter in enumerate(parameters):
            ax = axes[i, j]
            xs, xlabel = in_report_units(table, parameter, table.numeric(parameter))
            ys, ylabel = in_report_units(table, metric, table.numeric(metric))
            ax.plot(xs, ys, ".", ms=3)
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            _plain_numbers(ax.xaxis, ax.yaxis)
    _constant_note(figure, constant)
    return figure


def plot_sweep_map(table, metric: str, x: str, y: str) -> Figure:
    """``metric`` over the plane of two swept parameters: where they form a full grid
    (of at most 60 × 60 points), one cell per grid point coloured by the mean over its
    runs (marked "none" where no run has the metric); otherwise each run a coloured
    point (an open grey one where the run has no value: no rest, say, or invalid)."""
    (xs, xlabel), (ys, ylabel), (values, label) = (
        in_report_units(table, name, table.numeric(name, every_run=True)) for name in (x, y, metric)
    )
    grid_x, grid_y = np.unique(xs), np.unique(ys)
    full_grid = len(set(zip(xs, ys))) == grid_x.size * grid_y.size and max(grid_x.size, grid_y.size) <= 60
    figure = Figure(figsize=(7, 5.5), layout="constrained")
    ax = figure.subplots()
    if full_grid:
        means = grid_means(xs, ys, values, grid_x, grid_y)
        colours = ax.pcolormesh(means, cmap="viridis")
        ax.set_xticks(np.arange(grid_x.size) + 0.5, distinct_labels(grid_x))
        ax.set_yticks(np.arange(grid_y.size) + 0.5, distinct_labels(grid_y))
        if means.size <= 100:
            for i, j in np.ndindex(means.shape):
                text = f"{means[i, j]:.3g}" if np.isfinite(means[i, j]) else "none"
                ax.text(
                    j + 0.5,
                    i + 0.5,
                    text,
                    ha="center",
                    va="center",
                    fontsize=7,
                    color="white" if np.isfinite(means[i, j]) else "0.4",
                )
        ax.set_title(f"{metric}: mean over each grid point's runs")
    else:
        colours = ax.scatter(xs, ys, c=values, s=30, cmap="viridis")
        missing = ~np.isfinite(values)
        if missing.any():
            ax.scatter(
                xs[missing], ys[missing], s=30, facecolors="none", edgecolors="0.6", label=f"no {metric}"
            )
            ax.legend(loc="best")
        ax.grid(True, alpha=0.3)
        _plain_numbers(ax.xaxis, ax.yaxis)
    bar = figure.colorbar(colours, ax=ax, label=label)
    _plain_numbers(bar.long_axis)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    return figure


def distinct_labels(values: np.ndarray) -> list[str]:
    """Labels of distinct ``values`` with the fewest significant digits (at least 4)
    that tell each from the others: 1999.8, 2000, 2000.2, not 2000 thrice."""
    for digits in range(4, 18):
        labels = [f"{v:.{digits}g}" for v in values]
        if len(set(labels)) == len(labels):
            return labels
    return labels


def grid_means(xs, ys, values, grid_x, grid_y) -> np.ndarray:
    """The mean of ``values`` at each grid point ``(grid_x[j], grid_y[i])`` over its runs'
    finite values, as ``[i, j]``; NaN where there are none."""
    means = np.full((grid_y.size, grid_x.size), np.nan)
    for i, j in np.ndindex(means.shape):
        cell = values[(ys == grid_y[i]) & (xs == grid_x[j]) & np.isfinite(values)]
        if cell.size:
            means[i, j] = cell.mean()
    return means


#: The figure formats, by file suffix, and the metadata keys that carry the provenance.
FIGURE_FORMATS = {
    "png": ("Software", "Description"),
    "pdf": ("Creator", "Subject"),
    "svg": ("Creator", "Description"),
}


def figure_format(path: str | Path) -> str:
    """The format a figure path's suffix names; ``ScenarioError`` for any other."""
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in FIGURE_FORMATS:
        raise ScenarioError(
            f"path = {str(path)!r}: a figure is saved as "
            f"{', '.join('.' + f for f in FIGURE_FORMATS)} (by its suffix)",
            "path",
        )
    return suffix


def save_figure(figure: Figure, path: str | Path, provenance: str) -> Path:
    """Save ``figure`` in the format of its suffix (:data:`FIGURE_FORMATS`), whole or
    not at all (:func:`figure_writer`)."""
    return write_atomically(path, figure_writer(figure, provenance, path))


def figure_writer(figure: Figure, provenance: str, path: str | Path = "figure.png") -> Callable[[Path], None]:
    """What writes ``figure`` to a temporary file in the format of ``path``'s suffix:
    ``provenance`` (ehsa version and the resolved scenario) goes into the file's
    metadata and its first line into a footer below the axes."""
    kind = figure_format(path)
    first = provenance.splitlines()[0]
    footer = 0.22 / figure.get_figheight()  # a 7-point line, in figure heights
    engine = figure.get_layout_engine()
    if engine is not None and hasattr(engine, "set"):
        engine.set(rect=(0, footer, 1, 1 - footer))
    figure.text(0.995, 0.25 * footer, first, ha="right", va="bottom", fontsize=7)
    software, description = FIGURE_FORMATS[kind]
    metadata = {software: first, description: provenance}

    def draw(tmp: Path) -> None:
        with drawable(f"the figure {str(path)!r}"):
            figure.savefig(tmp, format=kind, dpi=110, metadata=metadata)

    return draw
