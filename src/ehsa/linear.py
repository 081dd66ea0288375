"""The linearised servomechanism: the frictionless, unsaturated model as an LTI system.

Inputs ``(Com, FR)`` [m, N], output ``XJ`` [m]; the valve's gains at null (``GP``, ``GQ``;
the orifice characteristic's implied ones), piston leakage, the aerodynamic spring and
each controller, spool and fluid option. The states are assembled by name, each
derivative a linear combination of states and inputs::

    controller   u = GAP·E + I + D − GDJ·DXJ,  E = Com − XJ
                 dI/dt = GI·E (pi, pid);  D = GD·(E − w)/TF, dw/dt = (E − w)/TF (pd, pid;
                 with TF = 0, D = −GD·DXJ)
    spool        XS = K·u;  dXS/dt = (K·u − XS)/TS;  or  d²XS/dt² = ωS²·(K·u − XS) − 2ζS·ωS·dXS/dt
    jack         MJ·dDXJ/dt = AJ·P12 − CJ·DXJ − FR − KA·XJ
    pressure     P12 = GP·(XS − AJ·DXJ/GQ)/(1 + GP·CL/GQ)   (incompressible)
                 dP12/dt = (2β/V0)·(GQ·XS − (GQ/GP + CL)·P12 − AJ·DXJ)   (compressible)

with ``K = GM/KFS``. Digital sampling, sensor effects and the torque motor's
imperfections are left out (they are not linear time-invariant).
"""

import numpy as np
from scipy import signal


def linear_system(scenario) -> signal.StateSpace:
    """The LTI system of a servomechanism scenario, from ``(Com, FR)`` to ``XJ``: each
    block's record gives its part (the controller's current, the spool's position, the
    fluid's pressure, each with its states), and the jack closes the loop.

    Parameters
    ----------
    scenario : Scenario
        Degradations folded in; friction, saturations and the digital loop left out.

    Returns
    -------
    scipy.signal.StateSpace
        Inputs ``Com`` [m] and ``FR`` [N], output ``XJ`` [m], states by name (``xj``,
        ``v``, then each block's).
    """
    derivatives, _ = scenario.effective().linear_loop()
    states = list(derivatives)
    A = np.zeros((len(states), len(states)))
    B = np.zeros((len(states), 2))
    for i, state in enumerate(states):
        for name, value in derivatives[state].items():
            if name in ("com", "fr"):
                B[i, ("com", "fr").index(name)] += value
            else:
                A[i, states.index(name)] += value
    C = np.zeros((1, len(states)))
    C[0, states.index("xj")] = 1.0
    return signal.StateSpace(A, B, C, np.zeros((1, 2)))


def frequency_response(system: signal.StateSpace, frequencies_hz: np.ndarray) -> np.ndarray:
    """The complex frequency response ``XJ/Com = C·(jω·I − A)⁻¹·B`` of ``system`` at
    ``frequencies_hz`` (0 included: the DC gain), solved directly, without
    transfer-function polynomials."""
    identity = np.eye(system.A.shape[0])
    return np.array(
        [
            (system.C @ np.linalg.solve(2j * np.pi * f * identity - system.A, system.B[:, 0]))[0]
            for f in np.atleast_1d(np.asarray(frequencies_hz, float))
        ]
    )


def command_response(scenario, frequencies_hz: np.ndarray) -> np.ndarray:
    """:func:`frequency_response` of ``scenario``'s linearised model."""
    return frequency_response(linear_system(scenario), frequencies_hz)


def bandwidth(system: signal.StateSpace) -> float | None:
    """The −3 dB bandwidth of ``XJ/Com`` [Hz]: the lowest frequency where the gain is 3 dB
    below the DC gain, found on a log grid that spans the system's poles and refined to
    rounding by Brent's method on the gain; None if it never falls that far."""
    from scipy.optimize import brentq

    dc = abs(frequency_response(system, [0.0])[0])
    poles = np.abs(np.linalg.eigvals(system.A))
    poles = poles[poles > 0]
    if not dc > 0 or not np.isfinite(dc) or not poles.size:
        return None
    target = np.log(dc) - 3 / 20 * np.log(10)

    def excess(log_f: float) -> float:
        return float(np.log(abs(frequency_response(system, [10**log_f])[0])) - target)

    grid = np.linspace(np.log10(poles.min() / (2 * np.pi)) - 3, np.log10(poles.max() / (2 * np.pi)) + 3, 600)
    values = np.log(np.abs(frequency_response(system, 10**grid))) - target
    below = np.flatnonzero(values < 0)
    if not below.size or below[0] == 0:
        return None
    j = below[0]
    return float(10 ** brentq(excess, grid[j - 1], grid[j], xtol=1e-14, rtol=1e-15))
