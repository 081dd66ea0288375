"""The ``ehsa`` command line. Bad input exits non-zero with one line on stderr."""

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


@app.callback()
def _overview(context: typer.Context) -> None:
    if context.invoked_subcommand is None:
        typer.echo(context.get_help())


@app.command("presets")
def presets_command() -> None:
    """List the built-in scenarios."""
    from .scenario import preset_description, presets

    for name in presets():
        typer.echo(f"{name:12s} {preset_description(name)}")


@app.command()
def show(scenario: ScenarioArg, set_: SetOption = None) -> None:
    """Print the resolved scenario as TOML."""
    from .scenario import load_scenario

    typer.echo(load_scenario(scenario, _overrides(set_)).to_toml(), nl=False)


@app.command()
def run(
    scenario: ScenarioArg,
    set_: SetOption = None,
    out: Annotated[Path, typer.Option(help="output folder")] = Path("results"),
) -> None:
    """Simulate a scenario: print its metrics, write traces (CSV) and a figure (PNG)."""
    from .result import METRICS
    from .scenario import load_scenario
    from .simulation import simulate

    result = simulate(load_scenario(scenario, _overrides(set_)))
    stem = Path(scenario).stem
    typer.echo(f"{'metric':24s} {'value':>14s}  unit")
    for name, value in result.metrics.items():
        shown = "none" if value is None else f"{value:.6g}"
        typer.echo(f"{name:24s} {shown:>14s}  {METRICS[name][0]}")
    csv, png = out / f"{stem}.csv", out / f"{stem}.png"
    result.to_csv(csv)
    result.plot(png)
    typer.echo(f"wrote {csv} and {png}")


@app.command()
def reproduce(
    out: Annotated[Path, typer.Option(help="output folder")] = Path("reproduction"),
    set_: SetOption = None,
) -> None:
    """Reproduce the paper's Figures 10-15 and the load-sensitive case, with a report."""
    from .reproduce import CASES, reproduce as run_cases

    results = run_cases(out, _overrides(set_))
    for case in CASES:
        m = results[case.preset].metrics
        rest = "none" if m["rest_time"] is None else f"{m['rest_time']:.5f} s"
        typer.echo(
            f"{case.preset:10s} {case.figure:8s} rest {rest:>10s}  final error "
            f"{m['final_error'] * 1e6:8.3f} µm  reversals {m['velocity_reversals']}"
        )
    typer.echo(f"wrote the figures and {out / 'report.md'}")


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> str:
    return f"warning: {message}\n"


def main() -> None:
    """Entry point: run the app, turning every input error into one line on stderr."""
    warnings.formatwarning = _one_line_warning
    try:
        code = app(standalone_mode=False)
    except typer.Exit as exit_:
        code = exit_.exit_code
    except typer.Abort:
        code = 130
    except ScenarioError as error:
        _fail(str(error), 2)
    except OSError as error:
        _fail(f"{error.filename or ''}: {error.strerror or error}".lstrip(": "), 1)
    except Exception as error:
        # typer's usage errors (click's ClickException, vendored in recent typer)
        if not hasattr(error, "format_message"):
            raise
        _fail(error.format_message(), getattr(error, "exit_code", 2))
    sys.exit(code if isinstance(code, int) else 0)


def _fail(message: str, code: int) -> None:
    print(f"ehsa: error: {' '.join(message.split())}", file=sys.stderr)
    sys.exit(code)
