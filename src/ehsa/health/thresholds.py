"""The thresholds of a fit: each one's verdict from its parameter's estimate."""

from collections.abc import Mapping
from typing import Any

from scipy.special import ndtr

from .fitfile import Fit, Threshold
from .uncertainty import Estimate

# ---------------------------------------------------------------- verdicts


def verdict(estimate: Estimate, beyond: float) -> tuple[str, str]:
    """A threshold's verdict from its parameter's estimate, ``beyond`` the limit by
    ``beyond`` (negative: within it): ``"fault"`` or ``"healthy"`` where the estimate is
    identifiable, else ``"inconclusive"``; and why, where it is inconclusive."""
    if not estimate.identifiable:
        return "inconclusive", f"not identifiable: {estimate.reason}"
    return ("fault" if beyond > 0 else "healthy"), ""


def diagnosis(fit: Fit, found: Mapping[str, Estimate]) -> dict[str, dict[str, Any]]:
    """Each threshold's :func:`verdict` (and its ``reason`` where inconclusive),
    whether the estimate is beyond the limit (``exceeded``) and the probability that
    the true value is, ``Φ((value − limit)/std)`` (or its mirror for a lower limit)."""
    verdicts = {}
    for key, threshold in fit.spec.thresholds.items():
        if not isinstance(threshold, Threshold):
            threshold = Threshold(above=threshold)
        estimate = found[key]
        beyond = (
            estimate.value - threshold.limit
            if threshold.above is not None
            else threshold.limit - estimate.value
        )
        probability = float(ndtr(beyond / estimate.std)) if estimate.std > 0 else float(beyond > 0)
        said, reason = verdict(estimate, beyond)
        verdicts[key] = {
            "threshold": threshold.limit,
            "direction": "above" if threshold.above is not None else "below",
            "verdict": said,
            **({"reason": reason} if reason else {}),
            "exceeded": bool(beyond > 0),
            "probability": probability,
        }
    return verdicts
