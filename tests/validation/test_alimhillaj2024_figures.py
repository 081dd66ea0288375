"""The paper's Figures 10-15 and SPEC §6's test vectors.

Alimhillaj, Lamani, Dalla Vedova, "Simulation of an Aerospace Electrohydraulic
Servomechanism, with different Coulomb Friction models", J. Phys.: Conf. Ser. 2716
(2024) 012052, doi:10.1088/1742-6596/2716/1/012052, §3 (Results), Figs. 10-15.

The paper reports the error's sign change at about 0.021 s (PCOMG2) and the load case's
peak at about 0.017 s; the proposed model then rests exactly with a persistent, constant
error, the hyperviscous and discontinuous models converge slowly, the discontinuous one
with a velocity reversal at nearly every step. The numbers are SPEC §6's vectors for the
reference parameter set (SPEC §7) at dt = 1e-6 s, with SPEC §6's tolerances.
"""

import numpy as np
import pytest

import ehsa
from tests.conftest import EVERY_STEP

TIME_TOLERANCE = 0.0003  # [s]


def test_pcomg2_stick_slip_fig10(run):
    m = run("pcomg2").metrics
    assert m["error_sign_change_time"] == pytest.approx(0.01915, abs=TIME_TOLERANCE)
    assert m["rest_time"] == pytest.approx(0.02224, abs=TIME_TOLERANCE)
    assert m["final_error"] == pytest.approx(-1.000e-6, rel=0.03)
    assert m["velocity_reversals"] == 0
    assert m["steps"] == 60000


def test_pcarg2_stick_slip_fig13(run):
    m = run("pcarg2").metrics
    assert m["error_sign_change_time"] is None
    assert m["rest_time"] == pytest.approx(0.01787, abs=TIME_TOLERANCE)
    assert m["final_error"] == pytest.approx(6.394e-6, rel=0.03)
    assert m["velocity_reversals"] == 0


@pytest.mark.parametrize("preset", ["pcomg2", "pcarg2", "pcarg2-ls"])
def test_proposed_models_rest_exactly_with_a_constant_error(run, preset):
    """After ``rest_time`` the velocity is exactly 0.0 and XJ and the error never change."""
    r = run(preset, EVERY_STEP)
    rest = np.searchsorted(r.t, r.metrics["rest_time"])
    assert rest < r.t.size - 1000
    assert np.all(r.dxj[rest:] == 0.0)
    assert np.all(r.xj[rest:] == r.xj[rest])
    assert np.all(r.err[rest:] == r.metrics["final_error"])
    assert r.dxj[rest - 1] != 0.0


def test_pcarg2_rest_error_lies_in_the_static_band(run):
    """At rest the spool has settled, ``AJ·P12 = K·Err``, and static friction holds
    ``|K·Err − FR| ≤ FSJ``; without friction the error would be ``FR/K``."""
    r = run("pcarg2")
    s = r.scenario
    k, fr, fsj = s.position_stiffness, s.load.amplitude, s.friction.static_force
    assert k == pytest.approx(1.05e9)
    assert (fr - fsj) / k <= r.metrics["final_error"] <= (fr + fsj) / k
    assert abs(r.metrics["final_error"] - fr / k) > 0.5e-6


def assert_same_start_as_proposed(metrics, proposed):
    """ "No noticeable distinctions are observed until the overshoot peak"."""
    if proposed["error_sign_change_time"] is None:
        assert metrics["error_sign_change_time"] is None
    else:
        assert metrics["error_sign_change_time"] == pytest.approx(
            proposed["error_sign_change_time"], abs=TIME_TOLERANCE
        )


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_discontinuous_chatters_figs12_15(run, case):
    md = run(f"{case}-md").metrics
    assert md["rest_time"] is None
    assert md["velocity_reversals"] > 10_000
    assert_same_start_as_proposed(md, run(case).metrics)


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_hyperviscous_never_rests_figs11_14(run, case):
    mv = run(f"{case}-mv").metrics
    assert mv["rest_time"] is None
    assert mv["velocity_reversals"] <= 5
    assert_same_start_as_proposed(mv, run(case).metrics)


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_discontinuous_lands_on_the_frictionless_answer_at_this_step(run, case):
    """SPEC §6: at dt = 1e-6 the chattering has zero mean friction."""
    md = run(f"{case}-md").metrics["final_error"]
    frictionless = run(case, {"friction.model": "none"}).metrics["final_error"]
    assert md == pytest.approx(frictionless, abs=0.02e-6)


def test_excessive_hyperviscous_gain_chatters_and_warns():
    """The paper: "if an excessively high viscous constant is chosen, a similar
    instability may be observed"; dt·(c + CHV)/MJ = 2.7 ≥ 2 at CHV = 2e7."""
    scenario = ehsa.load_scenario("pcomg2-mv", {"friction.viscous_gain": 2e7})
    with pytest.warns(ehsa.StabilityWarning, match=r"7\.407e-07 s") as caught:
        m = ehsa.simulate(scenario).metrics
    assert "friction.viscous_gain" in str(caught[0].message)
    assert m["rest_time"] is None
    assert m["velocity_reversals"] > 10_000


def test_reference_hyperviscous_gain_does_not_warn(recwarn, run):
    run("pcomg2-mv", {"solver.duration": 0.001})
    assert not [w for w in recwarn if issubclass(w.category, ehsa.StabilityWarning)]
