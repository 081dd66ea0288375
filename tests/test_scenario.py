"""The configuration contract (SPEC §8): sources, overrides and every bad-input error."""

import numpy as np
import pytest

import ehsa
from ehsa.scenario import parse_override

PRESETS = [
    "belt-stick-slip",
    "coulomb-oscillator",
    "lugre-breakaway",
    "lugre-presliding",
    "pcarg2",
    "pcarg2-ls",
    "pcarg2-md",
    "pcarg2-mv",
    "pcomg2",
    "pcomg2-md",
    "pcomg2-mv",
]


def test_presets():
    assert ehsa.presets() == PRESETS


def test_presets_differ_from_the_reference_only_where_the_paper_says():
    pcomg2, pcarg2 = ehsa.load_scenario("pcomg2"), ehsa.load_scenario("pcarg2")
    assert pcomg2.command.amplitude == 2e-4 and pcomg2.load.amplitude == 0.0
    assert pcarg2.command.amplitude == 0.0 and pcarg2.load.amplitude == 8000.0
    for case in ("pcomg2", "pcarg2"):
        for suffix, model in [("", "stick-slip"), ("-mv", "hyperviscous"), ("-md", "discontinuous")]:
            assert ehsa.load_scenario(case + suffix).friction.model == model
    assert ehsa.load_scenario("pcarg2-ls").friction.model == "load-sensitive"


def test_reference_parameter_set_spec_section7():
    s = ehsa.load_scenario("pcomg2")
    assert (s.controller.proportional_gain, s.controller.current_limit) == (15, 0.01)
    v = s.servovalve
    assert (v.dynamics, v.torque_motor_gain, v.feedback_spring, v.time_constant) == (
        "first-order",
        50,
        1000,
        2.5e-3,
    )
    assert (v.spool_limit, v.pressure_gain, v.flow_gain, v.supply_pressure) == (5e-4, 1.4e12, 0.2, 21e6)
    a = s.actuator
    assert (a.piston_area, a.mass, a.viscous_coefficient, a.stroke_limit) == (1e-3, 10, 1000, 0.05)
    f = s.friction
    assert (f.static_force, f.dynamic_force, f.viscous_gain) == (2000, 1400, 1e6)
    assert (f.opposing_efficiency, f.aiding_efficiency) == (0.9, 0.9)
    assert (s.solver.dt, s.solver.duration, s.solver.output_dt) == (1e-6, 0.06, 1e-5)
    assert s.dt_limit == pytest.approx(2.857e-6, rel=1e-3)


def test_a_file_states_only_what_differs(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('[friction]\nmodel = "none"\n[load]\namplitude = 100\n')
    s = ehsa.load_scenario(path)
    assert s.friction.model == "none" and s.load.amplitude == 100.0
    assert s.friction.static_force == 2000.0 and s.solver.dt == 1e-6
    assert s.source == str(path)


def test_resolved_toml_loads_back_to_itself(tmp_path):
    s = ehsa.load_scenario("pcarg2-ls", {"solver.dt": 5e-7, "friction.aiding_efficiency": -0.2})
    path = tmp_path / "resolved.toml"
    path.write_text(s.to_toml())
    assert ehsa.load_scenario(path).to_dict() == s.to_dict()


def test_overrides_use_dotted_keys():
    s = ehsa.load_scenario("pcomg2", {"friction.model": "hyperviscous", "solver.dt": 5e-7})
    assert s.friction.model == "hyperviscous" and s.solver.dt == 5e-7
    assert s.solver.steps == 120000


def test_overrides_accept_numpy_scalars():
    assert ehsa.load_scenario("pcomg2", {"solver.dt": np.float64(5e-7)}).solver.dt == 5e-7


@pytest.mark.parametrize(
    "text, expected",
    [
        ("solver.dt=5e-7", ("solver.dt", 5e-7)),
        ("friction.model=hyperviscous", ("friction.model", "hyperviscous")),
        ('friction.model="none"', ("friction.model", "none")),
        (" load.amplitude = 8000 ", ("load.amplitude", 8000)),
    ],
)
def test_cli_override_values_are_read_as_toml(text, expected):
    assert parse_override(text) == expected


def test_updated_revalidates():
    s = ehsa.load_scenario("pcomg2")
    assert s.updated({"solver.output_dt": 1e-6}).solver.output_every == 1
    with pytest.raises(ehsa.ScenarioError, match="solver.dt = 1e-05"):
        s.updated({"solver.dt": 1e-5})


BAD_OVERRIDES = [
    (
        {"solver.dt": 5e-6},
        r"solver\.dt = 5e-06: must be below the stability limit 2\.857e-06 s of this scenario \(2·MJ/\(AJ²·GP/GQ \+ CJ\), set by",
    ),
    (
        {"solver.dt": 2.857e-6, "solver.output_dt": 2.857e-6},
        r"solver\.dt = 2\.857e-06: must be below the stability limit",
    ),
    (
        {"servovalve.time_constant": 4e-7},
        r"solver\.dt = 1e-06: must be below 2·servovalve\.time_constant = 8e-07 s",
    ),
    (
        {"solver.output_dt": 1.5e-6},
        r"solver\.output_dt = 1\.5e-06: must be a whole multiple of solver\.dt = 1e-06",
    ),
    ({"solver.duration": 1e-7}, r"solver\.duration = 1e-07: must hold at least one step"),
    ({"solver.dt": -1e-6}, r"solver\.dt = -1e-06: Input should be greater than 0"),
    ({"solver.dt": "1e-6"}, r"solver\.dt = '1e-6': Input should be a valid number"),
    ({"solver.dt": True}, r"solver\.dt = True: Input should be a valid number"),
    ({"solver.dt": float("inf")}, r"solver\.dt = inf: Input should be a finite number"),
    ({"actuator.mass": 0}, r"actuator\.mass = 0: Input should be greater than 0"),
    (
        {"actuator.viscous_coefficient": -1.0},
        r"actuator\.viscous_coefficient = -1\.0: Input should be greater than or equal to 0",
    ),
    (
        {"friction.static_force": 1000.0},
        r"friction\.static_force = 1000\.0: must be ≥ friction\.dynamic_force = 1400\.0",
    ),
    (
        {"friction.opposing_efficiency": 0.0},
        r"friction\.opposing_efficiency = 0\.0: Input should be greater than 0",
    ),
    (
        {"friction.aiding_efficiency": -1.5},
        r"friction\.aiding_efficiency = -1\.5: Input should be greater than or equal to -1",
    ),
    (
        {"friction.model": "coulomb"},
        r"friction\.model = 'coulomb': Input should be 'stick-slip', 'load-sensitive', 'discontinuous', 'hyperviscous', 'none', 'karnopp', 'stribeck', 'lugre' or 'dahl'",
    ),
    ({"friction.model": 3}, r"friction\.model = 3: Input should be 'stick-slip'"),
    (
        {"servovalve.dynamics": "third-order"},
        r"servovalve\.dynamics = 'third-order': Input should be 'instantaneous', 'first-order' or 'second-order'",
    ),
    (
        {"command.kind": "pulse"},
        r"command\.kind = 'pulse': Input should be 'step', 'ramp', 'sine', 'chirp', 'square', 'table'",
    ),
    ({"command.kind": "sine"}, r"command\.offset: missing .*; command\.amplitude: missing"),
    (
        {"friction.velocity_threshold": -1.0},
        r"friction\.velocity_threshold = -1\.0: must be a finite number > 0 \[m/s\] or 'auto'",
    ),
    (
        {"friction.sigma2": 10.0},
        r"friction\.sigma2: unknown key; LuGre's viscous term σ2 is actuator\.viscous_coefficient",
    ),
    (
        {"solver.method": "event", "friction.model": "lugre"},
        r"solver\.method = 'event': needs friction\.model in stick-slip, load-sensitive, discontinuous, none, not 'lugre'",
    ),
    (
        {"solver.method": "rk4"},
        r"solver\.method = 'rk4': Input should be 'fixed-step', 'trapezoidal' or 'event'",
    ),
    (
        {"friction.model": "lugre", "solver.dt": 2.84e-6, "solver.output_dt": 2.84e-6},
        r"solver\.dt = 2\.84e-06: must be below the stability limit 2\.832e-06 s of this scenario \(dt²·k/MJ \+ 2·dt·c/MJ < 4 with MJ = actuator\.mass = 10 kg, c = 7\.061e\+06 N·s/m \(AJ²·GP/GQ 7e\+06 \+ actuator\.viscous_coefficient 1000 \+ friction\.sigma1 6e\+04\), k = 1e\+08 N/m \(friction\.sigma0 1e\+08\)\)$",
    ),
    ({"load.time": -0.1}, r"load\.time = -0\.1: Input should be greater than or equal to 0"),
    (
        {"friction.colour": "red"},
        r"friction\.colour: unknown key \(allowed: model, static_force, dynamic_force",
    ),
    ({"valve.gain": 1.0}, r"override 'valve\.gain': unknown table 'valve' \(allowed: solver, command, load"),
    ({"dt": 1e-6}, r"override 'dt': expected TABLE\.KEY"),
    ({"solver.dt.x": 1e-6}, r"override 'solver\.dt\.x': expected TABLE\.KEY"),
]


@pytest.mark.parametrize("overrides, message", BAD_OVERRIDES)
def test_bad_values_name_the_key_the_value_and_what_is_allowed(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message) as caught:
        ehsa.load_scenario("pcomg2", overrides)
    assert "\n" not in str(caught.value)


@pytest.mark.parametrize("overrides, message", BAD_OVERRIDES)
def test_updated_rejects_what_loading_rejects_with_the_same_message(overrides, message):
    with pytest.raises(ehsa.ScenarioError) as loading:
        ehsa.load_scenario("pcomg2", overrides)
    with pytest.raises(ehsa.ScenarioError) as updating:
        ehsa.load_scenario("pcomg2").updated(overrides)
    assert str(updating.value) == str(loading.value)


@pytest.mark.parametrize(
    "overrides",
    [
        {"servovalve.flow_gain": 0.21, "friction.static_force": 2100.0},
        {
            "load.kind": "sine",
            "load.offset": 0.0,
            "load.amplitude": 500.0,
            "load.frequency": 20.0,
            "load.phase": 0.0,
            "load.time": 0.0,
        },
        {"degradation.supply_pressure_drop": 0.2, "solver.duration": 0.01},
    ],
)
def test_updated_equals_loading_with_the_same_overrides(overrides):
    base = ehsa.load_scenario("pcomg2")
    updated, loaded = base.updated(overrides), ehsa.load_scenario("pcomg2", overrides)
    assert updated.to_dict() == loaded.to_dict() and updated.source == loaded.source
    assert updated.effective().to_dict() == loaded.effective().to_dict()
    assert base.to_dict() == ehsa.load_scenario("pcomg2").to_dict()  # the base is untouched


def test_every_bad_key_is_reported_at_once():
    bad = {"actuator.mass": -1.0, "controller.current_limit": 0.0}
    for attempt in (
        lambda: ehsa.load_scenario("pcomg2", bad),
        lambda: ehsa.load_scenario("pcomg2").updated(bad),
    ):
        with pytest.raises(ehsa.ScenarioError) as caught:
            attempt()
        clauses = str(caught.value).split("; ")
        assert sorted(clause.split(":")[0] for clause in clauses) == [
            "actuator.mass = -1.0",
            "controller.current_limit = 0.0",
        ]


BAD_FILES = [
    (
        "[solver]\ndt = 1e-6\n[valve]\ngain = 3\n",
        r"valve: unknown top-level key \(allowed: kind, solver, command",
    ),
    ('kind = "bench"\n', r"kind = 'bench': must be one of 'ehsa', 'mechanism'"),
    (
        'kind = "mechanism"\n[actuator]\nmass = 3\n',
        r"actuator: unknown top-level key \(allowed: kind, solver, mechanism, force, friction\)",
    ),
    ("[solver]\ndt = '1e-6'\n", r"solver\.dt = '1e-6': Input should be a valid number"),
    (
        "[friction]\nstatic_force = 500\n",
        r"friction\.static_force = 500\.0: must be ≥ friction\.dynamic_force",
    ),
    ("solver = 3\n", r"solver = 3: Input should be a valid dictionary"),
    ("[solver\ndt = 1\n", r"scenario '.*bad\.toml': not valid TOML"),
]


@pytest.mark.parametrize("text, message", BAD_FILES)
def test_bad_scenario_files(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario(path)


def test_unknown_source():
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"scenario 'pcomg3': neither a preset \(belt-stick-slip, .*, pcomg2-mv\) nor an existing TOML file",
    ):
        ehsa.load_scenario("pcomg3")


@pytest.mark.parametrize("text", ["solver.dt", "=3"])
def test_malformed_cli_override(text):
    with pytest.raises(ehsa.ScenarioError, match=r"expected KEY=VALUE"):
        parse_override(text)


def test_simulate_rejects_what_is_not_a_scenario():
    with pytest.raises(TypeError, match=r"simulate\(scenario\): expected a Scenario .* got int"):
        ehsa.simulate(42)


def test_simulate_accepts_a_preset_name():
    assert ehsa.simulate("pcomg2").metrics == ehsa.simulate(ehsa.load_scenario("pcomg2")).metrics


@pytest.mark.parametrize(
    "overrides",
    [
        {"actuator.stroke_limit": 0.1},  # the incompressible jack has no chamber volume
        {"servovalve.return_pressure": 3e7},  # the linear, incompressible valve has no return line
        {"friction.model": "discontinuous", "friction.dynamic_force": 3000.0},  # no static force
        {"friction.model": "dahl", "friction.dynamic_force": 3000.0},
    ],
)
def test_cross_checks_apply_only_to_the_options_in_use(overrides):
    assert ehsa.load_scenario("pcomg2", overrides).to_dict()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"actuator.stroke_limit": 0.1, "actuator.fluid": "compressible"},
            r"actuator\.chamber_volume = 7e-05: must exceed the swept volume",
        ),
        (
            {"servovalve.return_pressure": 3e7, "actuator.fluid": "compressible"},
            r"servovalve\.return_pressure = 30000000\.0: must be below servovalve\.supply_pressure",
        ),
        (
            {"friction.model": "karnopp", "friction.dynamic_force": 3000.0},
            r"friction\.static_force = 2000\.0: must be ≥ friction\.dynamic_force = 3000\.0",
        ),
    ],
)
def test_cross_checks_apply_to_the_options_in_use(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", overrides)
