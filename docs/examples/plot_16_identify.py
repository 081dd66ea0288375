"""
Identifying the degraded parameters from the bench record
=========================================================

The previous example showed that the bench record ``bench-17.csv`` does not fit the
healthy servo. :func:`ehsa.identify` finds which parameters have drifted and by how
much. Its fit file, ``examples/identify/fit.toml``, names the model (``pcomg2``), the
record and its columns, the measured channels that drive the model (command and load),
the outputs compared with their noise σ (position 0.2 µm, pressure 0.5 bar), the
unknowns with their bounds (dynamic friction, torque-motor loss, viscous
coefficient) and, for diagnosis, a threshold per parameter beyond which it is a fault.

The cost is ``χ² = Σ ((model − measured)/σ)²`` over every output at every sample; the
covariance of the estimates comes from the Jacobian at the optimum, hence a standard
deviation and a 95 % interval per parameter, and for each threshold the probability
that the true value lies beyond it. ``χ²/N`` near 1 says the residuals are as large as
the stated noise: the model explains the record.

The record was made (``examples/identify/make_record.py``) by ehsa itself with a dynamic
friction of 1650 N and a torque-motor loss of 0.12, the viscous coefficient left at the
reference 1000 N·s/m, plus noise.
"""

# sphinx_gallery_capture_repr = ()

from pathlib import Path

import matplotlib.pyplot as plt

import ehsa

fit_file = Path("../../examples/identify/fit.toml")  # from docs/examples, where the gallery runs it
print(fit_file.read_text())

# %%
# The fit
# -------
#
# The file asks for the global search (differential evolution over the bounds, then a
# polish), about two thousand runs, as ``ehsa identify examples/identify/fit.toml``
# runs it. To keep this page quick, the override below asks for the local method
# instead, bounded least squares from the scenario's own values (the healthy servo),
# which here reaches the same optimum in a few dozen runs.

fit = ehsa.identify(fit_file, {"optimizer.method": "local"})
print(
    f"{'converged' if fit.converged else 'NOT converged: ' + fit.message}; "
    f"χ²/N = {fit.chi2_per_point:.3f} over {fit.points} "
    f"points; {fit.evaluations} runs in {fit.wall_time:.1f} s"
)
print(f"{'parameter':32} {'start':>9} {'value':>11} {'std':>10} {'95 % interval':>23}  identifiable")
for key, e in fit.parameters.items():
    print(
        f"{key:32} {e.start:9.4g} {e.value:11.6g} {e.std:10.3g} [{e.ci95[0]:10.6g}, {e.ci95[1]:10.6g}]  "
        f"{'yes' if e.identifiable else 'no: ' + e.reason}"
    )
print("correlation of the estimates:")
print(fit.correlation.round(3))
for name, rms in fit.rms.items():
    print(f"RMS residual of {name}: {rms:.3g} (σ = {fit.fit.spec.outputs[name]:g})")

# %%
# Each estimate against the value the record was made with (``make_record.py``), in
# standard deviations. The viscous coefficient is the least precise, and it correlates
# with the dynamic friction: both brake the moving jack.

MADE_WITH = {
    "friction.dynamic_force": 1650.0,
    "degradation.torque_motor_loss": 0.12,
    "actuator.viscous_coefficient": 1000.0,
}
for key, e in fit.parameters.items():
    print(f"{key:32} {(e.value - MADE_WITH[key]) / e.std:+.2f} std from {MADE_WITH[key]:g}")

# %%
# Diagnosis
# ---------
#
# Each threshold of the fit file: its verdict (a fault or healthy where the estimate
# is identifiable, else inconclusive, with the reason) and the probability
# ``Φ((value − limit)/std)`` that the true value lies beyond it.

for key, d in fit.diagnosis.items():
    said = d["verdict"].upper() if d["verdict"] == "fault" else d["verdict"]
    why = f"; {d['reason']}" if d.get("reason") else ""
    print(f"{key}: {said} ({d['direction']} {d['threshold']:g}: probability {d['probability']:.3f}{why})")

# %%
# The fit's figure: each output measured (grey), from the start (the healthy servo,
# dashed) and fitted, and the fitted residuals in units of σ, inside the ±2σ band.

fig = fit.plot()
plt.figure(fig)

# %%
# The identified scenario is a scenario like any other: here its torque-motor gain and
# friction beside the reference's. (``fit.write(folder)`` saves it as
# ``identified.toml`` with the measured command and load as tables, and the fit as
# JSON, a figure and a Markdown report.)

healthy = ehsa.load_scenario("pcomg2")
print(
    f"dynamic friction      {healthy.friction.dynamic_force:8.1f} "
    f"N   → {fit.scenario.friction.dynamic_force:8.1f} N"
)
print(
    f"torque-motor loss     {healthy.degradation.torque_motor_loss:8.3f} "
    f"    → {fit.scenario.degradation.torque_motor_loss:8.3f}"
)
print(
    f"viscous coefficient   {healthy.actuator.viscous_coefficient:8.1f} "
    f"N·s/m → {fit.scenario.actuator.viscous_coefficient:8.1f} N·s/m"
)

plt.show()
