"""Figures of a response in readable units (mm, mm/s, MPa, N), with a zoom on the rest
phase where the friction models part ways. matplotlib is imported only here."""

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ._io import write_atomically

MM, UM, MPA = 1e3, 1e6, 1e-6


def rest_phase_start(result) -> float:
    """Where the zoom begins [s]: when the jack's speed, past its peak, first falls
    below 5 % of that peak, i.e. just before the stop (or the slow creep) that
    distinguishes the friction models."""
    speed = np.abs(result.dxj)
    peak = int(np.argmax(speed))
    slow = np.flatnonzero(speed[peak:] < 0.05 * speed[peak])
    return result.t[peak + slow[0] if slow.size else -1]


def _label(result) -> str:
    return result.scenario.friction.model


def _zoom(result, values, start=None):
    keep = result.t >= (rest_phase_start(result) if start is None else start)
    return result.t[keep], values[keep]


def plot_response(result) -> Figure:
    """Com, XJ, DXJ, XS, P12, Fatt and FF against time (left), and the same quantities
    over the rest phase (right; the position as the error Com − XJ in µm)."""
    s = result.scenario
    panels = [
        ("position [mm]", {"Com": result.com * MM, "XJ": result.xj * MM}),
        ("DXJ [mm/s]", {"DXJ": result.dxj * MM}),
        ("XS [mm]", {"XS": result.xs * MM}),
        ("P12 [MPa]", {"P12": result.p12 * MPA}),
        ("force [N]", {"FF": result.ff, "Fatt": result.fatt}),
    ]
    zoom_panels = [("error Com − XJ [µm]", {"Com − XJ": result.err * UM}), *panels[1:]]
    figure = Figure(figsize=(12, 13), layout="constrained")
    axes = figure.subplots(len(panels), 2, sharex="col")
    for ax, (ylabel, curves) in zip(axes[:, 0], panels):
        for name, values in curves.items():
            ax.plot(result.t, values, "k--" if name == "Com" else "-", label=name)
        ax.set_ylabel(ylabel)
    for ax, (ylabel, curves) in zip(axes[:, 1], zoom_panels):
        for name, values in curves.items():
            ax.plot(*_zoom(result, values), label=name)
        ax.set_ylabel(ylabel)
    axes[0, 1].set_title("rest phase (zoom)")
    for ax in axes.flat:
        ax.grid(True, alpha=0.3)
        if len(ax.get_lines()) > 1:
            ax.legend()
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    figure.suptitle(
        f"{s.source}: friction model {s.friction.model}, dt = {s.solver.dt:g} s, "
        f"traces every {s.solver.output_dt:g} s"
    )
    return figure


def plot_result(result) -> Figure:
    """The figure of a result, by its scenario's kind."""
    if result.scenario.kind == "mechanism":
        return plot_mechanism(result)
    return plot_response(result)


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
        axes[2, 0].plot(result.t, result.channels[name], label={"force": "force", "fatt": "Fatt", "ff": "FF"}[name])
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
    figure.suptitle(
        f"{s.source}: friction bench, friction model {s.friction.model}, dt = {s.solver.dt:g} s"
    )
    return figure


def plot_comparison(cases: Mapping[str, Sequence]) -> Figure:
    """One row per case, the friction models overlaid: XJ, the rest-phase error and the
    rest-phase velocity. ``cases`` maps a title to the results to overlay; the first
    result of a case sets its zoom window."""
    figure = Figure(figsize=(14, 4.2 * len(cases)), layout="constrained")
    axes = np.atleast_2d(figure.subplots(len(cases), 3))
    for row, (title, results) in zip(axes, cases.items()):
        start = rest_phase_start(results[0])
        for result in results:
            row[0].plot(result.t, result.xj * MM, label=_label(result))
            row[1].plot(*_zoom(result, result.err * UM, start), label=_label(result))
            row[2].plot(*_zoom(result, result.dxj * MM, start), label=_label(result), lw=0.8)
        row[0].plot(results[0].t, results[0].com * MM, "k--", label="Com")
        row[0].set_ylabel("XJ [mm]")
        row[0].set_title(title)
        row[1].set_ylabel("error Com − XJ [µm]")
        row[1].set_title("rest phase (zoom)")
        row[2].set_ylabel("DXJ [mm/s]")
        row[2].set_title("rest phase (zoom)")
        row[0].legend()
        for ax in row:
            ax.grid(True, alpha=0.3)
            ax.set_xlabel("time [s]")
    return figure


def save_figure(figure: Figure, path: str | Path, provenance: str) -> Path:
    """Save ``figure`` as PNG, whole or not at all; ``provenance`` (ehsa version and the
    resolved scenario) goes into the PNG's text chunks and its first line on the canvas."""
    figure.text(0.995, 0.002, provenance.splitlines()[0], ha="right", va="bottom", fontsize=7)
    metadata = {"Software": provenance.splitlines()[0], "Description": provenance}
    return write_atomically(
        path, lambda tmp: figure.savefig(tmp, format="png", dpi=110, metadata=metadata)
    )
