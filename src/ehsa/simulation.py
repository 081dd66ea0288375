"""``simulate()``: a validated scenario in, a :class:`~ehsa.result.Result` out."""

import warnings
from pathlib import Path

from .blocks import FRICTION_LAWS, SPOOL_DYNAMICS
from .core import stepping as kernel
from .errors import StabilityWarning
from .result import Result
from .scenario import Scenario, load_scenario


def simulate(scenario: Scenario | str | Path) -> Result:
    """Run ``scenario`` with the reference stepping (SPEC §4).

    ``scenario`` is a :class:`~ehsa.scenario.Scenario` from :func:`load_scenario`, or a
    preset name or TOML path to load. Warns with :class:`~ehsa.errors.StabilityWarning`
    when the step makes the hyperviscous law chatter.
    """
    if isinstance(scenario, (str, Path)):
        scenario = load_scenario(scenario)
    if not isinstance(scenario, Scenario):
        raise TypeError(
            "simulate(scenario): expected a Scenario from ehsa.load_scenario(), a preset "
            f"name or a TOML path, got {type(scenario).__name__}"
        )
    _warn_if_chattering(scenario)

    traces, final_error, sign_change, rest_index, reversals, work = kernel.run_steps(
        *kernel_arguments(scenario)
    )
    dt = scenario.solver.dt
    metrics = {
        "final_error": final_error,
        "error_sign_change_time": sign_change * dt if sign_change >= 0 else None,
        "rest_time": rest_index * dt if rest_index >= 0 else None,
        "velocity_reversals": reversals,
        "friction_work": work,
        "steps": scenario.solver.steps,
    }
    return Result.from_traces(scenario, traces, metrics)


def kernel_arguments(scenario: Scenario) -> tuple:
    """The arguments of :func:`ehsa.core.stepping.run_steps` for ``scenario``: signals
    sampled on the grid, kernel ids and coefficient tuples."""
    solver, valve, jack, friction = (
        scenario.solver, scenario.servovalve, scenario.actuator, scenario.friction
    )
    law = FRICTION_LAWS[friction.model]
    steps, dt = solver.steps, solver.dt
    return (
        scenario.command.sample(steps, dt),
        scenario.load.sample(steps, dt),
        dt,
        solver.output_every,
        kernel.ControllerCoeffs(
            GAP=scenario.controller.proportional_gain,
            CorMax=scenario.controller.current_limit,
        ),
        SPOOL_DYNAMICS[valve.dynamics],
        kernel.ServovalveCoeffs(
            GM=valve.torque_motor_gain,
            KFS=valve.feedback_spring,
            TS=valve.time_constant,
            XSM=valve.spool_limit,
            GP=valve.pressure_gain,
            GQ=valve.flow_gain,
            PS=valve.supply_pressure,
        ),
        law.kernel_id,
        law.stops_on_reversal,
        kernel.FrictionCoeffs(
            FSJ=friction.static_force,
            FDJ=friction.dynamic_force,
            CHV=friction.viscous_gain,
            eta_opp=friction.opposing_efficiency,
            eta_aid=friction.aiding_efficiency,
        ),
        kernel.ActuatorCoeffs(
            AJ=jack.piston_area,
            MJ=jack.mass,
            CJ=jack.viscous_coefficient,
            XJM=jack.stroke_limit,
        ),
    )


def _warn_if_chattering(scenario: Scenario) -> None:
    if scenario.friction.model != "hyperviscous":
        return
    limit = scenario.hyperviscous_dt_limit
    if scenario.solver.dt >= limit:
        warnings.warn(
            f"solver.dt = {scenario.solver.dt!r}: at or above 2·MJ/(AJ²·GP/GQ + CJ + CHV) = "
            f"{limit:.4g} s, so the hyperviscous law (friction.viscous_gain = "
            f"{scenario.friction.viscous_gain!r}) chatters; lower solver.dt or the gain",
            StabilityWarning,
            stacklevel=2,
        )
