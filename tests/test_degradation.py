"""Degradations: each acts on the parameters it degrades, with its physical effect."""

import math

import numpy as np
import pytest

import ehsa

FRICTIONLESS_LOAD = {"friction.model": "none", "solver.duration": 0.1}


def stiffness(scenario):
    """``K = AJ·GP·GM·GAP/KFS`` [N/m] of the acting parameters."""
    return scenario.effective().position_stiffness


def test_healthy_servo_is_itself(run):
    s = ehsa.load_scenario("pcomg2")
    assert s.effective() is s


def test_degradations_act_on_their_parameters():
    s = ehsa.load_scenario(
        "pcomg2",
        {
            "degradation.friction_growth": 0.5,
            "degradation.torque_motor_loss": 0.2,
            "degradation.flow_gain_loss": 0.1,
            "degradation.supply_pressure_drop": 0.19,
            "degradation.spool_leakage": 1e-13,
        },
    )
    e = s.effective()
    assert (e.friction.static_force, e.friction.dynamic_force) == pytest.approx((3000, 2100))
    assert e.servovalve.torque_motor_gain == pytest.approx(40.0)
    assert e.servovalve.supply_pressure == pytest.approx(21e6 * 0.81)
    assert e.servovalve.flow_gain == pytest.approx(0.2 * 0.9 * 0.9)  # √0.81 = 0.9
    assert e.servovalve.pressure_gain == pytest.approx(0.2 * 0.81 / (0.2 / 1.4e12 + 1e-13))
    assert not any(e.degradation.model_dump().values())
    assert s.degradation.friction_growth == 0.5  # the original keeps its degradation


def test_a_variant_derives_its_own_effective_scenario_and_bounds():
    """A scenario keeps what it derives (frozen, it cannot change); a variant made from
    it by ``updated`` derives its own: the weaker torque motor and the bounds that
    follow from it, never the original's."""
    s = ehsa.load_scenario(
        "pcomg2", {"solver.method": "trapezoidal", "solver.dt": 2e-6, "degradation.torque_motor_loss": 0.1}
    )
    assert s.effective() is s.effective() and s.effective().servovalve.torque_motor_gain == pytest.approx(
        45.0
    )
    bounds = s.effective().trapezoidal_limits
    weaker = s.updated({"degradation.torque_motor_loss": 0.5})
    assert weaker.effective().servovalve.torque_motor_gain == pytest.approx(25.0)
    fresh = ehsa.load_scenario(
        "pcomg2", {"solver.method": "trapezoidal", "solver.dt": 2e-6, "degradation.torque_motor_loss": 0.5}
    )
    assert weaker.effective().trapezoidal_limits == fresh.effective().trapezoidal_limits != bounds


def test_load_error_grows_as_the_torque_motor_weakens(run):
    """Frictionless rest under load: Err = FR/K, and K ∝ GM."""
    for loss in (0.0, 0.3):
        r = run("pcarg2", {**FRICTIONLESS_LOAD, "degradation.torque_motor_loss": loss})
        assert r.metrics["final_error"] == pytest.approx(8000 / stiffness(r.scenario), rel=1e-4)
    weak = run("pcarg2", {**FRICTIONLESS_LOAD, "degradation.torque_motor_loss": 0.3})
    healthy = run("pcarg2", FRICTIONLESS_LOAD)
    assert weak.metrics["final_error"] == pytest.approx(healthy.metrics["final_error"] / 0.7, rel=1e-4)


def test_spool_leakage_softens_the_servo(run):
    r = run("pcarg2", {**FRICTIONLESS_LOAD, "degradation.spool_leakage": 1.4286e-13})
    healthy = run("pcarg2", FRICTIONLESS_LOAD)
    # the flow–pressure coefficient doubles, the pressure gain halves, the error doubles
    assert r.metrics["final_error"] == pytest.approx(2 * healthy.metrics["final_error"], rel=2e-3)


def test_worn_seals_widen_the_static_band(run):
    healthy, worn = run("pcarg2"), run("pcarg2", {"degradation.friction_growth": 0.5})
    k = stiffness(worn.scenario)
    assert (8000 - 3000) / k <= worn.metrics["final_error"] <= (8000 + 3000) / k
    assert worn.metrics["friction_work"] > healthy.metrics["friction_work"]


def test_supply_drop_moves_the_saturation_and_slows_the_jack(run):
    """A full-opening step: P12 saturates at the lower PS, the no-load speed falls as
    GQ ∝ √PS."""
    big = {
        "command.amplitude": 0.01,
        "controller.current_limit": 0.1,
        "friction.model": "none",
        "servovalve.dynamics": "instantaneous",
        "solver.duration": 0.05,
    }
    healthy = run("pcomg2", big)
    low = run("pcomg2", {**big, "degradation.supply_pressure_drop": 0.36})
    assert np.max(low.p12) == pytest.approx(21e6 * 0.64)
    assert np.max(healthy.p12) == pytest.approx(21e6)
    assert np.max(low.dxj) / np.max(healthy.dxj) == pytest.approx(math.sqrt(0.64), rel=0.01)


def test_contamination_lowers_the_flow(run):
    big = {
        "command.amplitude": 0.01,
        "controller.current_limit": 0.1,
        "friction.model": "none",
        "solver.duration": 0.05,
    }
    healthy = run("pcomg2", big)
    dirty = run("pcomg2", {**big, "degradation.flow_gain_loss": 0.25})
    assert np.max(dirty.dxj) / np.max(healthy.dxj) == pytest.approx(0.75, rel=0.01)


def test_the_wear_modes_act_on_their_own_parameters():
    s = ehsa.load_scenario(
        "pcomg2",
        {
            "degradation.static_friction_growth": 0.25,
            "degradation.dynamic_friction_growth": 0.1,
            "degradation.friction_growth": 0.2,
            "degradation.viscous_growth": 0.3,
            "degradation.piston_leakage": 2e-12,
            "degradation.spool_slowdown": 0.5,
            "degradation.dead_band": 2e-4,
        },
    )
    e = s.effective()
    assert (e.friction.static_force, e.friction.dynamic_force) == pytest.approx(
        (2000 * 1.2 * 1.25, 1400 * 1.2 * 1.1)
    )
    assert e.actuator.viscous_coefficient == pytest.approx(1300.0)
    assert e.actuator.leakage_coefficient == pytest.approx(2e-12)
    assert e.servovalve.time_constant == pytest.approx(2.5e-3 * 1.5)
    assert e.servovalve.threshold == pytest.approx(2e-4)
    second = ehsa.load_scenario(
        "pcomg2", {"servovalve.dynamics": "second-order", "degradation.spool_slowdown": 0.5}
    )
    assert second.effective().servovalve.natural_frequency == pytest.approx(
        second.servovalve.natural_frequency / 1.5
    )


def test_a_static_friction_growth_alone_delays_the_breakaway_under_a_ramp(run):
    """A jack at rest under a slowly rising load breaks away when the load passes FSJ
    (the position loop's pull aside): 25 % more static friction, a later breakaway;
    the dynamic force, which sets the sliding, is left as it was."""
    ramp = {"load.kind": "ramp", "load.initial": 0.0, "load.amplitude": 6000.0, "load.time": 0.0,
            "load.duration": 0.05, "solver.duration": 0.05, "solver.output_dt": 1e-5}  # fmt: skip

    def breakaway(result):
        return result.t[np.flatnonzero(result.dxj != 0.0)[0]]

    healthy = run("pcarg2", ramp)
    stuck = run("pcarg2", {**ramp, "degradation.static_friction_growth": 0.25})
    assert breakaway(stuck) > breakaway(healthy) * 1.1
    assert stuck.scenario.effective().friction.dynamic_force == healthy.scenario.friction.dynamic_force


def test_a_grown_viscous_coefficient_slows_the_saturated_jack(run):
    """At full opening the jack runs at the speed where the valve's flow meets its
    piston's: more viscous friction, a little slower (the valve's stiff damping)."""
    big = {
        "command.amplitude": 0.01,
        "controller.current_limit": 0.1,
        "friction.model": "none",
        "solver.duration": 0.05,
    }
    healthy = run("pcomg2", big)
    sticky = run("pcomg2", {**big, "degradation.viscous_growth": 2.0})
    c_valve = 7e6  # AJ²·GP/GQ [N·s/m]
    v_free = np.max(healthy.dxj)
    # v = GQ·XS/AJ·c_v/(c_v + CJ): the damping ratio sets the speed
    assert np.max(sticky.dxj) / v_free == pytest.approx((c_valve + 1000.0) / (c_valve + 3000.0), rel=1e-3)


def test_cross_piston_leakage_needs_a_valve_opening_to_hold_a_load(run):
    """Under a load the leakage flow CL·P12 must be fed: the spool stays open by
    CL·P12/GQ, so the frictionless rest error grows by CL·P12·KFS/(GQ·GM·GAP)."""
    leak = 1e-12
    healthy = run("pcarg2", FRICTIONLESS_LOAD)
    worn = run("pcarg2", {**FRICTIONLESS_LOAD, "degradation.piston_leakage": leak})
    p12 = 8000 / 1e-3
    extra = leak * p12 * 1000 / (0.2 * 50 * 15)
    assert worn.metrics["final_error"] - healthy.metrics["final_error"] == pytest.approx(extra, rel=2e-3)


@pytest.mark.parametrize("slowdown", [0.0, 1.0])
def test_a_slowed_spool_rings_as_its_loop_says(run, slowdown):
    """Frictionless and unsaturated, XJ/Com = ω²/(s² + s/TS + ω²) with ω² = GQ·GM·GAP/(AJ·KFS·TS):
    doubling TS drops the damping ratio from 0.816 to 0.577, and the step's overshoot is
    exp(−πζ/√(1 − ζ²)), from 1.2 % to 10.8 %."""
    ts = 2.5e-3 * (1 + slowdown)
    omega = math.sqrt(0.2 * 50 * 15 / (1e-3 * 1000 * ts))
    zeta = 1 / (2 * ts * omega)
    r = run("pcomg2", {"friction.model": "none", "degradation.spool_slowdown": slowdown})
    expected = math.exp(-math.pi * zeta / math.sqrt(1 - zeta**2))
    assert r.metrics["overshoot"] == pytest.approx(expected, rel=0.03)


def test_a_dead_band_leaves_the_jack_short_of_the_command(run):
    """Below the dead band the torque motor gives nothing: without friction the jack
    comes to rest inside the band of errors where the current GAP·Err falls into it,
    short of the command (it coasts a little in, as the spool closes)."""
    band = 3e-4
    edge = band / 15.0  # threshold/GAP [m]
    healthy = run("pcomg2", {"friction.model": "none", "solver.duration": 0.1})
    r = run("pcomg2", {"friction.model": "none", "degradation.dead_band": band, "solver.duration": 0.1})
    assert 0.5 * edge < r.metrics["final_error"] <= edge and abs(healthy.metrics["final_error"]) < 1e-3 * edge


def test_degradations_are_sweepable(tmp_path):
    import pyarrow.parquet as pq

    from ehsa import load_sweep, run_sweep

    path = tmp_path / "wear.toml"
    path.write_text(
        'scenario = "pcarg2"\nseed = 3\nmetrics = ["final_error"]\n'
        '[overrides]\n"solver.duration" = 0.03\n'
        '[parameters]\n"degradation.friction_growth" = [0.0, 0.5, 1.0]\n'
    )
    table = pq.read_table(run_sweep(load_sweep(path), tmp_path / "out", workers=1)).to_pylist()
    assert [r["degradation.friction_growth"] for r in table] == [0.0, 0.5, 1.0]
    assert all(r["status"] == "ok" for r in table)


# ------------------------------------------------------------------- backlash
def test_the_transducer_holds_after_a_reversal_until_the_jack_has_crossed_the_play():
    """The backlash operator on a triangle motion (the kernel's, on purpose): after each
    reversal the reading holds while the jack travels the play, then follows it."""
    from ehsa.core.stepping import transducer_position

    play = 1e-4
    xj = np.r_[
        np.linspace(0.0, 1e-3, 1001), np.linspace(1e-3, 2e-4, 801)[1:], np.linspace(2e-4, 6e-4, 401)[1:]
    ]
    reading, xf = [], 0.0
    for x in xj:
        xf = transducer_position(x, xf, 0.5 * play)
        reading.append(xf)
    reading = np.array(reading)
    assert np.all(np.abs(xj - reading) <= 0.5 * play + 1e-18)
    for turn in (1000, 1800):  # the two reversals
        travelled = np.abs(xj[turn:] - xj[turn])
        held = reading[turn:] == reading[turn]
        assert np.all(held[travelled < play - 1e-12]) and not np.any(held[travelled > play + 1e-12])
    assert reading[999] == pytest.approx(xj[999] - 0.5 * play)  # dragged behind while it moves up


@pytest.mark.parametrize("amplitude", [1e-3, -1e-3])
def test_backlash_leaves_the_jack_at_rest_half_the_play_from_the_command(amplitude):
    """With a P controller and no friction the loop nulls the transducer's reading, which
    rests at one end of the play: the jack stops BL/2 from the command (here after its
    overshoot, from the far side), where without play it stops on it."""
    play = 2e-5
    ramp = {
        "friction.model": "none",
        "command.kind": "ramp",
        "command.initial": 0.0,
        "command.time": 0.0,
        "command.duration": 0.1,
        "command.amplitude": amplitude,
        "solver.duration": 0.3,
    }
    s = ehsa.load_scenario("pcomg2", {**ramp, "degradation.backlash": play})
    assert s.effective().actuator.transducer_play == play
    worn, tight = ehsa.simulate(s), ehsa.simulate(ehsa.load_scenario("pcomg2", ramp))
    assert abs(worn.xj[-1] - amplitude) == pytest.approx(0.5 * play, rel=0.02)
    assert worn.metrics["final_error"] == pytest.approx(math.copysign(0.5 * play, amplitude), rel=0.02)
    assert abs(tight.xj[-1] - amplitude) < 1e-9


def test_backlash_is_sweepable_and_refused_by_the_event_solver(tmp_path):
    import pyarrow.parquet as pq

    from ehsa import load_sweep, run_sweep

    path = tmp_path / "play.toml"
    path.write_text(
        'scenario = "pcomg2"\nmetrics = ["final_error"]\n[overrides]\n"friction.model" = "none"\n'
        '"solver.duration" = 0.3\n"command.kind" = "ramp"\n"command.initial" = 0.0\n"command.time" = 0.0\n'
        '"command.duration" = 0.1\n"command.amplitude" = 1e-3\n'
        '[parameters]\n"degradation.backlash" = [0.0, 1e-5, 2e-5]\n'
    )
    table = pq.read_table(run_sweep(load_sweep(path), tmp_path / "out", workers=1)).to_pylist()
    errors = [r["final_error"] for r in table]
    assert abs(errors[0]) < 1e-9 and errors[1:] == pytest.approx([5e-6, 1e-5], rel=0.1)  # still creeping
    with pytest.raises(
        ehsa.ScenarioError, match=r"degradation\.backlash = 1e-05: solver\.method = 'event' needs it 0"
    ):
        ehsa.load_scenario("pcomg2", {"degradation.backlash": 1e-5, "solver.method": "event"})


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"degradation.torque_motor_loss": 1.0},
            r"degradation\.torque_motor_loss = 1\.0: Input should be less than 1",
        ),
        (
            {"degradation.friction_growth": -1.0},
            r"degradation\.friction_growth = -1\.0: Input should be greater than -1",
        ),
        (
            {"degradation.spool_leakage": -1e-13},
            r"degradation\.spool_leakage = -1e-13: Input should be greater than or equal to 0",
        ),
        ({"degradation.rust": 0.1}, r"degradation\.rust: unknown key \(allowed: friction_growth"),
        (
            {"degradation.dynamic_friction_growth": 0.5},
            r"^degradation\.dynamic_friction_growth = 0\.5: the grown FDJ = 2100 N passes the grown FSJ = "
            r"2000 N \(degradation\.static_friction_growth = 0\.0\); the dynamic force cannot exceed",
        ),
        (
            {"degradation.spool_slowdown": 0.2, "servovalve.dynamics": "instantaneous"},
            r"^degradation\.spool_slowdown = 0\.2: the instantaneous spool has no time constant to slow",
        ),
        (
            {"degradation.dead_band": 1e-4, "solver.method": "trapezoidal"},
            r"^degradation\.dead_band = 0\.0001: solver\.method = 'trapezoidal' needs it 0",
        ),
    ],
)
def test_degradation_errors(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", overrides)
