"""The friction laws of SPEC §3, directly and through the servo.

Laws: Alimhillaj, Lamani, Dalla Vedova, J. Phys.: Conf. Ser. 2716 (2024) 012052,
doi:10.1088/1742-6596/2716/1/012052, Eq. 4-7 and §2.5.1.
"""

import numpy as np
import pytest

from ehsa.blocks import FRICTION_LAWS
from ehsa.coefficients import kernel_id
from ehsa.core import stepping as kernel
from tests.conftest import EVERY_STEP

FSJ, FDJ, CHV, ETA_OPP, ETA_AID = 2000.0, 1400.0, 1e6, 0.9, 0.9
COEFFS = kernel.FrictionCoeffs(
    FSJ, FDJ, CHV, ETA_OPP, ETA_AID, DV=1e-4, VS=1e-3, sigma0=1e8, sigma1=6e4, alpha=1.0
)


def ff(model, v, fatt, fr=0.0, z=0.0, coeffs=COEFFS):
    return kernel.friction_force(kernel_id(FRICTION_LAWS[model]), v, fatt, fr, z, coeffs)


@pytest.mark.parametrize(
    "v, fatt, expected",
    [
        (0.0, 1234.5, 1234.5),  # held: friction balances Fatt exactly
        (0.0, -FSJ, -FSJ),  # held up to the threshold itself
        (0.0, 2500.0, FSJ),  # breakaway
        (0.0, -2500.0, -FSJ),
        (1e-9, -5000.0, FDJ),  # sliding: opposes v, whatever Fatt
        (-0.3, 5000.0, -FDJ),
    ],
)
def test_stick_slip_law_eq4(v, fatt, expected):
    assert ff("stick-slip", v, fatt) == expected


def test_static_branch_gives_an_exactly_zero_velocity_update():
    """SPEC §3: V' = 0 + dt·(Fatt − FF)/MJ must be exactly 0.0."""
    for fatt in np.linspace(-FSJ, FSJ, 1001):
        assert 0.0 + 1e-6 * (fatt - ff("stick-slip", 0.0, fatt)) / 10.0 == 0.0


def test_discontinuous_law():
    assert ff("discontinuous", 0.0, 1500.0) == 0.0
    assert ff("discontinuous", 1e-12, -1e5) == FDJ
    assert ff("discontinuous", -2.0, 0.0) == -FDJ


def test_hyperviscous_law_is_viscous_then_saturates():
    assert ff("hyperviscous", 1e-4, 0.0) == pytest.approx(CHV * 1e-4)
    assert ff("hyperviscous", -1e-4, 0.0) == pytest.approx(-CHV * 1e-4)
    assert ff("hyperviscous", 0.01, 0.0) == FDJ
    assert ff("hyperviscous", -0.01, 0.0) == -FDJ
    assert ff("hyperviscous", 0.0, 1500.0) == 0.0


def test_none_law():
    assert ff("none", 0.3, 1500.0, 8000.0) == 0.0


class TestLoadSensitive:
    """Eq. 6-7: ``ΔF = (1/ηopp − 1)·|FR|`` opposing, ``(1 − ηaid)·|FR|`` aiding; the load
    opposes motion in direction ``d`` when ``FR·d > 0``."""

    FR = 8000.0
    OPPOSING = (1 / ETA_OPP - 1) * FR  # 888.9 N
    AIDING = (1 - ETA_AID) * FR  # 800 N

    def test_zero_load_is_stick_slip(self):
        for v, fatt in [(0.0, 1999.0), (0.0, 2001.0), (0.2, 0.0), (-0.2, 0.0), (0.0, -3e3)]:
            assert ff("load-sensitive", v, fatt, 0.0) == ff("stick-slip", v, fatt)

    def test_sliding_against_the_load(self):
        # FR > 0 pushes towards −XJ: moving towards +XJ opposes it
        assert ff("load-sensitive", 0.1, 0.0, self.FR) == pytest.approx(FDJ + self.OPPOSING)

    def test_sliding_with_the_load(self):
        assert ff("load-sensitive", -0.1, 0.0, self.FR) == pytest.approx(-(FDJ + self.AIDING))

    def test_static_band_is_raised_in_each_direction(self):
        # impending motion towards +XJ, against the load: held up to FSJ + 888.9 N
        assert ff("load-sensitive", 0.0, FSJ + self.OPPOSING - 1.0, self.FR) == FSJ + self.OPPOSING - 1.0
        assert ff("load-sensitive", 0.0, FSJ + self.OPPOSING + 1.0, self.FR) == pytest.approx(
            FSJ + self.OPPOSING
        )
        # impending motion towards −XJ, with the load: held up to FSJ + 800 N
        assert ff("load-sensitive", 0.0, -(FSJ + self.AIDING - 1.0), self.FR) == -(FSJ + self.AIDING - 1.0)
        assert ff("load-sensitive", 0.0, -(FSJ + self.AIDING + 1.0), self.FR) == pytest.approx(
            -(FSJ + self.AIDING)
        )


def test_load_sensitive_reduces_to_stick_slip_at_zero_load(run):
    a, b = run("pcomg2", EVERY_STEP), run("pcomg2", {**EVERY_STEP, "friction.model": "load-sensitive"})
    for name in ("xj", "dxj", "xs", "p12", "ff"):
        assert np.array_equal(getattr(a, name), getattr(b, name))
    assert a.metrics == b.metrics


def test_load_sensitive_holds_a_load_that_breaks_stick_slip_away(run):
    """FR = 2100 N > FSJ breaks the stick-slip jack away; the load-sensitive band
    FSJ + (1 − ηaid)·FR = 2210 N holds it."""
    load = {"load.amplitude": 2100.0, "solver.duration": 0.02}
    assert np.any(run("pcarg2", load).xj != 0.0)
    held = run("pcarg2-ls", load)
    assert np.all(held.xj == 0.0) and np.all(held.dxj == 0.0)
    assert np.array_equal(held.ff, held.fatt)


@pytest.mark.parametrize("eta_aid", [0.0, -0.5])
def test_irreversible_drive_holds_an_aiding_load(run, eta_aid):
    r = run("pcarg2-ls", {"friction.aiding_efficiency": eta_aid, "solver.duration": 0.02})
    assert r.fr[-1] == 8000.0 > r.scenario.friction.static_force
    assert np.all(r.xj == 0.0) and np.all(r.dxj == 0.0)


def test_pcarg2_load_sensitive_rests_inside_the_raised_band(run):
    r = run("pcarg2-ls")
    s = r.scenario
    k, fr, fsj = s.position_stiffness, s.load.amplitude, s.friction.static_force
    aid = (1 - s.friction.aiding_efficiency) * fr
    opp = (1 / s.friction.opposing_efficiency - 1) * fr
    assert (fr - fsj - aid) / k <= r.metrics["final_error"] <= (fr + fsj + opp) / k
    assert r.metrics["final_error"] < (fr - fsj) / k  # outside the stick-slip band


@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_static_friction_holds_exactly_while_the_active_force_is_below_fsj(run, case):
    """Every step at rest with ``|Fatt| ≤ FSJ`` stays at rest; above it, it breaks away."""
    r = run(case, EVERY_STEP)
    at_rest = r.dxj[:-1] == 0.0
    below = np.abs(r.fatt[:-1]) <= r.scenario.friction.static_force
    assert np.any(at_rest & below) and np.any(at_rest & ~below)
    assert np.all(r.dxj[1:][at_rest & below] == 0.0)
    assert np.all(r.dxj[1:][at_rest & ~below] != 0.0)


def test_a_load_below_fsj_never_moves_the_jack(run):
    r = run("pcarg2", {"load.amplitude": 1999.0, "solver.duration": 0.02})
    assert np.all(r.xj == 0.0)
    assert np.array_equal(r.ff, r.fatt)


MEMORYLESS = ["stick-slip", "load-sensitive", "discontinuous", "hyperviscous", "none", "stribeck"]


@pytest.mark.parametrize("model", MEMORYLESS)
@pytest.mark.parametrize("case", ["pcomg2", "pcarg2"])
def test_friction_dissipates(run, model, case):
    """``FF·DXJ ≥ 0`` at every step for the laws without memory (SPEC §3's and
    Stribeck's), so the friction work is non-negative. (Bristle laws store energy and
    give it back within a cycle; Karnopp's band lets friction balance the active force
    while the velocity is small but not zero.)"""
    r = run(case, {**EVERY_STEP, "friction.model": model})
    assert np.all(r.ff * r.dxj >= 0.0)
    assert r.metrics["friction_work"] >= 0.0
    if model != "none":
        assert r.metrics["friction_work"] > 0.0
