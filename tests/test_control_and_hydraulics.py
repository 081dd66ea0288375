"""Controller variants, spool dynamics, leakage, the aerodynamic spring, initial state
and trim (beyond the paper's linear model)."""

import numpy as np
import pytest

import ehsa
from ehsa.blocks import CONTROLLERS
from ehsa.coefficients import kernel_id
from ehsa.core import stepping as kernel
from ehsa.trim import force_per_current
from tests.conftest import EVERY_STEP

COEFFS = kernel.ControllerCoeffs(GAP=15.0, GI=225.0, GD=0.015, TF=1e-4, GDJ=0.01, CorMax=0.01)
DT = 1e-6


def current(kind, err, err_prev=0.0, dxj=0.0, integral=0.0, derivative=0.0):
    return kernel.controller_current(
        kernel_id(CONTROLLERS[kind]), err, err_prev, dxj, integral, derivative, DT, COEFFS
    )


def test_proportional_and_speed_loop():
    assert current("p", 1e-4)[0] == pytest.approx(1.5e-3)
    assert current("p-speed", 1e-4, dxj=0.02)[0] == pytest.approx(1.5e-3 - 2e-4)
    assert current("p", 1.0)[0] == 0.01  # saturated


def test_integral_with_conditional_integration():
    cor, integral, _ = current("pi", 1e-4, integral=1e-3)
    assert cor == pytest.approx(2.5e-3)
    assert integral == pytest.approx(1e-3 + DT * 225.0 * 1e-4)
    # saturated and the error drives further into saturation: the integral holds
    cor, held, _ = current("pi", 1e-3, integral=5e-3)
    assert cor == 0.01 and held == 5e-3
    # saturated but the error drives back out: it integrates
    cor, back, _ = current("pi", -1e-3, integral=0.03)
    assert cor == 0.01 and back < 0.03


def test_filtered_derivative_follows_a_ramp_error():
    """For ``Err = r·t`` the filtered derivative tends to ``GD·r`` with time constant TF."""
    rate, derivative, err_prev = 0.01, 0.0, 0.0
    for i in range(1, 2001):  # 20 TF
        err = rate * i * DT
        _, _, derivative = current("pd", err, err_prev=err_prev, derivative=derivative)
        err_prev = err
    assert derivative == pytest.approx(COEFFS.GD * rate, rel=1e-6)


def test_pi_leaves_no_steady_error_under_a_constant_load(run):
    p = run("pcarg2", {"friction.model": "none", "solver.duration": 0.5})
    pi = run("pcarg2", {"friction.model": "none", "controller.kind": "pi", "solver.duration": 0.5})
    assert p.metrics["final_error"] == pytest.approx(8000 / 1.05e9, rel=1e-3)
    assert abs(pi.metrics["final_error"]) < 1e-3 * abs(p.metrics["final_error"])


def test_anti_windup_limits_the_overshoot(run):
    """A 10 mm step saturates the current for ~0.1 s; conditional integration keeps
    the integral from winding up, so the overshoot stays small."""
    r = run(
        "pcomg2",
        {
            "friction.model": "none",
            "controller.kind": "pi",
            "command.amplitude": 0.01,
            "solver.duration": 0.4,
        },
    )
    assert np.any(np.abs(r.cor) == r.scenario.controller.current_limit)
    assert np.max(r.xj) < 1.02 * 0.01
    assert abs(r.metrics["final_error"]) < 1e-4 * 0.01


def test_speed_loop_current_in_the_traces(run):
    r = run("pcomg2", {**EVERY_STEP, "controller.kind": "p-speed", "solver.duration": 0.01})
    c = r.scenario.controller
    expected = np.clip(c.proportional_gain * r.err - c.speed_gain * r.dxj, -0.01, 0.01)
    assert np.allclose(r.cor, expected, rtol=1e-12, atol=1e-18)


def test_pd_damps_the_approach(run):
    p = run("pcomg2", {"friction.model": "none", "solver.duration": 0.03})
    pd = run("pcomg2", {"friction.model": "none", "controller.kind": "pd", "solver.duration": 0.03})
    assert np.max(pd.xj) < np.max(p.xj)  # less overshoot


def test_second_order_spool_rings_then_settles(run):
    r = run("pcomg2", {**EVERY_STEP, "servovalve.dynamics": "second-order", "solver.duration": 0.02})
    v = r.scenario.servovalve
    dt = r.scenario.solver.dt
    velocity = np.diff(r.xs) / dt
    target = v.torque_motor_gain / v.feedback_spring * r.cor
    acceleration = (
        v.natural_frequency**2 * (target[1:-1] - r.xs[1:-1])
        - 2 * v.damping_ratio * v.natural_frequency * velocity[:-1]
    )
    assert np.allclose(
        np.diff(velocity) / dt, acceleration, rtol=1e-6, atol=1e-9 * np.max(np.abs(acceleration))
    )


def test_leakage_and_aerodynamic_spring_move_the_rest_position(run):
    """Frictionless equilibrium: ``g·GAP·(Com − XJ) = FR + KA·XJ``, with ``g`` the force
    per ampere (leakage lowers it: P12 = GP·XS/(1 + GP·CL/GQ))."""
    overrides = {
        "friction.model": "none",
        "actuator.leakage_coefficient": 5e-12,
        "actuator.aerodynamic_stiffness": 3e8,
        "solver.duration": 0.3,
    }
    r = run("pcarg2", overrides)
    s = r.scenario
    k = force_per_current(s) * s.controller.proportional_gain
    assert force_per_current(s) < 1e-3 * 1.4e12 * 0.05  # leakage softens the valve
    xj = (k * 0.0 - 8000.0) / (k + 3e8)
    assert r.xj[-1] == pytest.approx(xj, rel=1e-6)
    assert r.qj[-1] == pytest.approx(5e-12 * r.p12[-1], rel=1e-6)  # the leakage flow
    assert r.fr[-1] == pytest.approx(8000.0 + 3e8 * r.xj[-1])


def test_given_initial_state(run):
    r = run(
        "pcomg2",
        {"actuator.initial_position": 2e-4, "actuator.initial_velocity": 0.0, "solver.duration": 0.01},
    )
    assert r.xj[0] == 2e-4
    assert np.all(r.xj == 2e-4)  # at the command, no force, static friction holds it
    moving = run(
        "pcomg2", {"actuator.initial_velocity": 0.01, "friction.model": "none", "solver.duration": 0.001}
    )
    assert moving.dxj[0] == 0.01 and moving.xj[1] > 0


@pytest.mark.parametrize("kind", ["p", "pi", "pid", "p-speed"])
def test_trim_starts_in_equilibrium(run, kind):
    """No start-up transient: a trimmed frictionless servo under load stays put."""
    r = run(
        "pcarg2",
        {
            "friction.model": "none",
            "solver.initial_state": "trim",
            "controller.kind": kind,
            "solver.duration": 0.02,
        },
    )
    assert np.max(np.abs(r.xj - r.xj[0])) < 1e-15
    assert np.max(np.abs(r.dxj)) < 1e-12
    expected = 0.0 if kind in ("pi", "pid") else -8000 / 1.05e9
    assert r.xj[0] == pytest.approx(expected, abs=1e-15)


def test_trim_refuses_what_cannot_be_held():
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"solver\.initial_state = 'trim': no equilibrium at t = 0: the load 3e\+04 N exceeds the jack's largest force AJ·PS = 2\.1e\+04 N",
    ):
        ehsa.simulate(
            ehsa.load_scenario("pcarg2", {"solver.initial_state": "trim", "load.amplitude": 30000.0})
        )
    with pytest.raises(
        ehsa.ScenarioError,
        match=r"no equilibrium at t = 0: the load 1\.4e\+04 N needs more than the .* N the valve gives at controller\.current_limit = 0\.01 A",
    ):
        ehsa.simulate(
            ehsa.load_scenario(
                "pcarg2",
                {
                    "solver.initial_state": "trim",
                    "controller.kind": "pi",
                    "servovalve.torque_motor_gain": 0.5,
                    "load.amplitude": 14000.0,
                },
            )
        )


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"solver.initial_state": "trim", "actuator.initial_position": 1e-3},
            r"actuator\.initial_position = 0\.001: must be 0 with solver\.initial_state = 'trim'",
        ),
        (
            {"actuator.initial_position": 0.06},
            r"actuator\.initial_position = 0\.06: must lie within ±actuator\.stroke_limit = 0\.05",
        ),
        (
            {"servovalve.initial_position": 1e-3},
            r"servovalve\.initial_position = 0\.001: must lie within ±servovalve\.spool_limit",
        ),
        (
            {"controller.kind": "lqr"},
            r"controller\.kind = 'lqr': Input should be 'p', 'pi', 'pd', 'pid' or 'p-speed'",
        ),
        (
            {"controller.integral_gain": -1.0},
            r"controller\.integral_gain = -1\.0: Input should be greater than or equal to 0",
        ),
        (
            {"actuator.leakage_coefficient": -1e-12},
            r"actuator\.leakage_coefficient = -1e-12: Input should be greater than or equal to 0",
        ),
        (
            {"servovalve.dynamics": "second-order", "servovalve.natural_frequency": 2e6},
            r"solver\.dt = 1e-06: must be below 2·\(√\(1 \+ ζS²\) − ζS\)/ωS = 5\.\d+e-07 s for second-order spool dynamics",
        ),
        (
            {"solver.method": "event", "controller.kind": "pi"},
            r"controller\.kind = 'pi': solver\.method = 'event' solves the 'p' and 'p-speed' controllers",
        ),
        (
            {"solver.method": "event", "servovalve.dynamics": "second-order"},
            r"servovalve\.dynamics = 'second-order': solver\.method = 'event' solves",
        ),
        (
            {"actuator.leakage_coefficient": 1e-9, "solver.dt": 2.9e-6, "solver.output_dt": 2.9e-6},
            None,
        ),  # leakage lowers the damping: the step limit grows past 2.857e-6 s
    ],
)
def test_control_and_hydraulics_errors(overrides, message):
    if message is None:
        assert ehsa.load_scenario("pcomg2", overrides).dt_limit > 2.9e-6
        return
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", overrides)


@pytest.mark.parametrize(
    "overrides",
    [
        {"actuator.leakage_coefficient": 2e-12},
        {"actuator.aerodynamic_stiffness": 2e8},
        {"controller.kind": "p-speed"},
        {"solver.initial_state": "trim", "load.initial": 4000.0, "load.time": 0.005},
    ],
)
def test_event_reference_covers_leakage_spring_speed_loop_and_trim(run, overrides):
    reference = run("pcarg2", {**overrides, "solver.method": "event"})
    errors = [
        np.max(np.abs(run("pcarg2", {**overrides, "solver.dt": dt}).xj - reference.xj))
        for dt in (1e-6, 2.5e-7)
    ]
    assert errors[1] < errors[0] / 3


class TestOrificeCharacteristic:
    """A critically centred four-way valve (Merritt, Hydraulic Control Systems, 1967,
    §5): ``QL = KV·XS·√((PS − PR − sgn(XS)·PL)/2) − CN·PL``."""

    def setup_method(self):
        from ehsa.simulation import servovalve_coefficients

        self.valve = ehsa.load_scenario("pcomg2", {"servovalve.characteristic": "orifice"}).servovalve
        self.coeffs = servovalve_coefficients(self.valve)

    def test_rated_flow_at_full_opening_and_rated_drop(self):
        from ehsa.simulation import servovalve_coefficients

        rated = self.valve.model_copy(update={"supply_pressure": self.valve.rated_pressure_drop})
        flow = kernel.orifice_load_flow(self.valve.spool_limit, 0.0, servovalve_coefficients(rated))
        assert flow == pytest.approx(self.valve.rated_flow, rel=1e-12)

    def test_gains_at_null_are_the_linear_ones(self):
        gp, gq = self.valve.null_gains
        assert gq == pytest.approx(0.2, rel=1e-4) and gp == pytest.approx(1.4e12, rel=1e-4)
        dx = 1e-9  # numerical slopes at null
        slope_q = kernel.orifice_load_flow(dx, 0.0, self.coeffs) / dx
        slope_p = kernel.orifice_pressure(dx, 0.0, 0.0, self.coeffs) / dx
        assert slope_q == pytest.approx(gq, rel=1e-9)
        assert slope_p == pytest.approx(gp, rel=1e-4)

    def test_reduces_to_the_linear_characteristic_near_null(self):
        """Small openings and flows (|P12| ≲ 1 % of PS): P12 within 1 % of the linear
        formula; the deviation is the √ of the edges' pressure drops, ~|P12|/(2·PS)."""
        c = self.coeffs
        for xs, velocity in [(2e-7, 0.0), (1e-7, 1e-5), (-1.5e-7, -1e-5)]:
            linear = kernel.differential_pressure(kernel.VALVE_LINEAR, xs, velocity, 1e-3, 0.0, c)
            orifice = kernel.differential_pressure(kernel.VALVE_ORIFICE, xs, velocity, 1e-3, 0.0, c)
            assert orifice == pytest.approx(linear, rel=0.01)

    def test_pressure_solves_the_flow_balance(self):
        c = self.coeffs
        for xs in (-4e-4, -1e-5, 3e-6, 2e-4):
            for flow in (-5e-5, 0.0, 2e-5):
                p = kernel.orifice_pressure(xs, flow, 1e-13, c)
                span = c.PS - c.PR
                if abs(p) < span:
                    assert kernel.orifice_load_flow(xs, p, c) - 1e-13 * p == pytest.approx(
                        flow, abs=1e-12 * 1e-4
                    )

    def test_blocked_load_pressure_saturates_towards_supply(self):
        assert kernel.orifice_pressure(self.valve.spool_limit, 0.0, 0.0, self.coeffs) == pytest.approx(
            self.valve.supply_pressure, rel=1e-3
        )

    def test_servo_with_the_orifice_valve_rests_close_to_the_linear_one(self, run):
        linear, orifice = run("pcomg2"), run("pcomg2", {"servovalve.characteristic": "orifice"})
        assert orifice.metrics["rest_time"] == pytest.approx(linear.metrics["rest_time"], abs=2e-3)
        assert np.max(np.abs(orifice.xj - linear.xj)) < 0.02 * 2e-4

    def test_trim_with_the_orifice_valve(self, run):
        r = run(
            "pcarg2",
            {
                "servovalve.characteristic": "orifice",
                "friction.model": "none",
                "solver.initial_state": "trim",
                "solver.duration": 0.01,
            },
        )
        assert np.max(np.abs(r.xj - r.xj[0])) < 1e-14
        assert r.scenario.actuator.piston_area * r.p12[0] == pytest.approx(8000.0, rel=1e-9)


def test_valve_curves_command(tmp_path):
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "ehsa", "valve-curves", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr
    gp = float(out.stdout.split("GP = ")[1].split()[0])
    gq = float(out.stdout.split("GQ = ")[1].split()[0])
    assert gp == pytest.approx(1.4e12, rel=1e-4) and gq == pytest.approx(0.2, rel=1e-4)
    assert (tmp_path / "valve-curves.png").exists()


@pytest.mark.parametrize(
    "overrides, message",
    [
        (
            {"servovalve.characteristic": "spline"},
            r"servovalve\.characteristic = 'spline': Input should be 'linear' or 'orifice'",
        ),
        (
            {"servovalve.characteristic": "orifice", "servovalve.return_pressure": 3e7},
            r"servovalve\.return_pressure = 30000000\.0: must be below servovalve\.supply_pressure",
        ),
        (
            {"servovalve.null_leakage": 0.0},
            r"servovalve\.null_leakage = 0\.0: Input should be greater than 0",
        ),
        (
            {"servovalve.characteristic": "orifice", "solver.method": "event"},
            r"servovalve\.characteristic = 'orifice': solver\.method = 'event' solves the 'linear'",
        ),
    ],
)
def test_orifice_errors(overrides, message):
    with pytest.raises(ehsa.ScenarioError, match=message):
        ehsa.load_scenario("pcomg2", overrides)


class TestCompressibleFluid:
    """Chamber pressures as states, ``dP1,2/dt = ±β/V1,2·(Q − AJ·DXJ − CL·P12)``
    (Merritt, Hydraulic Control Systems, 1967, §6); as ``β → ∞`` the jack moves as with
    the incompressible fluid."""

    FRICTIONLESS = {"friction.model": "none", "solver.duration": 0.03}

    def test_converges_to_the_incompressible_model_as_the_bulk_modulus_grows(self, run):
        rigid = run("pcomg2", self.FRICTIONLESS)
        errors = [
            np.max(
                np.abs(
                    run(
                        "pcomg2",
                        {
                            **self.FRICTIONLESS,
                            "actuator.fluid": "compressible",
                            "actuator.bulk_modulus": beta,
                        },
                    ).xj
                    - rigid.xj
                )
            )
            for beta in (1e9, 1e10, 1e11)
        ]
        assert errors[0] > 5 * errors[1] > 25 * errors[2]
        assert errors[2] < 1e-3 * 2e-4

    def test_hydraulic_resonance_frequency(self, run):
        """Released from an offset in the chambers' spring with the valve shut (no
        controller gain), the jack oscillates at ``ωh = √(Kh/MJ)``,
        ``Kh = 2·β·AJ²/V0`` near the centre."""
        r = run(
            "pcomg2",
            {
                "friction.model": "none",
                "actuator.fluid": "compressible",
                "controller.proportional_gain": 0.0,
                "actuator.viscous_coefficient": 0.0,
                "actuator.initial_velocity": 1e-3,
                "command.amplitude": 0.0,
                "solver.output_dt": 1e-6,
                "solver.duration": 0.02,
            },
        )
        a = r.scenario.actuator
        omega = np.sqrt(2 * a.bulk_modulus * a.piston_area**2 / a.chamber_volume / a.mass)
        crossings = np.flatnonzero(np.diff(np.sign(r.dxj)) != 0)
        period = 2 * np.mean(np.diff(r.t[crossings]))
        assert 2 * np.pi / period == pytest.approx(omega, rel=0.01)

    def test_trim_holds_with_the_compressible_fluid(self, run):
        r = run(
            "pcarg2",
            {
                "friction.model": "none",
                "actuator.fluid": "compressible",
                "solver.initial_state": "trim",
                "solver.duration": 0.01,
            },
        )
        assert np.max(np.abs(r.xj - r.xj[0])) < 1e-14
        assert r.p12[0] * r.scenario.actuator.piston_area == pytest.approx(8000.0, rel=1e-9)

    def test_own_stability_bound(self):
        s = ehsa.load_scenario("pcomg2", {"actuator.fluid": "compressible", "actuator.bulk_modulus": 1e12})
        limit = s.dt_limit
        assert 1e-6 < limit < 1e-4
        dt = float(f"{1.01 * limit:.3e}")
        with pytest.raises(
            ehsa.ScenarioError,
            match=r"solver\.dt = .*: must be below the stability limit .* s of this scenario \(4 − 2a − 2l − e \+ a·l > 0 .*β·AJ²·\(1/V1 \+ 1/V2\)",
        ):
            ehsa.load_scenario(
                "pcomg2",
                {
                    "actuator.fluid": "compressible",
                    "actuator.bulk_modulus": 1e12,
                    "solver.dt": dt,
                    "solver.output_dt": dt,
                    "servovalve.dynamics": "instantaneous",
                },
            )

    def test_bound_is_the_edge_of_stability(self):
        from ehsa.scenario import compressible_step_limit

        m, c, k, lam = 10.0, 500.0, 3e10, 5e3
        limit = compressible_step_limit(m, c, k, lam)
        for factor, grows in [(0.98, False), (1.02, True)]:
            dt, v, p = factor * limit, 1.0, 0.0
            for _ in range(20000):  # the velocity, then the pressure with the new velocity
                v += dt * (p - c * v) / m
                p += dt * (-lam * p - k * v)
            assert (not abs(v) <= 10.0) == grows

    @pytest.mark.parametrize(
        "overrides, message",
        [
            (
                {"actuator.fluid": "gas"},
                r"actuator\.fluid = 'gas': Input should be 'incompressible' or 'compressible'",
            ),
            (
                {"actuator.fluid": "compressible", "actuator.chamber_volume": 4e-5},
                r"actuator\.chamber_volume = 4e-05: must exceed the swept volume AJ·XJM = 5e-05 m³",
            ),
            (
                {"actuator.bulk_modulus": 0.0},
                r"actuator\.bulk_modulus = 0\.0: Input should be greater than 0",
            ),
            (
                {"actuator.fluid": "compressible", "solver.method": "event"},
                r"actuator\.fluid = 'compressible': solver\.method = 'event' solves the 'incompressible' fluid",
            ),
        ],
    )
    def test_errors(self, overrides, message):
        with pytest.raises(ehsa.ScenarioError, match=message):
            ehsa.load_scenario("pcomg2", overrides)


class TestDigitalLoopAndImperfections:
    """Sampled control with a zero-order hold and a computation delay; a delayed, noisy,
    quantised position sensor; the torque motor's threshold and hysteresis; elastic
    end stops."""

    def test_zero_order_hold(self, run):
        r = run("pcomg2", {**EVERY_STEP, "controller.sample_time": 1e-4, "solver.duration": 0.01})
        blocks = r.cor.reshape(-1)[:10000].reshape(100, 100)
        assert np.all(blocks == blocks[:, :1])  # constant within each sample period
        assert np.any(np.diff(blocks[:, 0]) != 0)

    def test_computation_delay_shifts_the_current(self, run):
        """A command step at 1 ms reaches the valve 50 steps later."""
        step = {**EVERY_STEP, "command.time": 1e-3, "solver.duration": 0.003}
        plain = run("pcomg2", step)
        late = run("pcomg2", {**step, "controller.delay": 5e-5})
        assert plain.cor[999] == 0.0 and plain.cor[1000] > 0.0
        assert np.all(late.cor[:1050] == 0.0) and late.cor[1050] == plain.cor[1000]

    def test_sensor_delay_and_quantisation(self, run):
        r = run(
            "pcomg2",
            {**EVERY_STEP, "sensor.quantum": 1e-5, "friction.model": "none", "solver.duration": 0.05},
        )
        sensed = 1e-5 * np.round(r.xj / 1e-5)
        gap = r.scenario.controller.proportional_gain
        assert np.allclose(r.cor, np.clip(gap * (r.com - sensed), -0.01, 0.01), rtol=0, atol=1e-15)
        late = run("pcomg2", {**EVERY_STEP, "sensor.delay": 2e-5, "solver.duration": 0.005})
        assert np.allclose(
            late.cor[20:], np.clip(gap * (late.com[20:] - late.xj[:-20]), -0.01, 0.01), rtol=0, atol=1e-15
        )

    def test_sensor_noise_is_seeded(self, run):
        a = run("pcomg2", {"sensor.noise": 1e-7, "sensor.seed": 7})
        b = ehsa.simulate(ehsa.load_scenario("pcomg2", {"sensor.noise": 1e-7, "sensor.seed": 7}))
        c = run("pcomg2", {"sensor.noise": 1e-7, "sensor.seed": 8})
        assert np.array_equal(a.xj, b.xj) and not np.array_equal(a.xj, c.xj)
        clean = run("pcomg2")
        assert not np.array_equal(a.cor, clean.cor)

    def test_threshold_dead_band_keeps_the_spool_shut(self, run):
        """A 0.1 mm command asks for 1.5 mA; a 2 mA threshold leaves the spool at rest."""
        r = run(
            "pcomg2",
            {
                "command.amplitude": 1e-4,
                "servovalve.threshold": 2e-3,
                "friction.model": "none",
                "solver.duration": 0.01,
            },
        )
        assert np.all(r.xs == 0.0) and np.all(r.xj == 0.0)

    def test_hysteresis_plays_before_the_spool_moves_back(self):
        c = ehsa.simulation.servovalve_coefficients(
            ehsa.load_scenario("pcomg2", {"servovalve.hysteresis": 1e-3}).servovalve
        )
        acting, magnet = kernel.torque_motor_current(5e-3, 0.0, c)
        assert acting == pytest.approx(4.5e-3)  # dragged to within half the play
        back, magnet = kernel.torque_motor_current(4.2e-3, magnet, c)
        assert back == pytest.approx(4.5e-3)  # inside the play: no change
        further, _ = kernel.torque_motor_current(3e-3, magnet, c)
        assert further == pytest.approx(3.5e-3)

    def test_elastic_stops_take_the_load_with_a_small_penetration(self, run):
        r = run(
            "pcomg2",
            {
                "command.amplitude": 2e-4,
                "actuator.stroke_limit": 1e-4,
                "actuator.end_stops": "elastic",
                "friction.model": "none",
                "solver.duration": 0.05,
            },
        )
        a = r.scenario.actuator
        penetration = r.xj[-1] - a.stroke_limit
        assert (
            0 < penetration < 1.01 * a.piston_area * r.scenario.servovalve.supply_pressure / a.stop_stiffness
        )
        # at rest the stop carries the jack force: KS·δ = AJ·P12
        assert a.stop_stiffness * penetration == pytest.approx(a.piston_area * r.p12[-1], rel=1e-3)

    def test_elastic_stops_enter_the_stability_bound(self):
        soft = ehsa.load_scenario("pcomg2")
        hard = ehsa.load_scenario(
            "pcomg2", {"actuator.end_stops": "elastic", "actuator.stop_stiffness": 1e13}
        )
        assert hard.dt_limit < soft.dt_limit

    @pytest.mark.parametrize(
        "overrides, message",
        [
            (
                {"controller.sample_time": 1.5e-6},
                r"controller\.sample_time = 1\.5e-06: must be a whole multiple of solver\.dt",
            ),
            ({"sensor.delay": 2.5e-6}, r"sensor\.delay = 2\.5e-06: must be a whole multiple of solver\.dt"),
            ({"sensor.seed": -1}, r"sensor\.seed = -1: Input should be greater than or equal to 0"),
            (
                {"sensor.noise": 1e-7, "solver.method": "event"},
                r"sensor\.noise = 1e-07: solver\.method = 'event' needs it 0",
            ),
            (
                {"actuator.end_stops": "rubber"},
                r"actuator\.end_stops = 'rubber': Input should be 'inelastic' or 'elastic'",
            ),
            (
                {"servovalve.hysteresis": -1e-3},
                r"servovalve\.hysteresis = -0\.001: Input should be greater than or equal to 0",
            ),
        ],
    )
    def test_errors(self, overrides, message):
        with pytest.raises(ehsa.ScenarioError, match=message):
            ehsa.load_scenario("pcomg2", overrides)
