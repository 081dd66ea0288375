"""The uncertainty of fitted parameters: the linearised covariance at the optimum, the
correlations, and each estimate judged identifiable or not."""

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .optimizers import JUMP_LIMIT

#: A parameter is not identifiable above this std relative to its value (or, near 0,
#: to a hundredth of its bounds).
RELATIVE_STD_LIMIT = 0.25


#: Nor when it correlates with another above this.
CORRELATION_LIMIT = 0.99


#: The label of the linearised interval ``value ± 1.96·std``.
LINEAR_LABEL = "linearised, fast estimate"


#: Two-sided 95 % quantile of the normal distribution.
Z95 = 1.959963984540054


# ---------------------------------------------------------------- uncertainty
def covariance(
    J: np.ndarray, chi2: float, points: int, span: np.ndarray, inflation: float = 1.0
) -> np.ndarray:
    """``(JᵀJ)⁻¹·max(χ²/(N − p), 1)·f``, ``f`` the residuals' correlation ``inflation``
    (:func:`ehsa.health.intervals.noise_scale`), inverted in the bounds' scale with the smallest
    eigenvalues held at 10⁻¹⁴ of the largest (a combination the data do not see gets a
    huge, finite variance and its parameters a correlation of ±1). A parameter the
    outputs do not depend on at all (a zero column of ``J``) has an infinite variance
    and no covariance with the others."""
    p = J.shape[1]
    seen = np.any(J != 0, axis=0)
    C = np.diag(np.where(seen, 0.0, math.inf))
    if seen.any():
        scaled = J[:, seen] * span[seen]
        values, vectors = np.linalg.eigh(scaled.T @ scaled)
        inverse = (vectors / np.maximum(values, values.max() * 1e-14)) @ vectors.T
        variance = max(chi2 / max(points - p, 1), 1.0) * inflation
        with np.errstate(over="ignore"):  # bounds of a huge span: an infinite variance
            C[np.ix_(seen, seen)] = inverse * np.outer(span[seen], span[seen]) * variance
    return C


def correlation(C: np.ndarray) -> np.ndarray:
    """The correlation matrix of the covariance ``C``; NaN where a variance is infinite."""
    std = np.sqrt(np.diag(C))
    with np.errstate(invalid="ignore", divide="ignore"):
        R = C / np.outer(std, std)
    R = np.where(np.isfinite(R), R, np.nan)
    np.fill_diagonal(R, np.where(np.isfinite(std) & (std > 0), 1.0, np.nan))
    return R


@dataclass(frozen=True)
class Estimate:
    """A fitted parameter: value, std (linearised), 95 % interval (``ci95``: the
    profile likelihood's, or the linearised one, as ``interval`` says), where it
    started, its bounds, whether the record determines it (``reason`` says why not), the
    linearised interval ``value ± 1.96·std`` (``ci95_linear``, a fast estimate) and the
    error the model's step makes in the value (``step_error``, by which ``ci95`` is
    widened on both sides)."""

    value: float
    std: float
    ci95: tuple[float, float]
    start: float
    min: float
    max: float
    identifiable: bool
    reason: str = ""
    ci95_linear: tuple[float, float] = (math.nan, math.nan)
    interval: str = LINEAR_LABEL
    step_error: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        """The estimate by name; no interval (None) where an end is not finite."""
        return {
            "value": self.value,
            "std": self.std,
            "ci95": list(self.ci95) if all(map(math.isfinite, self.ci95)) else None,
            "interval": self.interval,
            "ci95_linear": list(self.ci95_linear) if all(map(math.isfinite, self.ci95_linear)) else None,
            "ci95_linear_label": LINEAR_LABEL,
            "step_error": self.step_error,
            "start": self.start,
            "min": self.min,
            "max": self.max,
            "identifiable": self.identifiable,
            **({"reason": self.reason} if self.reason else {}),
        }


def estimates(
    keys: list[str],
    x: np.ndarray,
    start: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    C: np.ndarray,
    J: np.ndarray,
    jumps: np.ndarray,
    converged: bool,
) -> dict[str, Estimate]:
    """Each parameter's :class:`Estimate`, judged by the rules of the module (none is
    identifiable where the fit did not converge)."""
    std = np.sqrt(np.diag(C))
    correlated = correlation(C)
    found = {}
    for k, key in enumerate(keys):
        low, high = x[k] - Z95 * std[k], x[k] + Z95 * std[k]
        scale = max(abs(x[k]), 0.01 * (upper[k] - lower[k]))
        reasons = [] if converged else ["the fit did not converge"]
        partners = [
            f"{other} ({correlated[k, j]:+.4f})"
            for j, other in enumerate(keys)
            if j != k and abs(correlated[k, j]) > CORRELATION_LIMIT
        ]
        if not np.any(J[:, k]):
            reasons.append("the outputs do not depend on it")
        elif std[k] / scale > RELATIVE_STD_LIMIT:
            reasons.append(f"relative std {std[k] / scale:.3g} above {RELATIVE_STD_LIMIT:g}")
        if partners:
            reasons.append(f"correlated above {CORRELATION_LIMIT:g} with {', '.join(partners)}")
        if np.any(J[:, k]) and low <= lower[k] and high >= upper[k]:
            reasons.append("its 95 % interval spans its bounds")
        if jumps[k] > JUMP_LIMIT:
            reasons.append(f"its derivative jumps ({jumps[k]:.2g}): the interval is not reliable")
        found[key] = Estimate(
            float(x[k]),
            float(std[k]),
            (float(low), float(high)),
            float(start[k]),
            float(lower[k]),
            float(upper[k]),
            not reasons,
            "; ".join(reasons),
            (float(low), float(high)),
        )
    return found
