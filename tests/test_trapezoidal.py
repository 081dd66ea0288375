"""The second-order stepping (``solver.method = "trapezoidal"``): its order on smooth
cases, its events located inside the step on stick-slip, its implicit valve damping,
its refusals, and the specialised compiled loops behind every method."""

import numpy as np
import pytest
from numba import types

import ehsa
from ehsa.core import stepping as kernel


def run(preset: str, overrides: dict) -> ehsa.Result:
    return ehsa.simulate(ehsa.load_scenario(preset, {"solver.method": "trapezoidal", **overrides}))


def observed_order(preset: str, overrides: dict, steps: tuple[float, float, float]) -> float:
    """``log2`` of the ratio of successive differences of the traces at a step and
    its halvings (Richardson): 2 for a second-order method, 1 for a first-order one."""
    xj = [run(preset, {**overrides, "solver.dt": dt}).xj for dt in steps]
    return float(np.log2(np.max(np.abs(xj[0] - xj[1])) / np.max(np.abs(xj[1] - xj[2]))))


SMOOTH_CASES = {
    "frictionless": {"friction.model": "none"},
    "compressible": {"friction.model": "none", "actuator.fluid": "compressible"},
    "orifice": {"friction.model": "none", "servovalve.characteristic": "orifice"},
    "compressible orifice": {
        "friction.model": "none",
        "actuator.fluid": "compressible",
        "servovalve.characteristic": "orifice",
    },
}


@pytest.mark.parametrize("case", list(SMOOTH_CASES))
def test_the_method_is_second_order_on_smooth_cases(case):
    overrides = {**SMOOTH_CASES[case], "solver.duration": 0.03, "solver.output_dt": 1e-4}
    assert observed_order("pcomg2", overrides, (4e-6, 2e-6, 1e-6)) > 1.8
    # and the reference stepping on the same ladder is first order
    reference = {**overrides, "solver.method": "fixed-step"}
    assert 0.8 < observed_order("pcomg2", reference, (2e-6, 1e-6, 5e-7)) < 1.2


def test_it_converges_at_second_order_to_the_exact_frictionless_solution():
    overrides = {"friction.model": "none", "solver.duration": 0.03, "solver.output_dt": 1e-4}
    exact = ehsa.simulate(ehsa.load_scenario("pcomg2", {**overrides, "solver.method": "event"}))
    errors = [
        np.max(np.abs(run("pcomg2", {**overrides, "solver.dt": dt}).xj - exact.xj)) for dt in (2e-6, 1e-6)
    ]
    assert np.log2(errors[0] / errors[1]) > 1.8


@pytest.mark.parametrize("preset", ["pcomg2", "pcarg2", "pcarg2-ls"])
def test_stick_slip_rests_where_the_exact_solution_rests(preset):
    """The paper's cases: the rest position converges at second order, the rest time
    (a grid index) to within a step, and the jack rests exactly."""
    exact = ehsa.simulate(ehsa.load_scenario(preset, {"solver.method": "event"}))
    finals, rests = [], []
    for dt in (2e-6, 1e-6):
        result = run(preset, {"solver.dt": dt})
        assert result.dxj[-1] == 0.0 and result.metrics["rest_time"] is not None
        finals.append(abs(result.metrics["final_error"] - exact.metrics["final_error"]))
        rests.append(abs(result.metrics["rest_time"] - exact.metrics["rest_time"]))
        assert rests[-1] <= dt
        assert result.metrics["velocity_reversals"] == exact.metrics["velocity_reversals"]
    assert np.log2(finals[0] / finals[1]) > 1.0  # first order or better
    reference = ehsa.simulate(ehsa.load_scenario(preset, {"solver.dt": 1e-6}))
    assert finals[1] < 0.01 * abs(reference.metrics["final_error"] - exact.metrics["final_error"])


def test_reversals_and_breakaways_inside_a_step_match_the_exact_solution():
    """A sine command makes the jack stop, stick and break away again every half period."""
    overrides = {
        "command.kind": "sine",
        "command.offset": 0.0,
        "command.amplitude": 2e-4,
        "command.frequency": 20.0,
        "command.phase": 0.0,
        "command.time": 0.0,
        "solver.duration": 0.1,
        "solver.output_dt": 1e-4,
    }
    exact = ehsa.simulate(ehsa.load_scenario("pcomg2", {**overrides, "solver.method": "event"}))
    errors = [
        np.max(np.abs(run("pcomg2", {**overrides, "solver.dt": dt}).xj - exact.xj)) for dt in (2e-6, 1e-6)
    ]
    reference = ehsa.simulate(ehsa.load_scenario("pcomg2", {**overrides, "solver.dt": 1e-6}))
    assert errors[1] < errors[0] / 2  # first order or better through the events
    assert errors[1] < 0.1 * np.max(np.abs(reference.xj - exact.xj))


def test_the_valve_damping_is_implicit_so_the_step_may_exceed_the_explicit_limit():
    explicit = ehsa.load_scenario("pcomg2").dt_limit
    dt = 2e-5
    assert dt > 5 * explicit
    with pytest.raises(ehsa.ScenarioError, match=r"^solver\.dt = 2e-05: must be below the stability limit"):
        ehsa.load_scenario("pcomg2", {"solver.dt": dt, "solver.output_dt": 1e-4})
    exact = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.method": "event"}))
    result = run("pcomg2", {"solver.dt": dt, "solver.output_dt": 1e-4})
    assert abs(result.metrics["final_error"] - exact.metrics["final_error"]) < 1e-9


def test_its_step_bound_names_what_sets_it():
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"^solver\.dt = 0\.02: must be below the stability limit 0\.004715 s of this scenario "
        r"\(the second-order step's amplification on the linearised loop .* within the unit circle, the "
        r"valve's pressure on the jack implicit: set by K = AJ·GP·GM·GAP/KFS = 1\.05e\+09 N/m, "
        r"servovalve\.time_constant = 0\.0025\)$",
    ):
        ehsa.load_scenario("pcomg2", {"solver.method": "trapezoidal", "solver.dt": 0.02, "solver.duration": 0.06,
                                      "solver.output_dt": 0.02})  # fmt: skip


def unchecked(scenario, dt: float, steps: int):
    """``scenario`` at the step ``dt`` over ``steps`` steps, without its checks: to see
    what the method does beyond its bound."""
    solver = scenario.solver.model_copy(update={"dt": dt, "output_dt": dt, "duration": steps * dt})
    return scenario.model_copy(update={"solver": solver})


#: Loops whose step bound is the coupled loop's (a 1 µm command step, no friction).
COUPLED_LOOPS = {
    "reference set": {},
    "stiff position loop": {"controller.proportional_gain": 100.0},
    "pid": {
        "controller.kind": "pid",
        "controller.integral_gain": 100.0,
        "controller.derivative_gain": 0.01,
        "controller.derivative_filter_time": 1e-3,
    },
    "orifice valve": {"servovalve.characteristic": "orifice"},
    "load step": {"load.amplitude": 2000.0},
}


@pytest.mark.parametrize("case", list(COUPLED_LOOPS))
def test_the_step_bound_is_where_the_coupled_loop_runs_away(case):
    """The bound is the first step at which the method's amplification matrix on the
    linearised loop leaves the unit circle: at 0.99 of it the run settles on the
    command; at 1.01 it is refused, and run anyway it ends farther from the command than
    it started."""
    overrides = {"friction.model": "none", "command.amplitude": 1e-6, **COUPLED_LOOPS[case]}
    scenario = ehsa.load_scenario("pcomg2", {**overrides, "solver.method": "trapezoidal"})
    limit = scenario.dt_limit
    target = ehsa.simulate(unchecked(scenario, limit / 50, 3000 * 50)).xj[-1]
    below = ehsa.simulate(unchecked(scenario, 0.99 * limit, 3000)).xj
    assert below[-1] == pytest.approx(target, abs=1e-12) and np.ptp(below[-100:]) < 1e-12
    with pytest.raises(ehsa.ScenarioError, match=r"^solver\.dt = .*: must be below the stability limit"):
        scenario.updated(
            {
                "solver.dt": 1.01 * limit,
                "solver.output_dt": 1.01 * limit,
                "solver.duration": 3000 * 1.01 * limit,
            }
        )
    above = ehsa.simulate(unchecked(scenario, 1.01 * limit, 3000)).xj
    assert abs(above[-1] - target) > abs(target)  # farther from the command than at the start


def test_a_step_that_used_to_run_away_rests_where_the_exact_solution_rests():
    """PCOMG2 at 0.7 ms and 2 ms: the valve saturates in the first step, where the old
    scheme (trapezoidal rule on the valve's damping) rang and then ran the jack the wrong
    way past the stroke; the L-stable step rests within a few micrometres of the exact rest."""
    exact = ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.method": "event"})).metrics["final_error"]
    for dt in (7e-4, 2e-3):
        result = run("pcomg2", {"solver.dt": dt, "solver.output_dt": dt})
        assert result.xj.min() >= 0.0 and result.metrics["rest_time"] is not None
        assert result.metrics["final_error"] == pytest.approx(exact, abs=0.2e-6)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"friction.model": "lugre"}, r"^friction\.model = 'lugre': solver\.method = 'trapezoidal' steps the laws with an event form: "),
        ({"controller.sample_time": 1e-5}, r"^controller\.sample_time = 1e-05: solver\.method = 'trapezoidal' needs it 0"),
        ({"actuator.transducer_play": 1e-6}, r"^actuator\.transducer_play = 1e-06: solver\.method = 'trapezoidal' needs it 0"),
        ({"controller.kind": "pd", "controller.derivative_filter_time": 0.0}, r"^controller\.derivative_filter_time = 0: solver\.method = 'trapezoidal' needs it > 0"),
    ],
)  # fmt: skip
def test_what_it_cannot_step_is_refused(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", {"solver.method": "trapezoidal", **overrides})


def test_the_batch_core_runs_it_as_a_single_run_does():
    scenarios = [
        ehsa.load_scenario("pcomg2", {"solver.method": "trapezoidal", "servovalve.flow_gain": gain})
        for gain in (0.18, 0.2, 0.22)
    ]
    batched = ehsa.simulate_many(scenarios, traces=["xj"])
    for scenario, result in zip(scenarios, batched):
        single = ehsa.simulate(scenario)
        assert result.metrics == single.metrics
        assert np.array_equal(result.xj, single.xj)


def test_each_method_and_block_choice_runs_its_own_compiled_loop():
    for method in ("fixed-step", "trapezoidal"):
        ehsa.simulate(ehsa.load_scenario("pcomg2", {"solver.method": method, "solver.duration": 1e-4}))
    names = kernel.run_steps.py_func.__code__.co_varnames
    for signature in kernel.run_steps.signatures:
        literal = {names[i] for i, t in enumerate(signature) if isinstance(t, types.Literal)}
        assert literal == set(kernel.LITERAL_ARGUMENTS)  # no loop compiled with run-time ids
    methods = {signature[names.index("method")].literal_value for signature in kernel.run_steps.signatures}
    assert {kernel.METHOD_REFERENCE, kernel.METHOD_TRAPEZOIDAL} <= methods


def test_the_jack_lands_on_its_end_stop_where_the_exact_solution_does():
    """A command beyond the stroke: the landing on the inelastic stop is an event
    located inside the step; the jack then rests on the stop."""
    overrides = {"command.amplitude": 0.06, "solver.duration": 1.0, "solver.output_dt": 1e-4}
    exact = ehsa.simulate(ehsa.load_scenario("pcomg2", {**overrides, "solver.method": "event"}))
    assert exact.xj[-1] == 0.05  # on the stop
    errors = []
    for dt in (2e-6, 1e-6):
        result = run("pcomg2", {**overrides, "solver.dt": dt})
        assert result.xj[-1] == 0.05 and result.dxj[-1] == 0.0
        assert abs(result.metrics["rest_time"] - exact.metrics["rest_time"]) <= dt
        errors.append(np.max(np.abs(result.xj - exact.xj)))
    assert np.log2(errors[0] / errors[1]) > 1.5


def test_heuns_bound_on_the_real_axis_and_without_damping():
    """R(z) = 1 + z + z²/2 is stable on −2 ≤ z ≤ 0 and nowhere on the imaginary axis."""
    from ehsa.stability import heun_step_limit

    assert heun_step_limit(10.0, 1000.0, 0.0, 0.0) == pytest.approx(2 * 10.0 / 1000.0, rel=1e-9)
    assert heun_step_limit(10.0, 0.0, 0.0, 50.0) == pytest.approx(2 / 50.0, rel=1e-9)
    assert heun_step_limit(10.0, 0.0, 1e6, 0.0) == 0.0


def test_a_compressible_trapezoidal_step_is_bounded_by_heuns_stability():
    """The chambers' lightly damped mode: Heun's method needs a step well inside the
    reference stepping's bound. At the limit |R| = 1 on that mode; just under it the
    oscillation dies out."""
    import cmath

    base = {"friction.model": "none", "actuator.fluid": "compressible"}
    reference = ehsa.load_scenario("pcomg2", base)
    scenario = ehsa.load_scenario("pcomg2", {**base, "solver.method": "trapezoidal"})
    limit = scenario.dt_limit
    assert limit < 0.5 * reference.dt_limit
    m = scenario.moving_mass
    c, k = sum(scenario.damping_terms().values()), sum(scenario.stiffness_terms().values())
    decay = scenario.blocks.fluid.pressure_decay(scenario)
    trace, det = -(c / m + decay), c * decay / m + k / m
    mu = (trace + cmath.sqrt(trace * trace - 4 * det)) / 2
    assert abs(1 + limit * mu + (limit * mu) ** 2 / 2) == pytest.approx(1.0, abs=1e-9)
    dt = 0.9 * limit
    steps = round(0.6 / dt)
    run = ehsa.simulate(
        scenario.updated({"solver.dt": dt, "solver.output_dt": dt, "solver.duration": steps * dt})
    )
    assert np.abs(run.dxj[steps // 2 :]).max() < 1e-6 and run.xj[-1] == pytest.approx(2e-4, abs=1e-9)
    with pytest.raises(ehsa.ScenarioError, match=r"^solver\.dt = .*Heun's \|R\(dt·μ\)\| ≤ 1"):
        ehsa.load_scenario(
            "pcomg2",
            {
                **base,
                "solver.method": "trapezoidal",
                "solver.dt": 1.1 * limit,
                "solver.output_dt": 1.1 * limit,
            },
        )
