"""The quality of a fit: whether the fitted model is adequate to the record, and why not.

Three tests per output, each on the σ-weighted residuals ``e = (model + offset −
measured)/σ``, and the optimizer's own verdict:

- **χ²/N**, the mean of ``e²`` over the fitted samples: at most :data:`ADEQUATE_CHI2`
  (the residuals are about the noise the fit file states, ``χ²/N ≈ 1``).
- **Whiteness**: the Ljung–Box statistic over ``m`` lags (Ljung & Box 1978,
  doi:10.1093/biomet/65.2.297),

  .. math:: Q = n(n+2)\\sum_{k=1}^{m} \\frac{\\hat\\rho_k^2}{n-k},
            \\qquad \\hat\\rho_k = \\frac{\\sum_{t>k} z_t z_{t-k}}{\\sum_t z_t^2},

  ``z`` the centred residuals, ``m = min(`` :data:`WHITENESS_LAGS` ``, n/5)``, and its
  p-value from the χ² distribution with ``m`` degrees of freedom (scipy.stats.chi2).
  At 10 kHz even a slight, smooth model error makes ``p`` vanish: the test then says
  only that the error is there, not that it matters. So correlated residuals fail the
  model only where the test is significant (``p <`` :data:`WHITENESS_LEVEL`) *and*
  their correlated part is large: ``γ₁ = mean(e_t e_{t−1})`` (the part of ``χ²/N`` that
  carries over from one sample to the next; white noise adds none) above
  :data:`CORRELATED_LIMIT` ``= ADEQUATE_CHI2 − 1``, the model error the χ² test allows
  with the stated σ. The two tests then agree where the σ are right; where they
  overstate the noise, ``χ²/N`` passes and the whiteness test still sees the model's
  error. Significant but small correlation is a warning, not a failure.
- **Held out** (``[validation]``): ``χ²/N`` on a time window the fit skipped, or on a
  second record run with the fitted parameters, at most :data:`ADEQUATE_CHI2`: a
  model that follows the fitted part only by bending its parameters fails there.
- **Converged**: the optimizer ended on its own criterion, not on its budget
  (the identification says why not).

Limits: the whiteness test assumes the sensors' noise is white at the record's rate (a
filtered sensor's is not: its residuals look correlated at the truth), and ``γ₁``
measures a model error only where it changes slowly against the sampling (a record
sampled at the servo's bandwidth underrates it). A window joins the fitted samples on
its two sides in ``ρ̂_k`` (the pairs across it are left out).
"""

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.stats import chi2 as chi_squared

from ..errors import ScenarioError
from ..measurement import Measurement, Measurements
from ..records import Record, on_record
from .fitfile import Fit
from .joint import JointObjective, RecordFit, parts_of
from .objective import Objective

#: χ²/N above this (per output, fitted or held out): the model leaves more than the
#: noise in the record.
ADEQUATE_CHI2 = 1.5
#: The most lags of the Ljung–Box test (a fifth of the samples where fewer).
WHITENESS_LAGS = 20
#: The Ljung–Box test finds the residuals correlated at p below this.
WHITENESS_LEVEL = 0.01
#: Correlated residuals fail the model where their lag-1 autocovariance ``γ₁`` (in σ²)
#: exceeds this: the model error the χ² test allows.
CORRELATED_LIMIT = ADEQUATE_CHI2 - 1.0
#: The fewest samples a held-out window holds, and leaves to fit.
HELD_OUT_SAMPLES = 20


def ljung_box(e: np.ndarray, lags: int, kept: np.ndarray | None = None) -> tuple[float, float]:
    """The Ljung–Box statistic ``Q`` of the residuals ``e`` over ``lags`` lags and its
    p-value (see the module); only the samples ``kept`` count (pairs across the others
    are left out). Residuals that do not vary: ``Q = 0``, ``p = 1``.

    References
    ----------
    G. M. Ljung, G. E. P. Box, "On a measure of lack of fit in time series models",
    Biometrika 65(2), 297–303 (1978), doi:10.1093/biomet/65.2.297.
    """
    kept = np.ones(e.size, bool) if kept is None else kept
    n = int(np.count_nonzero(kept))
    z = np.where(kept, e - np.mean(e[kept]), 0.0)
    power = float(z @ z)
    if not power > 0:
        return 0.0, 1.0
    k = np.arange(1, lags + 1)
    rho = np.array([z[j:] @ z[:-j] for j in k]) / power
    q = float(n * (n + 2) * np.sum(rho**2 / (n - k)))
    return q, float(chi_squared.sf(q, lags))


@dataclass(frozen=True)
class OutputQuality:
    """One output's tests: ``χ²/N`` and RMS error [SI] over the fitted samples, the
    lag-1 autocovariance ``correlated`` (γ₁, in σ²), the Ljung–Box ``ljung_box`` (Q) over
    ``lags`` with its ``p_value``, and ``χ²/N`` and RMS on the held-out part (None
    without ``[validation]``)."""

    chi2_per_point: float
    rms: float
    correlated: float
    ljung_box: float
    lags: int
    p_value: float
    held_out_chi2_per_point: float | None = None
    held_out_rms: float | None = None


@dataclass(frozen=True)
class Quality:
    """The fit's quality: each output's tests (:class:`OutputQuality`), what was held
    out (``held_out``: ``""`` for nothing), whether the optimizer ``converged``, the
    verdict ``adequate`` and why not (``reasons``), and ``warnings`` that do not fail it."""

    outputs: dict[str, OutputQuality]
    held_out: str
    converged: bool
    adequate: bool
    reasons: list[str]
    warnings: list[str]

    def to_dict(self) -> dict[str, Any]:
        """What ``fit.json``'s ``quality`` holds."""
        return {
            "outputs": {name: vars(q) for name, q in self.outputs.items()},
            "held_out": self.held_out,
            "converged": self.converged,
            "adequate": self.adequate,
            "reasons": self.reasons,
            "warnings": self.warnings,
        }

    def summary(self) -> list[str]:
        """The verdict, then each reason and warning, a line each."""
        head = "model adequate" if self.adequate else "model inadequate"
        return [head, *(f"  {r}" for r in self.reasons), *(f"  warning: {w}" for w in self.warnings)]


def quality_lines(quality: Quality, sigma: dict[str, float]) -> list[str]:
    """The quality as Markdown: the verdict and its reasons, each output's tests."""
    if quality.adequate:
        passed = "χ²/N, whiteness and " + quality.held_out if quality.held_out else "χ²/N and whiteness"
        verdict = [f"**Model adequate**: every output passes its {passed}."]
    else:
        verdict = ["**Model inadequate**:", "", *(f"- {r}" for r in quality.reasons)]
    lines = [*verdict, *(["", *(f"- warning: {w}" for w in quality.warnings)] if quality.warnings else [])]
    held = quality.held_out or "held out"
    lines += [
        "",
        f"| output | σ | RMS error | χ²/N | γ₁ [σ²] | Ljung–Box Q (lags) | p | {held}: χ²/N | RMS |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, q in quality.outputs.items():
        outside = (
            "— | —"
            if q.held_out_chi2_per_point is None
            else f"{q.held_out_chi2_per_point:.4g} | {q.held_out_rms:.3g}"
        )
        lines.append(
            f"| `{name}` | {sigma[name]:.3g} | {q.rms:.3g} | {q.chi2_per_point:.4g} | {q.correlated:.3g} | "
            f"{q.ljung_box:.4g} ({q.lags}) | {q.p_value:.2g} | {outside} |"
        )
    return lines


# ------------------------------------------------------------------ held out
@dataclass(frozen=True, eq=False)
class HeldOut:
    """What a fit holds out of its record (``[validation]``): the samples it fits
    (``kept``; None: all of every record), a second record to judge it on (``record``),
    and ``label``, its name."""

    kept: np.ndarray | None = None
    record: Record | None = None
    label: str = ""


def held_out(fit: Fit, measurement: Measurement) -> HeldOut:
    """The fit file's ``[validation]`` on ``measurement``, checked: a window within the
    record (one record: of several, hold one out as ``record``) that holds and leaves
    :data:`HELD_OUT_SAMPLES` samples at least, or a second record with the inputs and
    outputs the fit compares."""
    validation = fit.spec.validation
    if validation is None:
        return HeldOut()
    if validation.window is not None:
        t0, t1 = validation.window
        given = f"validation.window = [{t0:g}, {t1:g}]"
        if isinstance(measurement, Measurements):
            raise ScenarioError(
                f"{given}: a window holds out part of one record, and this fit has "
                f"{len(measurement.parts)}; hold one of them out instead (validation.record)"
            )
        t = measurement.t
        if t0 < t[0] or t1 > t[-1]:
            raise ScenarioError(f"{given}: must lie within the record's span [{t[0]:g}, {t[-1]:g}] s")
        inside = (t >= t0) & (t <= t1)
        held, left = int(np.count_nonzero(inside)), int(np.count_nonzero(~inside))
        if min(held, left) < HELD_OUT_SAMPLES:
            raise ScenarioError(
                f"{given}: holds {held} of the record's {t.size} samples; it must hold and leave "
                f"{HELD_OUT_SAMPLES} at least"
            )
        return HeldOut(~inside, None, f"held-out window {t0:g}–{t1:g} s")
    try:
        other = fit.read(fit.folder / validation.record)
        inputs = fit.spec.inputs
        other.require(list(fit.spec.outputs), "comparing the outputs")
        record = on_record(fit.base, other, inputs.command, inputs.load, inputs.hold, inputs.delay)
    except ScenarioError as error:
        raise ScenarioError(f"validation.record = {validation.record!r}: {error}") from None
    return HeldOut(None, record, f"held-out record {validation.record}")


# ------------------------------------------------------------------ the verdict
def assess(
    objective: Objective, records: Sequence[RecordFit], x: np.ndarray, problems: list[str], held: HeldOut
) -> Quality:
    """The quality of the fit ``objective`` found at ``x`` (each record's fit
    ``records``; why it is not converged, ``problems``), judged on what ``held`` holds
    out too. Several records' residuals are joined with a gap (no pair across two
    records counts in the whiteness test); a held-out record is compared with the first
    record's sensor offsets."""
    sigma, parts = objective.sigma, parts_of(objective)
    residuals = {
        name: _joined([fit.output(name) - fit.record.measurement[name] for fit in records], 0.0)
        for name in sigma
    }
    kept = _joined([part.kept for part in parts], False)
    if held.record is None:
        outside = {name: e[~held.kept] for name, e in residuals.items()} if held.label else None
        return judged(sigma, residuals, kept, outside, held.label, problems)
    first = parts[0]
    x = np.asarray(x, float)
    (run,) = Objective(held.record, first.keys, sigma).results(
        (x[objective.columns[0]] if isinstance(objective, JointObjective) else x)[None]
    )
    if not isinstance(run, ScenarioError):
        model = held.record.sampled(run, list(sigma))
        offsets, measured = records[0].offsets, held.record.measurement
        outside = {name: model[name] + offsets[name] - measured[name] for name in sigma}
        return judged(sigma, residuals, kept, outside, held.label, problems)
    quality = judged(sigma, residuals, kept, None, held.label, problems)
    why = f"{held.label}: the fitted model cannot be run on it ({run})"
    return replace(quality, adequate=False, reasons=[*quality.reasons, why])


def _joined(pieces: Sequence[np.ndarray], gap) -> np.ndarray:
    """The ``pieces`` end to end, one ``gap`` between each two."""
    joined = [pieces[0]]
    for piece in pieces[1:]:
        joined += [np.array([gap]), piece]
    return np.concatenate(joined)


def judged(
    sigma: dict[str, float],
    residuals: dict[str, np.ndarray],
    kept: np.ndarray,
    outside: dict[str, np.ndarray] | None,
    label: str,
    problems: list[str],
) -> Quality:
    """The tests of the residuals [SI] of each output (those ``kept`` fitted; the
    held-out ``outside``, named ``label``) with its noise ``sigma``, and the verdict; the
    fit converged when it has no ``problems``."""
    reasons, warnings, outputs = [], [], {}
    failed = [p for p in problems if p and not p.startswith("χ²/N =")]
    if problems and failed:
        reasons.append(f"the fit did not converge ({'; '.join(failed)})")
    for name, s in sigma.items():
        e = residuals[name] / s
        fitted = e[kept]
        n = fitted.size
        chi2 = float(np.mean(fitted**2))
        pairs = kept[1:] & kept[:-1]
        correlated = float(abs(np.sum((e[1:] * e[:-1])[pairs])) / max(np.count_nonzero(pairs), 1))
        lags = max(1, min(WHITENESS_LAGS, n // 5))
        q, p = ljung_box(e, lags, kept)
        held_chi2 = None
        if not chi2 <= ADEQUATE_CHI2:
            reasons.append(
                f"{name}: χ²/N = {chi2:.4g} > {ADEQUATE_CHI2:g}: the model leaves more than its noise "
                f"σ = {s:g} in it"
            )
        correlation = f"Ljung–Box Q = {q:.4g}, p = {p:.2g} at {lags} lags"
        if p < WHITENESS_LEVEL and correlated > CORRELATED_LIMIT:
            reasons.append(
                f"{name}: residuals correlated ({correlation}; their correlated part γ₁ = "
                f"{correlated:.3g}σ² > {CORRELATED_LIMIT:g}σ²): the model misses what the record shows"
            )
        elif p < WHITENESS_LEVEL:
            warnings.append(
                f"{name}: residuals correlated ({correlation}), but their correlated part γ₁ = "
                f"{correlated:.3g}σ² is within {CORRELATED_LIMIT:g}σ²"
            )
        if outside is not None:
            h = outside[name] / s
            held_chi2 = float(np.mean(h**2))
            if not held_chi2 <= ADEQUATE_CHI2:
                reasons.append(f"{name}: {label}: χ²/N = {held_chi2:.4g} > {ADEQUATE_CHI2:g}")
        outputs[name] = OutputQuality(
            chi2, s * float(np.sqrt(chi2)), correlated, q, lags, p,
            held_chi2, None if held_chi2 is None else s * float(np.sqrt(held_chi2)),
        )  # fmt: skip
    return Quality(outputs, label, not problems, not reasons, reasons, warnings)
