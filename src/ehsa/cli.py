"""The ``ehsa`` command line. Bad input exits non-zero with one line on stderr."""

import math
import sys
import warnings
from pathlib import Path
from typing import Annotated

import typer

from .errors import ScenarioError

app = typer.Typer(
    help="ehsa: electro-hydraulic servo-actuator simulator with dry friction.",
    add_completion=False,
    invoke_without_command=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

ScenarioArg = Annotated[str, typer.Argument(help="preset name (see `ehsa presets`) or TOML file")]
SetOption = Annotated[
    list[str] | None,
    typer.Option("--set", metavar="KEY=VALUE", help="override a key, e.g. solver.dt=5e-7"),
]


def _overrides(assignments: list[str] | None) -> dict:
    from .scenario import parse_override

    return dict(parse_override(a) for a in assignments or [])


def _print_version(asked: bool) -> None:
    if asked:
        from . import __version__

        typer.echo(f"ehsa {__version__}")
        raise typer.Exit()


@app.callback()
def _overview(
    context: typer.Context,
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="print ehsa's version and exit"
        ),
    ] = False,
) -> None:
    if context.invoked_subcommand is None:
        typer.echo(context.get_help())


@app.command("presets")
def presets_command() -> None:
    """List the built-in scenarios."""
    from .scenario.files import preset_description, presets

    for name in presets():
        typer.echo(f"{name:12s} {preset_description(name)}")


@app.command()
def show(scenario: ScenarioArg, set_: SetOption = None) -> None:
    """Print the resolved scenario as TOML, each key with its symbol, unit, allowed
    range and meaning in a comment."""
    from .scenario import load_scenario
    from .scenario.describe import commented_toml

    typer.echo(commented_toml(load_scenario(scenario, _overrides(set_))), nl=False)


@app.command()
def keys(
    table: Annotated[str | None, typer.Argument(help="one table, e.g. friction")] = None,
    kind: Annotated[str, typer.Option(help="scenario kind: ehsa or mechanism")] = "ehsa",
) -> None:
    """List every scenario key: symbol, unit, default, allowed values and meaning."""
    from .scenario import SCENARIO_KINDS
    from .scenario.describe import key_infos

    if kind not in SCENARIO_KINDS:
        raise ScenarioError(f"--kind = {kind!r}: must be one of {', '.join(map(repr, SCENARIO_KINDS))}")
    infos = key_infos(kind, table)
    if not infos:
        tables = sorted({info.key.partition(".")[0] for info in key_infos(kind)})
        raise ScenarioError(
            f"table {table!r}: not a table of a {kind!r} scenario (tables: {', '.join(tables)})"
        )
    _print_table(
        ["key", "symbol", "default", "unit", "allowed", "meaning"],
        [
            [
                i.key,
                i.symbol,
                "–" if i.default is None else str(i.default),
                i.unit,
                i.allowed.replace("`", "'"),
                i.description,
            ]
            for i in infos
        ],
        numbers=False,
    )


@app.command()
def run(
    scenario: ScenarioArg,
    set_: SetOption = None,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("results"),
) -> None:
    """Simulate a scenario: print its metrics, write traces (CSV, with its metadata in
    a .json beside it) and a figure (PNG)."""
    from ._io import check_writable_folder
    from .metrics import METRICS
    from .result import sidecar
    from .scenario import load_scenario
    from .simulation import simulate

    resolved = load_scenario(scenario, _overrides(set_))
    check_writable_folder(out)  # before the work, not after it
    result = simulate(resolved)
    stem = Path(scenario).stem
    typer.echo(f"{'metric':24s} {'value':>14s}  unit")
    for name, value in result.metrics.items():
        shown = "none" if value is None else f"{value:.6g}"
        typer.echo(f"{name:24s} {shown:>14s}  {METRICS[name].unit}")
    csv, png = out / f"{stem}.csv", out / f"{stem}.png"
    result.plot(png)  # first: a figure that cannot be drawn leaves no half of the outputs
    result.to_csv(csv)
    typer.echo(f"wrote {csv}, {sidecar(csv)} and {png}")


@app.command("export-fmu")
def export_fmu(
    scenario: ScenarioArg,
    set_: SetOption = None,
    out: Annotated[Path, typer.Option(help="the FMU file to write (.fmu)")] = Path("ehsa.fmu"),
) -> None:
    """Write the scenario as an FMI 2.0 co-simulation FMU: inputs com [m] and fr [N],
    the traces' channels out, every numeric key a parameter (needs ehsa[fmu])."""
    from ._io import check_writable_folder
    from .fmu import export_fmu as export
    from .scenario import load_scenario

    resolved = load_scenario(scenario, _overrides(set_))
    check_writable_folder(out.parent if str(out.parent) else Path("."))
    typer.echo(f"wrote {export(resolved, out)}")


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("reproduction"),
    set_: SetOption = None,
) -> None:
    """Reproduce the paper's Figures 10-15 and the load-sensitive case, with a report."""
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
    )

    from ._io import check_writable_folder
    from .reproduce import CASES, compile_notice
    from .reproduce import reproduce as run_cases

    overrides = _overrides(set_)
    check_writable_folder(out)
    console = Console(stderr=True)  # progress on stderr, shown only to a terminal
    columns = (
        SpinnerColumn(),
        TextColumn("{task.description:40s}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    )
    with Progress(*columns, transient=True, console=console, disable=not console.is_terminal) as bar:
        task = bar.add_task("reproduce", total=None)

        def show(done: int, total: int, stage: str) -> None:
            bar.update(task, completed=done, total=total, description=stage, refresh=True)

        def say() -> None:  # above the bar, or a line of its own without a terminal
            console.print(
                "compiling ehsa's core for this machine, once: a minute or two on two cores; "
                "later runs load it from numba's cache",
                markup=False,
                highlight=False,
                soft_wrap=True,
            )

        with compile_notice(say):
            results = run_cases(out, overrides, show)
    for case in CASES:
        m = results[case.preset].metrics
        rest = "none" if m["rest_time"] is None else f"{m['rest_time']:.5f} s"
        typer.echo(
            f"{case.preset:10s} {case.figure:8s} rest {rest:>10s}  final error "
            f"{m['final_error'] * 1e6:8.3f} µm  reversals {m['velocity_reversals']}"
        )
    typer.echo(f"wrote the figures and {out / 'report.md'}")


ModelsOption = Annotated[
    str | None, typer.Option(help="comma-separated friction models, e.g. stick-slip,karnopp")
]
OutOption = Annotated[Path, typer.Option(help="output folder")]


def _print_table(header: list[str], rows: list[list[str]], numbers: bool = True) -> None:
    """Columns padded to their widest cell: the first left-aligned, the others right-
    aligned (numbers) or left-aligned (text)."""
    widths = [max(len(h), *(len(r[j]) for r in rows)) for j, h in enumerate(header)]
    for line in [header, *rows]:
        typer.echo(
            "  ".join(
                cell.rjust(w) if j and numbers else cell.ljust(w)
                for j, (cell, w) in enumerate(zip(line, widths))
            ).rstrip()
        )


def _g(value, digits=4) -> str:
    return "none" if value is None else f"{value:.{digits}g}"


def _rest(time: float) -> str:
    """A segment's rest time [s]; ``none`` where the jack does not rest (``nan``)."""
    return _g(None if math.isnan(time) else time, 6)


def _write_table(path: Path, scenario, header: list[str], rows: list[list[str]]) -> None:
    from .result import scenario_metadata, write_table

    write_table(path, header, rows, scenario_metadata(scenario))


@app.command()
def convergence(
    scenario: ScenarioArg,
    set_: SetOption = None,
    models: ModelsOption = None,
    levels: Annotated[int, typer.Option(help="step halvings, from solver.dt down")] = 5,
    out: OutOption = Path("results"),
) -> None:
    """Fixed-step models at a ladder of dt against the event-located exact reference,
    by the reference stepping and the second-order trapezoidal method."""
    from ._io import check_writable_folder
    from .plotting import plot_convergence, save_figure
    from .result import provenance
    from .scenario import load_scenario
    from .studies import convergence as study

    resolved = load_scenario(scenario, _overrides(set_))
    check_writable_folder(out)
    rows = study(resolved, models.split(",") if models else None, levels)
    header = [
        "model",
        "dt [s]",
        "max position error [m]",
        "rest_time error [s]",
        "final error [m]",
        "CPU [s]",
        "method",
    ]
    table = [
        [
            r.model,
            f"{r.dt:.4g}",
            _g(r.deviation.position),
            _g(r.deviation.rest_time),
            _g(r.deviation.final),
            f"{r.cpu_time:.3g}",
            r.method,
        ]
        for r in rows
    ]
    _print_table(header, table)
    stem = Path(scenario).stem
    _write_table(out / f"{stem}-convergence.csv", resolved, header, table)
    figure = plot_convergence(rows, f"{stem}: fixed-step models against the exact reference")
    save_figure(figure, out / f"{stem}-convergence.png", provenance(resolved))
    typer.echo(f"wrote {out / (stem + '-convergence.csv')} and {out / (stem + '-convergence.png')}")


@app.command()
def compare(
    scenario: ScenarioArg,
    models: Annotated[str, typer.Option(help="comma-separated friction models")],
    set_: SetOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Overlay the responses of several friction models; tabulate metrics, CPU time and
    the error against the exact reference where one exists."""
    from ._io import check_writable_folder
    from .plotting import plot_comparison, save_figure
    from .result import provenance
    from .scenario import load_scenario
    from .studies import compare as study
    from .studies import final_value

    resolved = load_scenario(scenario, _overrides(set_))
    check_writable_folder(out)
    rows = study(resolved, models.split(","))
    final = "final error [m]" if resolved.servo else "final position [m]"
    header = [
        "model",
        "rest_time [s]",
        final,
        "reversals",
        "friction work [J]",
        "CPU [s]",
        "max error vs exact [m]",
    ]
    table = [
        [
            r.model,
            _g(r.result.metrics["rest_time"]),
            _g(final_value(r.result.metrics)),
            str(r.result.metrics["velocity_reversals"]),
            _g(r.result.metrics["friction_work"]),
            f"{r.cpu_time:.3g}",
            _g(r.deviation.position) if r.deviation else "no reference",
        ]
        for r in rows
    ]
    _print_table(header, table)
    stem = Path(scenario).stem
    figure = plot_comparison({f"{stem}, dt = {resolved.solver.dt:g} s": [r.result for r in rows]})
    save_figure(figure, out / f"{stem}-compare.png", provenance(resolved))
    _write_table(out / f"{stem}-compare.csv", resolved, header, table)
    typer.echo(f"wrote {out / (stem + '-compare.csv')} and {out / (stem + '-compare.png')}")


@app.command("friction-map")
def friction_map(
    model: Annotated[str, typer.Argument(help="friction model")],
    set_: SetOption = None,
    kind: Annotated[str, typer.Option(help="whose reference parameters: mechanism or ehsa")] = "mechanism",
    amplitude: Annotated[list[float] | None, typer.Option(help="loop amplitude [m], repeatable")] = None,
    frequency: Annotated[float, typer.Option(help="loop frequency [Hz]")] = 1.0,
    out: OutOption = Path("results"),
) -> None:
    """A friction law's steady friction–velocity curve and hysteresis loops."""
    from ._io import check_writable_folder
    from .blocks import FRICTION_LAWS
    from .errors import finite_positive
    from .scenario import SCENARIO_KINDS, reference_scenario

    if model not in FRICTION_LAWS:  # the options first: before any work
        raise ScenarioError(f"MODEL = {model!r}: must be one of {', '.join(FRICTION_LAWS)}")
    if kind not in SCENARIO_KINDS:
        raise ScenarioError(f"--kind = {kind!r}: must be one of {', '.join(map(repr, SCENARIO_KINDS))}")
    finite_positive("frequency", frequency, "Hz")
    for value in amplitude or []:
        finite_positive("amplitude", value, "m")
    from .plotting import plot_friction_map, save_figure
    from .result import provenance
    from .studies import friction_map as study

    resolved = reference_scenario(kind, {**_overrides(set_), "friction.model": model})
    f = resolved.friction
    amplitudes = amplitude or [0.5 * f.dynamic_force / f.sigma0, 20 * f.static_force / f.sigma0]
    check_writable_folder(out)
    result = study(resolved, amplitudes, frequency)
    typer.echo(f"{model}: static band at rest ±{result.static_force:.4g} N")
    for a in sorted(result.loops):
        typer.echo(f"loop amplitude {a:.4g} m at {frequency:g} Hz: ∮FF dx = {result.loop_energy(a):.4g} J")
    path = out / f"friction-map-{model}.png"
    save_figure(plot_friction_map(result), path, provenance(resolved))
    typer.echo(f"wrote {path}")


@app.command()
def bode(
    scenario: ScenarioArg,
    amplitude: Annotated[float, typer.Option(help="command amplitude [m]")] = 1e-4,
    frequencies: Annotated[str | None, typer.Option(help="comma-separated [Hz]; default 1 … 300 Hz")] = None,
    at: Annotated[
        float, typer.Option(help="report the phase at this frequency [Hz] (measured there)")
    ] = 10.0,
    set_: SetOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Frequency response XJ/Com from sine sweeps of the nonlinear model at one
    amplitude, beside the linearised model; −3 dB bandwidths (the linearised one exact,
    the nonlinear one refined around its crossing) and the phase at --at. Writes the
    figure and the data (CSV)."""
    import numpy as np

    from ._io import check_writable_folder
    from .errors import finite_positive
    from .result import provenance, scenario_metadata, write_table
    from .scenario import load_scenario

    finite_positive("amplitude", amplitude, "m")  # the options first: before any work
    resolved = load_scenario(scenario, _overrides(set_))
    from .plotting import plot_bode, save_figure
    from .studies import bode as study

    try:
        grid = (
            [float(f) for f in frequencies.split(",")]
            if frequencies
            else list(np.logspace(0, np.log10(300), 12))
        )
    except ValueError:
        raise ScenarioError(
            f"--frequencies = {frequencies!r}: expected numbers [Hz], e.g. 1,10,100"
        ) from None
    at = finite_positive("at", at, "Hz")
    check_writable_folder(out)
    result = study(resolved, amplitude, [*grid, at])
    header = ["f [Hz]", "gain [dB]", "phase [deg]", "linear gain [dB]", "linear phase [deg]"]
    rows = [
        [f"{f:.6g}", f"{g:.6g}", f"{p:.6g}", f"{lg:.6g}", f"{lp:.6g}"]
        for f, g, p, lg, lp in zip(
            result.frequency,
            result.db(result.gain),
            result.phase,
            result.db(result.linear_gain),
            result.linear_phase,
        )
    ]
    _print_table(header, [[f"{float(c):.4g}" for c in row] for row in rows])
    bands = {}
    for name, linear in (("nonlinear", False), ("linearised", True)):
        bands[name] = result.bandwidth(linear)
        typer.echo(
            f"{name}: −3 dB bandwidth {_g(bands[name])} Hz, phase at {at:g} Hz "
            f"{result.phase_at(at, linear):.2f} deg"
        )
    stem = Path(scenario).stem
    path, csv = out / f"{stem}-bode.png", out / f"{stem}-bode.csv"
    metadata = {**scenario_metadata(resolved), "amplitude [m]": result.amplitude, "bandwidth [Hz]": bands}
    write_table(csv, header, rows, metadata)
    save_figure(
        plot_bode(result, f"{stem}: XJ/Com, dt = {resolved.solver.dt:g} s"), path, provenance(resolved)
    )
    typer.echo(f"wrote {path} and {csv}")


@app.command()
def sweep(
    path: Annotated[Path, typer.Argument(help="sweep file (TOML)")],
    out: Annotated[Path, typer.Option(help="output folder (it belongs to this sweep)")] = Path("sweep"),
    workers: Annotated[
        int, typer.Option(help="processes of one thread each; 1: this process, all cores as numba threads")
    ] = 1,
    resume: Annotated[bool, typer.Option(help="complete an interrupted sweep in --out")] = False,
    scheduler: Annotated[str | None, typer.Option(help="a Dask scheduler, tcp://host:port")] = None,
    chunk: Annotated[
        int | None,
        typer.Option(
            help="runs per chunk (per compiled call, part file and Dask task); default "
            "256, fewer to give each worker at least 4",
            show_default=False,
        ),
    ] = None,
    timeout: Annotated[
        float,
        typer.Option(help="seconds a Dask cluster may not answer, or have no worker, before the sweep stops"),
    ] = 60.0,
) -> None:
    """Run a parameter sweep or Monte Carlo study into OUT/runs.parquet."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    from .jobs import check_options, finished_ranges
    from .sweep import load_sweep, run_sweep

    check_options(workers, chunk, timeout)
    plan = load_sweep(path)
    done = sum(map(len, finished_ranges(out))) if resume and out.is_dir() else 0
    columns = (
        TextColumn("runs"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[rate]:.1f} runs/s"),
        TimeRemainingColumn(),
    )
    console = Console(stderr=True)  # progress on stderr, shown only to a terminal
    with Progress(*columns, transient=True, console=console, disable=not console.is_terminal) as bar:
        task = bar.add_task("sweep", total=plan.runs, completed=done, rate=0.0)

        def advance(runs: int) -> None:
            bar.advance(task, runs)
            elapsed = bar.tasks[0].elapsed or 1e-9
            bar.update(task, rate=(bar.tasks[0].completed - done) / elapsed)

        table = run_sweep(plan, out, workers, resume, chunk, advance, scheduler, timeout)
    traces = f", their traces in {table.parent / 'traces.parquet'}" if plan.spec.traces else ""
    typer.echo(f"{plan.runs} runs in {table}{traces}")


@app.command("sweep-report")
def sweep_report(
    folder: Annotated[Path, typer.Argument(help="the sweep's --out folder")],
    metric: Annotated[str | None, typer.Option(help="metric of the two-parameter map")] = None,
    x: Annotated[str | None, typer.Option(help="the map's horizontal parameter")] = None,
    y: Annotated[str | None, typer.Option(help="the map's vertical parameter")] = None,
) -> None:
    """Histograms of the metrics, metric-versus-parameter scatter plots and, for two
    swept parameters, a map of one metric; a summary table on stdout."""
    import numpy as np

    from . import __version__
    from .plotting import plot_sweep_histograms, plot_sweep_map, plot_sweep_scatter, save_figure
    from .sweep import SweepTable

    table = SweepTable.read(folder)
    axes = _map_axes(table, x, y)
    chosen = metric or table.metrics[0]
    if chosen not in table.metrics:
        raise ScenarioError(f"--metric = {chosen!r}: must be one of {', '.join(table.metrics)}")
    ok = int(table.ok.sum())
    typer.echo(f"{len(table.ok)} runs: {ok} ok, {len(table.ok) - ok} invalid")
    rows = []
    for name in table.metrics:
        values = table.numeric(name)
        values = values[np.isfinite(values)]
        rows.append(
            [name, str(values.size)]
            + ([_g(f(values)) for f in (np.mean, np.std, np.min, np.max)] if values.size else ["none"] * 4)
        )
    _print_table(["metric", "runs", "mean", "std", "min", "max"], rows)
    provenance = f"ehsa {__version__}\nsweep: {folder}"
    written = [folder / "report-histograms.png", folder / "report-scatter.png"]
    save_figure(plot_sweep_histograms(table), written[0], provenance)
    save_figure(plot_sweep_scatter(table), written[1], provenance)
    if axes:
        written.append(folder / "report-map.png")
        save_figure(plot_sweep_map(table, chosen, *axes), written[-1], provenance)
    typer.echo("wrote " + ", ".join(str(p) for p in written))


def _map_axes(table, x: str | None, y: str | None) -> tuple[str, str] | None:
    """The map's two parameters: ``--x``, ``--y``, else the first numeric swept ones;
    None where the sweep has fewer than two and neither is asked for."""

    numeric = [p for p in table.parameters if table.is_numeric(p)]
    for option, value in (("--x", x), ("--y", y)):
        if value is not None and value not in numeric:
            raise ScenarioError(
                f"{option} = {value!r}: must be a numeric swept parameter "
                f"({', '.join(numeric) or 'none in this sweep'})"
            )
    across = x or next((p for p in numeric if p != y), None)
    up = y or next((p for p in numeric if p != across), None)
    if across is not None and across == up:
        raise ScenarioError(f"--x = --y = {across!r}: the map needs two different parameters")
    if across is None or up is None:
        if x or y:
            raise ScenarioError(
                f"--x/--y: the map needs two numeric swept parameters "
                f"({', '.join(numeric) or 'none in this sweep'})"
            )
        return None
    return across, up


MeasurementColumns = Annotated[
    list[str] | None,
    typer.Option(
        "--column",
        metavar="CHANNEL=COLUMN[*SCALE]",
        help="read a channel from another column, e.g. xj=pos_mm*1e-3 (repeatable)",
    ),
]


def _columns(assignments: list[str] | None) -> dict:
    """``--column xj=pos_mm*1e-3`` as ``{"xj": {"name": "pos_mm", "scale": 1e-3}}``."""
    columns = {}
    for assignment in assignments or []:
        channel, sep, source = assignment.partition("=")
        if not sep or not channel or not source:
            raise ScenarioError(f"--column {assignment!r}: expected CHANNEL=COLUMN or CHANNEL=COLUMN*SCALE")
        name, star, scale = source.rpartition("*") if "*" in source else (source, "", "")
        try:
            columns[channel] = {"name": name, "scale": float(scale)} if star else name
        except ValueError:
            raise ScenarioError(f"--column {assignment!r}: the scale {scale!r} is not a number") from None
    return columns


@app.command()
def replay(
    scenario: ScenarioArg,
    measurement: Annotated[Path, typer.Argument(help="measured record: .csv, .parquet or .mat")],
    set_: SetOption = None,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("replay"),
    column: MeasurementColumns = None,
    command: Annotated[str, typer.Option(help="the measured channel that drives the command")] = "com",
    load: Annotated[
        str | None, typer.Option(help="the measured channel that is the load (default: fr, if recorded)")
    ] = None,
    drop_nan: Annotated[bool, typer.Option(help="drop the rows where a channel is NaN or infinite")] = False,
    hold: Annotated[
        str,
        typer.Option(
            help="how the inputs go between samples: steps (held at their jumps, linear elsewhere), "
            "previous (held: a digital command) or linear"
        ),
    ] = "steps",
    delay: Annotated[
        float, typer.Option(help="the inputs reach the model this long after measured [s]")
    ] = 0.0,
) -> None:
    """Drive a scenario with a measured record: the error of each channel, the rest
    times and final errors side by side, a figure and the tables (OUT/replay.png,
    OUT/errors.csv, OUT/segments.csv, OUT/model.csv)."""
    from ._io import check_writable_folder
    from .measurement import read_measurement
    from .records import replay as run_replay
    from .scenario import load_scenario

    resolved = load_scenario(scenario, _overrides(set_))
    record = read_measurement(measurement, _columns(column), drop_nan)
    check_writable_folder(out)
    done = run_replay(resolved, record, command=command, load=load, hold=hold, delay=delay)
    header, rows = done.table()
    _print_table(header, [[name, unit, _g(float(rms)), _g(float(top))] for name, unit, rms, top in rows])
    segments = [
        [
            _g(s.start, 6),
            _g(s.end, 6),
            _rest(s.measured_rest),
            _rest(s.model_rest),
            _g(s.measured_final_error * 1e6),
            _g(s.model_final_error * 1e6),
        ]
        for s in done.segments
    ]
    segment_header = [
        "hold from [s]",
        "to [s]",
        "rest, measured [s]",
        "rest, model [s]",
        "final error, measured [µm]",
        "final error, model [µm]",
    ]
    typer.echo("")
    if segments:
        _print_table(segment_header, segments)
    else:
        typer.echo(done.segments_note)
    png = out / "replay.png"
    done.plot(png)  # first: a figure that cannot be drawn leaves no half of the outputs
    _write_table(out / "errors.csv", done.result.scenario, header, rows)
    _write_table(out / "segments.csv", done.result.scenario, segment_header, segments)
    done.result.to_csv(out / "model.csv")
    typer.echo(f"wrote {png}, {out / 'errors.csv'}, {out / 'segments.csv'} and {out / 'model.csv'}")


@app.command()
def identify(
    path: Annotated[Path, typer.Argument(help="fit file (TOML)")],
    out: Annotated[Path, typer.Option(help="output folder (it belongs to this identification)")] = Path(
        "identified"
    ),
    set_: SetOption = None,
    measurements: Annotated[
        str | None,
        typer.Option(
            help='identify each record a glob matches, e.g. "records/*.csv", into OUT/identified.parquet'
        ),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="with --measurements: local processes (default: one per core)")
    ] = None,
    resume: Annotated[bool, typer.Option(help="with --measurements: complete an interrupted fleet")] = False,
    scheduler: Annotated[
        str | None, typer.Option(help="with --measurements: a Dask scheduler, tcp://host:port")
    ] = None,
    timeout: Annotated[
        float, typer.Option(help="seconds a Dask cluster may not answer, or have no worker, before it stops")
    ] = 60.0,
) -> None:
    """Fit a model's parameters to a measured record (OUT/fit.json, identified.toml,
    fit.png, report.md), or to every record of a fleet (OUT/identified.parquet)."""
    from .health.fitfile import load_fit
    from .health.fleet import fleet, identify_fleet
    from .health.identification import identification_folder
    from .health.identification import identify as fit_record

    overrides = _overrides(set_)
    if measurements is None:
        for name, given in (("--workers", workers), ("--resume", resume), ("--scheduler", scheduler)):
            if given:
                raise ScenarioError(f"{name}: only with --measurements (a fleet)")
        fit = load_fit(path, overrides)
        record = fit.read()
        with identification_folder(out, fit, record):  # the folder is ours before the work
            found = fit_record(fit, measurement=record)
            _print_identification(found)
            written = found.write(out)
        typer.echo(f"wrote {', '.join(str(p) for p in written.values())}")
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    plan = fleet(path, measurements, overrides)
    console = Console(stderr=True)
    columns = (TextColumn("records"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
    with Progress(*columns, transient=True, console=console, disable=not console.is_terminal) as bar:
        task = bar.add_task("fleet", total=plan.runs)
        table = identify_fleet(plan, out, workers, resume, lambda n: bar.advance(task, n), scheduler, timeout)
    typer.echo(f"{plan.runs} records in {table}")


@app.command()
def diagnose(
    path: Annotated[Path, typer.Argument(help="diagnosis file (TOML): a fit file with [faults]")],
    out: Annotated[Path, typer.Option(help="output folder (it belongs to this diagnosis)")] = Path(
        "diagnosis"
    ),
    set_: SetOption = None,
    measurements: Annotated[
        str | None,
        typer.Option(
            help='diagnose each record a glob matches, e.g. "records/*.csv", into OUT/diagnosed.parquet'
        ),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="with --measurements: local processes (default: one per core)")
    ] = None,
    resume: Annotated[bool, typer.Option(help="with --measurements: complete an interrupted fleet")] = False,
) -> None:
    """Which of the candidate faults the record shows, how sure that is, or that it
    cannot say: healthy, fault, ambiguous, unknown or inconclusive (OUT/diagnosis.json,
    diagnosis.png, report.md), or for every record of a fleet (OUT/diagnosed.parquet)."""
    from .health.diagnosis import OUTPUT_FILES, load_diagnosis
    from .health.diagnosis import diagnose as run_diagnosis
    from .health.identification import result_folder

    if measurements is not None:
        from .health.fleet import fleet, identify_fleet

        plan = fleet(path, measurements, _overrides(set_), diagnose=True)
        table = identify_fleet(plan, out, workers, resume)
        typer.echo(f"{plan.runs} records in {table}")
        return
    for name, given in (("--workers", workers), ("--resume", resume)):
        if given:
            raise ScenarioError(f"{name}: only with --measurements (a fleet)")
    spec = load_diagnosis(path, _overrides(set_))
    record = spec.read()
    with result_folder(out, "diagnosis", OUTPUT_FILES, spec, record):  # the folder is ours before the work
        found = run_diagnosis(spec, measurement=record)
        typer.echo(f"verdict: {found.verdict}: {found.explanation}")
        for fault in found.faults:
            low, high = fault["ci95"]
            typer.echo(
                f"  {fault['key']} = {fault['value']:.6g} [{low:.6g}, {high:.6g}], "
                f"probability beyond its limit {fault['probability']:.3f}"
            )
        if found.separating:
            typer.echo(f"  {found.separating}")
        written = found.write(out)
    typer.echo(f"wrote {', '.join(str(p) for p in written.values())}")


def _print_identification(found) -> None:
    """The estimates, the fit's figures and each threshold's verdict; on stderr, why the
    fit is not converged."""
    rows = [
        [
            key,
            _g(e.value, 6),
            _g(e.std, 3),
            f"[{e.ci95[0]:.6g}, {e.ci95[1]:.6g}]",
            "yes" if e.identifiable else "no: " + e.reason,
        ]
        for key, e in found.parameters.items()
    ]
    _print_table(["parameter", "value", "std", "95 % interval", "identifiable"], rows, numbers=False)
    typer.echo(f"χ²/N = {found.chi2_per_point:.4g}; {found.evaluations} runs in {found.wall_time:.1f} s")
    if len(found.records) > 1:
        for k, record in enumerate(found.records, 1):
            errors = ", ".join(f"{name} {_g(rms, 3)}" for name, rms in record.rms.items())
            typer.echo(f"record {k} ({record.record.measurement.path}): RMS error {errors} [SI]")
    rows = [
        [name, _g(q.chi2_per_point, 4), _g(q.correlated, 3), _g(q.p_value, 2)]
        + ([] if not found.quality.held_out else [_g(q.held_out_chi2_per_point, 4)])
        for name, q in found.quality.outputs.items()
    ]
    held = ["held-out χ²/N"] if found.quality.held_out else []
    _print_table(["output", "χ²/N", "γ₁ [σ²]", "Ljung–Box p", *held], rows)
    for line in found.quality.summary():
        typer.echo(line)
    for key, d in found.diagnosis.items():
        limit = f"{d['direction']} {d['threshold']:g}"
        if d["verdict"] == "inconclusive":
            typer.echo(f"{key}: inconclusive ({limit}: {d['reason']})")
        else:
            said = "FAULT" if d["verdict"] == "fault" else d["verdict"]
            typer.echo(f"{key}: {said} ({limit}: probability {d['probability']:.3f})")
    if not found.converged:
        typer.echo(f"warning: not converged: {found.message}", err=True)


@app.command("valve-curves")
def valve_curves(
    scenario: Annotated[str, typer.Argument(help="preset or TOML file (its [servovalve])")] = "pcomg2",
    set_: SetOption = None,
    out: OutOption = Path("results"),
) -> None:
    """Plot DePC–XS and QJ–XS of the orifice valve beside the linear gains (paper
    Fig. 4) and print the gains at null the orifice model implies."""
    from ._io import check_writable_folder
    from .plotting import plot_valve_curves, save_figure
    from .result import provenance
    from .scenario import load_scenario
    from .studies import valve_curves as study

    resolved = load_scenario(scenario, _overrides(set_))
    curves = study(resolved)
    check_writable_folder(out)
    v = resolved.servovalve
    typer.echo(
        f"orifice valve at null: GP = {curves.null_pressure_gain:.6g} Pa/m, "
        f"GQ = {curves.null_flow_gain:.6g} m²/s"
    )
    typer.echo(f"linear gains:          GP = {v.pressure_gain:.6g} Pa/m, GQ = {v.flow_gain:.6g} m²/s")
    path = out / "valve-curves.png"
    save_figure(plot_valve_curves(curves), path, provenance(resolved))
    typer.echo(f"wrote {path}")


@app.command()
def serve(
    scenario: Annotated[
        str | None, typer.Argument(help="the scenario to open: a preset or a TOML file")
    ] = None,
    port: Annotated[int, typer.Option(help="TCP port (0: any free port)")] = 8050,
    host: Annotated[
        str, typer.Option(help="address to listen on; other than 127.0.0.1 opens it to the network")
    ] = "127.0.0.1",
    root: Annotated[
        Path, typer.Option(help="the folder whose scenarios and results the page may open")
    ] = Path("."),
    stop_after: Annotated[
        float | None, typer.Option(help="stop after this many seconds without a request (default: never)")
    ] = None,
) -> None:
    """Start the explorer, a local web page: drag a key and watch the jack stop, stick
    or creep; overlay friction models; browse a sweep's or a fit's results."""
    from .errors import ScenarioError, finite_positive
    from .scenario import presets
    from .serve import Explorer, is_loopback
    from .serve import serve as serve_forever
    from .simulation import simulate

    if not 0 <= port <= 65535:
        raise ScenarioError(f"--port = {port}: must be within 0 … 65535")
    if stop_after is not None:
        finite_positive("--stop-after", stop_after, "s")
    if not root.is_dir():
        raise ScenarioError(f"--root = {str(root)!r}: not a folder")
    explorer = Explorer(root)
    if scenario is not None and scenario not in presets():
        file = explorer.confined(str(Path(scenario).absolute()), what="SCENARIO")  # from here, under --root
        explorer.start = {"file": file.relative_to(explorer.root).as_posix()}
    elif scenario is not None:
        explorer.start = {"preset": scenario}
    opened = explorer.scenario(explorer.start)  # a bad scenario stops here, with its line
    simulate(opened)  # compiles its loop now, so the first answer is quick

    def ready(url: str) -> None:
        typer.echo(f"ehsa serve: {url} (files under {explorer.root}; Ctrl-C stops)")
        if not is_loopback(host):
            typer.echo(
                f"warning: listening on {host!r}: anyone who can reach this machine can use it", err=True
            )

    serve_forever(explorer, host, port, stop_after, ready)


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    return f"warning: {message}\n"


#: The options whose values the library checks, by the name of the argument it takes
#: them as: its messages start with the argument, and show the option here instead.
OPTION_OF_ARGUMENT = {
    name: f"--{name}"
    for name in (
        "models",
        "levels",
        "amplitude",
        "frequency",
        "frequencies",
        "at",
        "chunk",
        "workers",
        "out",
        "scheduler",
        "timeout",
        "metric",
        "x",
        "y",
        "measurements",
        "port",
        "host",
    )
}


def _as_option(error: ScenarioError) -> str:
    """The message of ``error`` with its argument, if any, named as the option."""
    message, argument = str(error), error.argument
    if argument in OPTION_OF_ARGUMENT and message.startswith(argument):
        return OPTION_OF_ARGUMENT[argument] + message[len(argument) :]
    return message


def main() -> None:
    """Entry point: run the app, turning every input error into one line on stderr
    (``EHSA_DEBUG=1`` shows the traceback of an internal error)."""
    import os

    warnings.formatwarning = _one_line_warning
    try:
        code = app(standalone_mode=False)
    except typer.Exit as exit_:
        code = exit_.exit_code
    except (typer.Abort, KeyboardInterrupt):
        code = 130
    except ScenarioError as error:
        _fail(_as_option(error), 2)
    except OSError as error:
        _fail(f"{error.filename or ''}: {error.strerror or error}".lstrip(": "), 1)
    except MemoryError:
        _fail("out of memory: the job needs more than the machine has free", 1)
    except Exception as error:
        if hasattr(error, "format_message"):  # typer's usage errors (click's ClickException)
            _fail(error.format_message(), getattr(error, "exit_code", 2))
        if os.environ.get("EHSA_DEBUG"):
            raise
        _fail(
            f"internal error ({type(error).__name__}: {error}); please report it with the "
            "command that made it (EHSA_DEBUG=1 shows where it happened)",
            3,
        )
    sys.exit(code if isinstance(code, int) else 0)


def _fail(message: str, code: int) -> None:
    print(f"ehsa: error: {' '.join(message.split())}", file=sys.stderr)
    sys.exit(code)
