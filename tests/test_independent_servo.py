"""The independent simulator (tests/independent_servo.py): its physics against closed
forms (the orifice valve's steady stroke speed, the linearised loop's exact response, the
oil spring's period, the first-order spool, the static friction's threshold), its
records' sensor options, and its agreement with ehsa's fixed-step and second-order
methods on the 0.6 s test profile."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq

import ehsa
from tests import independent_servo as servo

NOMINAL = servo.ServoParameters()
NO_LOAD = servo.PiecewiseLinear.constant(0.0)
#: A 40 mm command step at 1 ms: the current saturates and the jack strokes at constant speed.
STROKE = servo.PiecewiseLinear((0.0, 1e-3, 1e-3), (0.0, 0.0, 0.04))
STROKE_TIMES = np.arange(3001) * 1e-4  # 0.3 s at 10 kHz
PLATEAU = round(0.25 / 1e-4)  # the sample at 0.25 s, 20 ringing time constants after the step


def replaced(**changes) -> servo.ServoParameters:
    return dataclasses.replace(NOMINAL, **changes)


@pytest.fixture(scope="module")
def nominal_profile() -> servo.Trajectory:
    return servo.simulate()


def test_defaults_are_ehsas_reference_set():
    """Every field with a scenario key holds that key's value in ehsa's reference set
    (orifice valve, compressible fluid)."""
    scenario = ehsa.load_scenario("pcomg2", servo.EHSA_OPTIONS)
    for field, key in servo.SCENARIO_KEYS.items():
        block, name = key.split(".")
        assert getattr(NOMINAL, field) == getattr(getattr(scenario, block), name), key


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"torque_motor_loss": 1.0}, "torque_motor_loss = 1.0: must be in [0, 1)"),
        ({"mass": 0.0}, "mass = 0.0: must be > 0"),
        ({"static_friction_growth": -0.1}, "static_friction_growth = -0.1: must be >= 0"),
        ({"dynamic_friction_growth": 0.5}, "the static friction 2000.0 N must be >= the dynamic 2100.0 N"),
        ({"friction_model": "coulomb"}, "friction_model = 'coulomb': must be one of"),
        ({"torque_motor_gain": 60.0}, "must not exceed spool_limit"),
        ({"chamber_volume": 4e-5}, "chamber_volume = 4e-05: must exceed AJ·XJM"),
    ],
)
def test_bad_parameters_are_refused_naming_the_field(changes, message):
    with pytest.raises(ValueError) as refused:
        replaced(**changes)
    assert message in str(refused.value)


def stroke_speed(p: servo.ServoParameters) -> tuple[float, float]:
    """The steady stroke speed [m/s] and load pressure [Pa] with the spool held open at
    ``GM/KFS·(CorMax − ITH)``: both chambers' flows balance the piston and leakage,
    ``KV·XS·√((PS − PR − P12)/2) − (CN + CL)·P12 = AJ·v``, so ``PS − P1 = P2 − PR``, and
    the force balance is ``AJ·P12 = CJ·v + FF(v)``, with ``FF = FDJ`` (stick-slip) or
    ``g(v) + σ2·v`` (LuGre, ``g(v) = FDJ`` at ``v ≫ VS``)."""
    spool = p.spool_gain * (p.current_limit - p.threshold)
    lugre = p.friction_model == "lugre"

    def pressure(v: float) -> float:
        stribeck = p.friction_dynamic + (p.friction_static - p.friction_dynamic) * math.exp(
            -((v / p.stribeck_velocity) ** 2)
        )
        friction = stribeck + p.sigma2 * v if lugre else p.friction_dynamic
        return (p.viscous_coefficient * v + friction) / p.piston_area

    def excess_flow(v: float) -> float:
        p12 = pressure(v)
        drop = (p.supply_effective - p.return_pressure - p12) / 2
        return (
            p.orifice_coefficient * spool * math.sqrt(drop)
            - (p.null_leakage + p.leakage_coefficient) * p12
            - (p.piston_area * v)
        )

    speed = brentq(excess_flow, 0.0, 1.0, xtol=1e-15, rtol=1e-14)
    return speed, pressure(speed)


#: Variants and the signs of their change of the stroke speed and of the load pressure.
STROKE_VARIANTS = {
    "nominal": ({}, 0, 0),
    "viscous friction +30 %": ({"viscous_coefficient": 1300.0}, -1, +1),
    "dynamic friction +30 %": ({"dynamic_friction_growth": 0.3}, -1, +1),
    "supply pressure −30 %": ({"supply_pressure_drop": 0.3}, -1, -1),
    "torque-motor gain −30 %": ({"torque_motor_loss": 0.3}, -1, -1),
    "flow gain −30 %": ({"flow_gain_loss": 0.3}, -1, -1),
    "cross-piston leakage": ({"leakage_coefficient": 1e-12}, -1, -1),
    "torque-motor dead band": ({"threshold": 1e-3}, -1, -1),
    "LuGre, σ2 = 500 N·s/m": ({"friction_model": "lugre", "sigma2": 500.0}, -1, +1),
    "moving mass +20 %": ({"mass": 12.0}, 0, 0),
    "static friction +30 %": ({"static_friction_growth": 0.3}, 0, 0),
}


@pytest.mark.parametrize("variant", STROKE_VARIANTS)
def test_steady_stroke_is_the_orifice_and_force_balance(variant):
    """At full current the jack strokes at the speed where the orifice valve passes the
    piston's flow against the friction's pressure (:func:`stroke_speed`), to 1e-7; each
    variant moves the speed and the pressure the way the balance says."""
    changes, speed_sign, pressure_sign = STROKE_VARIANTS[variant]
    p = replaced(**changes)
    channels = servo.simulate(p, STROKE, NO_LOAD, 0.3).channels(STROKE_TIMES)
    speed, pressure = stroke_speed(p)
    assert channels["dxj"][PLATEAU] == pytest.approx(speed, rel=1e-7)
    assert channels["p12"][PLATEAU] == pytest.approx(pressure, rel=1e-7)
    assert channels["p1"][PLATEAU] + channels["p2"][PLATEAU] == pytest.approx(
        p.supply_effective + p.return_pressure
    )
    nominal_speed, nominal_pressure = stroke_speed(NOMINAL)
    assert np.sign(round((speed - nominal_speed) / nominal_speed, 6)) == speed_sign
    assert np.sign(round((pressure - nominal_pressure) / nominal_pressure, 6)) == pressure_sign


def test_supply_drop_slows_the_stroke_by_the_root_of_the_drop():
    """Supply −30 %: the stroke speed falls nearly as √((0.7·PS − P12)/(PS − P12))."""
    low = servo.simulate(replaced(supply_pressure_drop=0.3), STROKE, NO_LOAD, 0.3).channels(STROKE_TIMES)
    high = servo.simulate(NOMINAL, STROKE, NO_LOAD, 0.3).channels(STROKE_TIMES)
    p12 = high["p12"][PLATEAU]
    expected = math.sqrt((0.7 * NOMINAL.supply_pressure - p12) / (NOMINAL.supply_pressure - p12))
    assert low["dxj"][PLATEAU] / high["dxj"][PLATEAU] == pytest.approx(expected, rel=2e-3)


def test_torque_motor_loss_and_flow_gain_loss_differ_only_in_the_spool():
    """Both scale the flow per ampere, KV·GM/KFS, by the same factor: the position and the
    pressure are the same record, to the integrator's tolerance (0.1 nm, 1e-7 of the
    supply); only the spool's travel tells them apart (by 1 − ℓ, to 1e-8 of XSM)."""
    motor = servo.record(servo.simulate(replaced(torque_motor_loss=0.3)), channels=("xj", "p12", "xs"))
    flow = servo.record(servo.simulate(replaced(flow_gain_loss=0.3)), channels=("xj", "p12", "xs"))
    assert np.abs(motor["xj"] - flow["xj"]).max() < 1e-10
    assert np.abs(motor["p12"] - flow["p12"]).max() < 1e-7 * NOMINAL.supply_pressure
    assert np.abs(motor["xs"] - 0.7 * flow["xs"]).max() < 1e-8 * NOMINAL.spool_limit
    assert np.abs(flow["xs"]).max() > 0.9 * NOMINAL.spool_limit


def ringing_period(p: servo.ServoParameters) -> float:
    """The period [s] of the stroke speed's ringing about its steady value, from the
    zero crossings of ``v − v∞`` between 1 and 30 ms."""
    times = np.linspace(1e-3, 0.03, 29001)
    speed = servo.simulate(p, STROKE, NO_LOAD, 0.03).channels(times)["dxj"] - stroke_speed(p)[0]
    crossings = times[1:][np.diff(np.sign(speed)) != 0]
    return 2 * float(np.mean(np.diff(crossings[1:6])))


def test_moving_mass_sets_the_oil_spring_period():
    """The jack on its two oil columns rings at ω = √(Kh/MJ), Kh = 2·β·AJ²/V0 at the centre
    (within 5 %, the damping and the stroke shift it): the mass +20 % lengthens the
    period by √1.2 (within 1 %)."""
    nominal, heavier = ringing_period(NOMINAL), ringing_period(replaced(mass=12.0))
    stiffness = 2 * NOMINAL.bulk_modulus * NOMINAL.piston_area**2 / NOMINAL.chamber_volume
    assert nominal == pytest.approx(2 * math.pi * math.sqrt(NOMINAL.mass / stiffness), rel=0.05)
    assert heavier / nominal == pytest.approx(math.sqrt(1.2), rel=0.01)


def test_slower_spool_lags_the_stroke_by_the_added_time_constant():
    """With the current saturated the spool follows XS = GM/KFS·CorMax·(1 − e^(−t/TS))
    exactly, and the jack's stroke lags by TS more for a spool twice as slow (within 2 %)."""
    slow = replaced(time_constant=2 * NOMINAL.time_constant)
    nominal = servo.simulate(NOMINAL, STROKE, NO_LOAD, 0.3).channels(STROKE_TIMES)
    slower = servo.simulate(slow, STROKE, NO_LOAD, 0.3).channels(STROKE_TIMES)
    after = STROKE_TIMES[1:200] - 1e-3
    saturated = NOMINAL.spool_gain * NOMINAL.current_limit
    for channels, p in ((nominal, NOMINAL), (slower, slow)):
        opening = saturated * (1 - np.exp(-np.maximum(after, 0) / p.time_constant))
        np.testing.assert_allclose(channels["xs"][1:200], opening, rtol=1e-8, atol=1e-14)
    lag = (nominal["xj"][PLATEAU] - slower["xj"][PLATEAU]) / nominal["dxj"][PLATEAU]
    assert lag == pytest.approx(NOMINAL.time_constant, rel=0.02)


def test_dead_band_holds_an_error_below_it_and_widens_the_ramp_lag(nominal_profile):
    """A command step whose current stays in the dead band (5 µm: 75 µA < ITH = 100 µA)
    never moves the spool or the jack; without it the valve builds the pressure up until
    the jack breaks away (after about 0.12 s, the blocked pressure's lag); on the profile
    the dead band adds to the ramp's following error (by about ITH/GAP = 6.7 µm)."""
    banded = replaced(threshold=1e-4)
    small = servo.PiecewiseLinear((0.0, 1e-3, 1e-3), (0.0, 0.0, 5e-6))
    times = np.arange(3001) * 1e-4
    held = servo.simulate(banded, small, NO_LOAD, 0.3).channels(times)
    assert np.all(held["xj"] == 0.0) and np.all(held["xs"] == 0.0)
    followed = servo.simulate(NOMINAL, small, NO_LOAD, 0.3).channels(times)
    assert followed["xj"][-1] > 2e-6
    ramp = np.arange(round(0.3 / 1e-4), round(0.36 / 1e-4))
    samples = ramp * 1e-4
    lag = {}
    for name, trajectory in (("nominal", nominal_profile), ("banded", servo.simulate(banded))):
        channels = trajectory.channels(samples)
        lag[name] = float(np.mean(channels["com"] - channels["xj"]))
    band = banded.threshold / banded.proportional_gain
    assert 0.5 * band < lag["banded"] - lag["nominal"] < 2 * band


def stuck_samples(trajectory: servo.Trajectory, step: float = 1e-5):
    """Per stuck segment of a stick-slip run, its held position and the channels at the
    samples inside it."""
    for segment in trajectory.segments:
        if segment.mode.motion == 0 and segment.end - segment.start > 2 * step:
            times = np.arange(segment.start + step, segment.end, step)
            yield segment.held_position, trajectory.channels(times)


@pytest.mark.parametrize("growth", [0.0, 0.3])
def test_static_friction_holds_the_jack_exactly_until_breakaway(growth, nominal_profile):
    """While stuck the jack stays exactly put with |Fatt| ≤ FSJ·(1 + g); each breakaway
    that is not at an input's breakpoint happens at |Fatt| = FSJ·(1 + g) (to 1e-7); the
    profile has such creep breakaways in its rests."""
    p = replaced(static_friction_growth=growth)
    trajectory = nominal_profile if growth == 0 else servo.simulate(p)
    for position, channels in stuck_samples(trajectory):
        assert np.all(channels["xj"] == position) and np.all(channels["dxj"] == 0.0)
        assert np.abs(channels["fatt"]).max() <= p.friction_static * (1 + 1e-9)
    breakpoints = set(trajectory.command.breakpoints()) | set(trajectory.load.breakpoints())
    creep = [t for t, name in trajectory.events if name == "breakaway" and t not in breakpoints]
    assert len([t for t in creep if 0.02 < t < 0.15 or t > 0.36]) >= 4
    forces = np.abs(trajectory.channels(np.array(creep))["fatt"])
    np.testing.assert_allclose(forces, p.friction_static, rtol=1e-7)


@pytest.mark.parametrize(("load", "moves"), [(1900.0, False), (2100.0, True)])
def test_a_load_step_breaks_the_jack_away_only_beyond_the_static_friction(load, moves):
    """A load step on the jack at rest (command 0, so the valve stays shut while it is
    held): 1.9 kN < FSJ leaves it exactly at 0 for good, 2.1 kN breaks it away at the
    step, towards negative XJ, until it sticks again."""
    step = servo.PiecewiseLinear((0.0, 0.01, 0.01), (0.0, 0.0, load))
    trajectory = servo.simulate(NOMINAL, NO_LOAD, step, 0.05)
    xj = trajectory.channels(np.arange(501) * 1e-4)["xj"]
    if moves:
        assert trajectory.events[0] == (0.01, "breakaway") and trajectory.events[1][1] == "stick"
        assert np.all(xj[:100] == 0.0) and np.all(np.diff(xj[100:115]) < 0)
    else:
        assert trajectory.events == [] and np.all(xj == 0.0)


def test_friction_work_grows_by_fdj_times_the_distance_slid(nominal_profile):
    """Stick-slip dissipates FDJ·|v| while sliding and nothing at rest: the friction work
    never decreases, each sliding segment moves one way, and the total is FDJ times the
    distance slid (to 1e-8)."""
    times = np.linspace(0.0, servo.PROFILE_DURATION, 60001)
    work = nominal_profile.channels(times)["friction_work"]
    assert np.all(np.diff(work) >= -1e-12) and work[-1] > 1.0
    distance = 0.0
    for segment in nominal_profile.segments:
        if segment.mode.motion != 0:
            inside = nominal_profile.channels(np.linspace(segment.start, segment.end, 200))
            assert np.all(segment.mode.motion * inside["dxj"] >= -1e-12)
            distance += abs(inside["xj"][-1] - inside["xj"][0])
    assert work[-1] == pytest.approx(NOMINAL.friction_dynamic * distance, rel=1e-8)


def linearised_step(p: servo.ServoParameters, step: float, start: float, times: np.ndarray) -> np.ndarray:
    """XJ(t) [m] of the linearised, frictionless loop for a command step: states XS, XJ, v,
    P12 with the orifice valve's gains at null, GQ = KV·√((PS − PR)/2) and the flow–pressure
    coefficient CN, and the centred chambers' 2β/V0 (solved by the matrix exponential)."""
    flow_gain = p.orifice_coefficient * math.sqrt((p.supply_effective - p.return_pressure) / 2)
    chambers = 2 * p.bulk_modulus / p.chamber_volume
    loop = p.spool_gain * p.proportional_gain / p.time_constant
    system = np.array(
        [
            [-1 / p.time_constant, -loop, 0, 0],
            [0, 0, 1, 0],
            [0, 0, -p.viscous_coefficient / p.mass, p.piston_area / p.mass],
            [
                chambers * flow_gain,
                0,
                -chambers * p.piston_area,
                -chambers * (p.null_leakage + p.leakage_coefficient),
            ],
        ]
    )
    final = -np.linalg.solve(system, np.array([loop * step, 0, 0, 0]))
    return np.array([(final - expm(system * (t - start)) @ final)[1] if t >= start else 0.0 for t in times])


def test_small_steps_follow_the_linearised_loop():
    """Without friction a small command step follows the exact response of the loop
    linearised at null to 5e-5 of the step (10 µm), and the gap is the valve's and the
    chambers' nonlinearity: it falls as the step's square (halving the step quarters it)."""
    p = replaced(static_force=0.0, dynamic_force=0.0, leakage_coefficient=1e-13)
    times = np.arange(501) * 1e-4
    gaps = []
    for step in (10e-6, 5e-6):
        command = servo.PiecewiseLinear((0.0, 1e-3, 1e-3), (0.0, 0.0, step))
        xj = servo.simulate(p, command, NO_LOAD, 0.05).channels(times)["xj"]
        gaps.append(np.abs(xj - linearised_step(p, step, 1e-3, times)).max())
    assert gaps[0] < 5e-5 * 10e-6
    assert gaps[0] / gaps[1] == pytest.approx(4.0, rel=0.1)


def test_lugre_creeps_at_rest_within_its_presliding_range(nominal_profile):
    """LuGre never holds the jack exactly: over the rest 200–280 ms it creeps (stick-slip
    does not move at all), by less than its presliding deflection FSJ/σ0 = 20 µm."""
    times = np.arange(round(0.2 / 1e-4), round(0.28 / 1e-4)) * 1e-4
    lugre = servo.simulate(replaced(friction_model="lugre")).channels(times)["xj"]
    coulomb = nominal_profile.channels(times)["xj"]
    assert np.ptp(coulomb) == 0.0
    assert 1e-9 < np.ptp(lugre) < NOMINAL.static_force / NOMINAL.sigma0


def test_two_integrators_agree(nominal_profile):
    """LSODA (multistep, the default) and DOP853 (explicit Runge–Kutta) give the same
    record to 5 nm and 2 mbar: the records are converged far below the agreement
    figures with ehsa."""
    times = np.arange(6001) * 1e-4
    lsoda = nominal_profile.channels(times)
    dop853 = servo.simulate(method="DOP853").channels(times)
    assert np.abs(lsoda["xj"] - dop853["xj"]).max() < 5e-9
    assert np.abs(lsoda["p12"] - dop853["p12"]).max() < 200.0


def test_profile_has_steps_of_both_signs_a_ramp_and_a_load_step():
    command, load = servo.profile()
    times = np.arange(6001) * 1e-4
    jumps = np.diff(command(times))
    assert jumps.max() > 5e-4 and jumps.min() < -5e-4
    ramp = (times > 0.281) & (times < 0.359)
    assert np.allclose(np.diff(command(times[ramp])), 0.0125 * 1e-4)
    assert load(0.4499) == 0.0 and load(0.45) == 5e3 and command(0.02) == 1e-3 and command(0.0199) == 0.0


def test_ehsa_table_puts_each_jump_on_the_grid():
    """A grid t[i] = i·dt that rounds below a jump's time (450000·1e-6 < 0.45) sees the
    plain table's jump a step late; the table for that dt has it at the right index."""
    _, load = servo.profile()
    grid = np.arange(round(0.6 / 1e-6) + 1) * 1e-6
    plain = np.interp(grid, *load.ehsa_table())
    snapped = np.interp(grid, *load.ehsa_table(1e-6))
    assert plain[450000] == 0.0 and plain[450001] == 5e3
    assert snapped[449999] == 0.0 and snapped[450000] == 5e3
    np.testing.assert_array_equal(np.delete(snapped, 450000), np.delete(plain, 450000))


def test_record_sensor_lag_offset_noise_and_rounding(nominal_profile):
    """Each option does what it says: the lag reads the exact value 0.5 ms earlier (the
    initial one before), the offset adds, the noise has its σ (within 5 %) and its seed,
    the rounding lands on multiples of the quantum within half of it."""
    exact = servo.record(nominal_profile, channels=("xj", "p12", "dxj"))
    lagged = servo.record(nominal_profile, channels=("xj", "p12"), delay={"xj": 5e-4}, bias={"p12": -2e5})
    np.testing.assert_allclose(lagged["xj"][5:], exact["xj"][:-5], rtol=1e-9, atol=1e-15)
    assert np.all(lagged["xj"][:5] == 0.0)
    np.testing.assert_allclose(lagged["p12"] - exact["p12"], -2e5, rtol=1e-9)
    noisy = servo.record(nominal_profile, channels=("xj", "p12"), noise={"xj": 2e-7, "p12": 5e4}, seed=3)
    again = servo.record(nominal_profile, channels=("xj", "p12"), noise={"xj": 2e-7, "p12": 5e4}, seed=3)
    other = servo.record(nominal_profile, channels=("xj", "p12"), noise={"xj": 2e-7, "p12": 5e4}, seed=4)
    assert np.std(noisy["xj"] - exact["xj"]) == pytest.approx(2e-7, rel=0.05)
    assert np.std(noisy["p12"] - exact["p12"]) == pytest.approx(5e4, rel=0.05)
    assert np.array_equal(noisy["xj"], again["xj"]) and not np.array_equal(noisy["xj"], other["xj"])
    rounded = servo.record(nominal_profile, channels=("xj",), quantum={"xj": 1e-6})
    steps = rounded["xj"] / 1e-6
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
    assert np.abs(rounded["xj"] - exact["xj"]).max() <= 0.5e-6 * (1 + 1e-9)
    assert exact.t[-1] == pytest.approx(0.6) and exact.t.size == 6001
    with pytest.raises(ValueError, match=r"noise: \['xs'\] not among the recorded channels"):
        servo.record(nominal_profile, noise={"xs": 1.0})


def test_csv_reads_back_in_ehsa_as_the_same_record(nominal_profile, tmp_path):
    measurement = servo.record(nominal_profile, noise={"xj": 2e-7}, seed=1)
    path = servo.write_csv(measurement, tmp_path / "bench.csv")
    read = ehsa.read_measurement(path)
    assert sorted(read.channels) == sorted(measurement.channels)
    assert np.array_equal(read.t, measurement.t)
    for name in measurement.channels:
        assert np.array_equal(read[name], measurement[name]), name
    assert [p.name for p in tmp_path.iterdir()] == ["bench.csv"]


# Agreement with ehsa: the same servo (orifice valve, compressible fluid, stick-slip, P
# control) under the same profile, ehsa's tables holding each jump at its grid index
# (servo.ehsa_overrides).


def ehsa_run(dt: float, method: str, output_dt: float) -> ehsa.Result:
    return ehsa.simulate(ehsa.load_scenario("pcomg2", servo.ehsa_overrides(dt, method, output_dt)))


def differences(result: ehsa.Result, exact: dict, until: float = math.inf) -> tuple[float, float]:
    return servo.largest_differences(result.t, result.xj, result.channels["p12"], exact, until)


@pytest.fixture(scope="module")
def exact_profile(nominal_profile) -> dict:
    times = np.arange(6001) * 1e-4
    channels = nominal_profile.channels(times)
    channels["t"] = times
    return channels


def test_the_profile_stays_inside_ehsas_pressure_range(exact_profile):
    """ehsa holds the chambers within [PR, PS] and takes a reversed drop as 0; the
    profile never needs either, so both models solve the same equations."""
    for chamber in ("p1", "p2"):
        assert NOMINAL.return_pressure < exact_profile[chamber].min()
        assert exact_profile[chamber].max() < NOMINAL.supply_pressure


def test_ehsa_fixed_step_converges_to_the_independent_record(nominal_profile, exact_profile):
    """The reference stepping at dt = 1e-6 and 1e-7 s: the same 56 sticks and breakaways,
    their times converging at first order (the largest gap, at a creep breakaway, falls
    more than 5×, below 1 ms); the record's largest gaps shrink, and more than 10× before
    the ramp, to under 0.1 µm and 0.02 bar there."""
    mine = np.array([t for t, name in nominal_profile.events if name in ("stick", "breakaway")])
    gaps, timing, early = {}, {}, {}
    for dt in (1e-6, 1e-7):
        result = ehsa_run(dt, "fixed-step", 1e-6)
        switches = servo.switch_times(result.t, result.channels["dxj"])
        assert switches.size == mine.size
        timing[dt] = np.abs(switches - mine).max()
        gaps[dt] = differences(result, exact_profile)
        early[dt] = differences(result, exact_profile, until=0.28)
    assert timing[1e-7] < timing[1e-6] / 5 and timing[1e-7] < 1e-3
    assert gaps[1e-7][0] < gaps[1e-6][0] and gaps[1e-7][1] < gaps[1e-6][1]
    assert early[1e-7][0] < early[1e-6][0] / 10 and early[1e-7][1] < early[1e-6][1] / 10
    assert early[1e-7][0] < 1e-7 and early[1e-7][1] < 2e3


def test_ehsa_second_order_method_converges_to_the_independent_record(exact_profile):
    """The trapezoidal method at dt = 1e-6, 5e-7, 2.5e-7 s: the largest gaps fall by more
    than 3× per halving (second order), and at the finest step they are within twice the
    method's own Richardson error estimate, |x(2h) − x(h)|/3, of the independent record,
    plus its 5 nm: ehsa converges to it, not beside it."""
    steps = (1e-6, 5e-7, 2.5e-7)
    positions, gaps = {}, {}
    for dt in steps:
        result = ehsa_run(dt, "trapezoidal", 1e-4)
        positions[dt], gaps[dt] = result.xj, differences(result, exact_profile)
    for coarse, fine in itertools.pairwise(steps):
        assert gaps[fine][0] < gaps[coarse][0] / 3 and gaps[fine][1] < gaps[coarse][1] / 3
    richardson = np.abs(positions[5e-7] - positions[2.5e-7]).max() / 3
    assert gaps[2.5e-7][0] <= 2 * richardson + 5e-9
