"""Honest intervals of fitted parameters when the model is not the truth: the noise
scale corrected for correlated residuals and for a model error beyond the stated noise,
and each parameter's profile likelihood interval.

The noise scale multiplies the stated noise variance,

    s² = max(1, χ²/(N − p)) · f,

``max(1, χ²/(N − p))`` the *discrepancy* factor (the inflation of the noise that brings
χ²/(N − p) to 1: the model's error beyond the stated σ, counted as noise) and ``f`` the
long-run variance factor of the residuals, ``f = 1 + 2 Σ_k w_k ρ_k`` (ρ_k their
autocorrelation at lag k; ``N/f`` the effective sample size). ``f`` is estimated with
the Bartlett kernel and Andrews' automatic bandwidth for an AR(1) approximation
(Andrews, Econometrica 59 (1991) 817, doi:10.2307/2938229; Newey & West, Econometrica
55 (1987) 703), after AR(1) prewhitening (the default) or not, or by a moving-block
bootstrap of the residuals' sum (Künsch, Ann. Statist. 17 (1989) 1217), per output,
weighted by each output's χ².

The profile of parameter k, ``P(θ) = min over the others of χ²(θ_k = θ)``, is found at
many trial values at once: each trial point starts from the linear prediction of the
others (the Jacobian at the optimum), then takes a few Levenberg–Marquardt steps on a
Jacobian updated by Broyden's rank-one rule (Broyden, Math. Comp. 19 (1965) 577), each
step one batch of runs for every trial point. The interval's ends are where
``P(θ) − χ²_min = 3.84·s²`` (the χ²₁ 95 % quantile; Venzon & Moolgavkar, Appl. Statist.
37 (1988) 87), found on each side by extrapolation and then regula falsi on
``√(P − χ²_min)`` (linear in θ for a quadratic cost), clipped to the bounds (an *open*
side: the profile stays below the threshold up to the bound).
"""

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from .fitfile import Fit
from .objective import Objective
from .uncertainty import LINEAR_LABEL, Estimate

#: The χ²₁ distribution's 95 % quantile: the profile's rise at the interval's ends, in s².
CHI2_95 = 3.841458820694124


#: The label of the profile interval.
PROFILE_LABEL = "profile likelihood"


#: Levenberg–Marquardt steps of the others at each trial point.
REFIT_STEPS = 3


#: Rounds of trial values per side (each: the trial points and their re-fits).
PROFILE_ROUNDS = 12


#: A side's end is found when √(P − χ²_min) is within this fraction of √(3.84·s²).
PROFILE_TOLERANCE = 0.01


# ------------------------------------------------------------- the noise scale
def autocorrelation(r: np.ndarray, lags: int) -> np.ndarray:
    """The sample autocorrelation ``ρ_k = Σ e_t e_{t+k} / Σ e_t²`` of the centred
    ``r`` at lags 1 … ``lags``."""
    e = r - r.mean()
    power = float(e @ e)
    if power == 0:
        return np.zeros(lags)
    return np.array([float(e[:-k] @ e[k:]) / power for k in range(1, lags + 1)])


def andrews_bandwidth(r: np.ndarray) -> float:
    """Andrews' (1991) automatic bandwidth of the Bartlett kernel for an AR(1)
    approximation of ``r``: ``S = 1.1447·(α·n)^(1/3)``, ``α = 4ρ²/((1 − ρ)²(1 + ρ)²)``,
    ρ the lag-1 autocorrelation (held within ±0.99)."""
    rho = float(np.clip(autocorrelation(r, 1)[0], -0.99, 0.99)) if r.size > 2 else 0.0
    alpha = 4 * rho**2 / ((1 - rho) ** 2 * (1 + rho) ** 2)
    return min(1.1447 * (alpha * r.size) ** (1 / 3), r.size - 1.0)


def bartlett_factor(r: np.ndarray) -> tuple[float, float]:
    """The long-run variance factor of ``r``, ``1 + 2 Σ_{k<S} (1 − k/S)·ρ_k`` with the
    Bartlett kernel of :func:`andrews_bandwidth` ``S``; and ``S`` [samples]."""
    bandwidth = andrews_bandwidth(r)
    lags = math.ceil(bandwidth) - 1
    if lags < 1:
        return 1.0, bandwidth
    k = np.arange(1, lags + 1)
    return float(1 + 2 * np.sum((1 - k / bandwidth) * autocorrelation(r, lags))), bandwidth


#: The prewhitening's AR(1) coefficient is held within ±this (Andrews & Monahan's bound).
PREWHITENING_LIMIT = 0.97


def prewhitened_factor(r: np.ndarray) -> tuple[float, float]:
    """The long-run variance factor of ``r`` with AR(1) prewhitening (Andrews & Monahan,
    Econometrica 60 (1992) 953, doi:10.2307/2951574): the Bartlett factor ``f_u`` of
    ``u_t = e_t − ρ·e_{t−1}`` (ρ the centred ``r``'s lag-1 autocorrelation, held within
    ±:data:`PREWHITENING_LIMIT`), recoloured, ``f = f_u·⟨u²⟩/((1 − ρ)²·⟨e²⟩)`` (exact
    for an AR(1), where the kernel alone is biased low); and the bandwidth of ``u``."""
    e = r - r.mean()
    if e.size < 3 or not np.any(e):
        return 1.0, 0.0
    rho = float(np.clip(autocorrelation(e, 1)[0], -PREWHITENING_LIMIT, PREWHITENING_LIMIT))
    u = e[1:] - rho * e[:-1]
    factor, bandwidth = bartlett_factor(u)
    return factor * float(np.mean(u**2)) / ((1 - rho) ** 2 * float(np.mean(e**2))), bandwidth


def block_bootstrap_factor(r: np.ndarray, block: int) -> float:
    """The long-run variance factor of ``r`` by a moving-block bootstrap (Künsch 1989):
    the variance of the sum of ``n // block`` blocks of ``block`` samples drawn with
    replacement from the centred ``r``'s moving blocks, over the variance the same samples
    would have if independent, ``Var(block sums)/(block·⟨e²⟩)``, computed exactly (the
    limit of infinitely many draws: the sum of independent draws has ``n // block`` times
    one draw's variance)."""
    e = r - r.mean()
    block = max(1, min(block, e.size))
    sums = np.cumsum(np.r_[0.0, e])
    blocks = sums[block:] - sums[:-block]  # the sum of each moving block
    white = block * float(np.mean(e**2))
    return float(np.var(blocks) / white) if white > 0 else 1.0


@dataclass(frozen=True)
class NoiseScale:
    """What multiplies the stated noise variance in the intervals: ``scale`` =
    ``discrepancy``·``inflation`` (the fit's ``max(1, χ²/(N − p))`` and the residuals'
    long-run variance factor, at least 1), the ``estimated`` factor before that floor,
    the ``effective_points`` ``N/inflation``, the kernel's ``bandwidth`` [samples] and,
    per output, the model's error beyond its noise, ``σ·√max(χ²_c/N_c − 1, 0)`` [SI]
    (``model_error``)."""

    method: str
    discrepancy: float
    inflation: float
    estimated: float
    bandwidth: float
    effective_points: float
    model_error: dict[str, float] = field(default_factory=dict)

    @property
    def points(self) -> float:
        return self.effective_points * self.inflation

    @property
    def scale(self) -> float:
        return self.discrepancy * self.inflation

    def to_dict(self) -> dict[str, Any]:
        return {
            "correlation": self.method,
            "noise_scale": self.scale,
            "discrepancy": self.discrepancy,
            "correlation_inflation": self.inflation,
            "estimated_inflation": self.estimated,
            "bandwidth": self.bandwidth,
            "effective_points": self.effective_points,
            "model_error": self.model_error,
        }


def noise_scale(
    residuals: Mapping[str, np.ndarray], sigma: dict[str, float], parameters: int, method: str = "prewhitened"
) -> NoiseScale:
    """The :class:`NoiseScale` of a fit of ``parameters`` from the σ-weighted residuals
    of each output of ``sigma`` (``residuals``, by name): the long-run variance factor
    per output by ``method`` (``"prewhitened"``, ``"bartlett"``, ``"block-bootstrap"``
    with blocks of the Bartlett bandwidth, or ``"none"``), weighted by each output's χ²."""
    parts = [np.asarray(residuals[name], float) for name in sigma]
    chi2 = np.array([float(part @ part) for part in parts])
    factors, bandwidths = [], []
    for part in parts:
        factor, bandwidth = prewhitened_factor(part) if method == "prewhitened" else (1.0, 0.0)
        if method in ("bartlett", "block-bootstrap"):
            factor, bandwidth = bartlett_factor(part)
        if method == "block-bootstrap":
            factor = block_bootstrap_factor(part, round(bandwidth))
        factors.append(factor)
        bandwidths.append(bandwidth)
    total = float(chi2.sum())
    estimated = float(np.dot(chi2, factors) / total) if total > 0 else 1.0
    inflation = max(1.0, estimated)
    points = sum(part.size for part in parts)
    return NoiseScale(
        method,
        max(1.0, total / max(points - parameters, 1)),
        inflation,
        estimated,
        float(np.dot(chi2, bandwidths) / total) if total > 0 else 0.0,
        points / inflation,
        {
            name: s * math.sqrt(max(float(np.mean(part**2)) - 1.0, 0.0))
            for (name, s), part in zip(sigma.items(), parts)
        },
    )


# ---------------------------------------------------------- the profile
@dataclass
class _Point:
    """A profile point: the parameters ``x`` (parameter ``k`` held), their residuals
    ``r``, the Broyden Jacobian ``J``, the cost, the damping and whether it still steps."""

    k: int
    x: np.ndarray
    r: np.ndarray
    J: np.ndarray
    cost: float
    damping: float = 1e-3
    stepping: bool = True


@dataclass
class _Side:
    """One side of a parameter's interval: its ``sign``, the distance to its bound
    (``reach``), the distances tried with their ``√(P − χ²_min)``, the re-fitted point
    the next trial starts from, and its end once found."""

    k: int
    sign: float
    reach: float
    tried: list[tuple[float, float]]
    anchor: _Point
    end: float | None = None
    open: bool = False


@dataclass(frozen=True)
class Profile:
    """A parameter's profile interval: its ends, whether each is its bound (``open``),
    whether both were found within :data:`PROFILE_TOLERANCE` (``found``), and the
    lowest χ² its profile met (below the fit's: the fit's minimum is not the lowest)."""

    low: float
    high: float
    open: tuple[bool, bool]
    found: bool
    lowest: float


def _broyden(point: _Point, x: np.ndarray, r: np.ndarray, span: np.ndarray) -> np.ndarray:
    """``J`` updated by Broyden's rank-one rule for the step to ``x`` with residuals
    ``r``, in the bounds' scale: ``J_u += (Δr − J_u Δu) Δuᵀ / (Δuᵀ Δu)``."""
    du = (x - point.x) / span
    size = float(du @ du)
    if size == 0 or not np.all(np.isfinite(r)):
        return point.J
    Ju = point.J * span
    Ju = Ju + np.outer(r - point.r - Ju @ du, du) / size
    return Ju / span


def _step(point: _Point, lower: np.ndarray, upper: np.ndarray, damping: float) -> np.ndarray:
    """The Levenberg–Marquardt step of the parameters other than ``point.k`` (in the
    bounds' scale, damped by ``damping`` times the diagonal of ``AᵀA``), clipped to the
    bounds."""
    span = upper - lower
    free = np.flatnonzero(np.arange(point.x.size) != point.k)
    A = point.J[:, free] * span[free]
    diagonal = np.sqrt(damping * np.maximum(np.sum(A**2, axis=0), 1e-300))
    stacked = np.vstack([A, np.diag(diagonal)])
    du = np.linalg.lstsq(stacked, np.r_[-point.r, np.zeros(free.size)], rcond=None)[0]
    x = point.x.copy()
    x[free] = np.clip(x[free] + du * span[free], lower[free], upper[free])
    return x


class _Runs:
    """The residuals of batches of candidates within a budget of runs."""

    def __init__(self, residuals: Callable[[np.ndarray], np.ndarray], budget: int):
        self.residuals, self.budget, self.made = residuals, budget, 0

    def __call__(self, X: np.ndarray) -> np.ndarray | None:
        """A row of residuals per row of ``X``, or None beyond the budget."""
        if self.made + len(X) > self.budget:
            return None
        self.made += len(X)
        return self.residuals(X)


def _refitted(
    runs: _Runs, starts: list[tuple[_Point, float]], lower: np.ndarray, upper: np.ndarray
) -> list[_Point] | None:
    """The profile points at ``starts`` (an anchor point and the value of its parameter
    there): the others from the anchor's linear prediction, then :data:`REFIT_STEPS`
    damped steps, every point's runs one batch per step; None beyond the budget."""
    span = upper - lower
    X = []
    for anchor, value in starts:
        shifted = replace(anchor, x=anchor.x.copy())
        shifted.x[anchor.k] = value
        shifted.r = anchor.r + anchor.J[:, anchor.k] * (value - anchor.x[anchor.k])
        X.append(_step(shifted, lower, upper, 0.0) if anchor.x.size > 1 else shifted.x)
    R = runs(np.array(X))
    if R is None:
        return None
    points = []
    for (anchor, _), x, r in zip(starts, X, R):
        finite = bool(np.all(np.isfinite(r)))
        cost = float(r @ r) if finite else math.inf
        J = _broyden(anchor, x, r, span)
        points.append(_Point(anchor.k, x, r if finite else anchor.r, J, cost, stepping=finite and x.size > 1))
    for _ in range(REFIT_STEPS):
        moving = [p for p in points if p.stepping]
        if not moving:
            break
        X = np.array([_step(p, lower, upper, p.damping) for p in moving])
        for p, x in zip(moving, X):
            p.stepping = bool(np.any(np.abs(x - p.x) > 1e-12 * span))  # else: re-fitted already
        moving, X = [p for p in moving if p.stepping], X[[p.stepping for p in moving]]
        if not moving:
            break
        R = runs(X)
        if R is None:
            break
        for p, x, r in zip(moving, X, R):
            finite = bool(np.all(np.isfinite(r)))
            cost = float(r @ r) if finite else math.inf
            p.J = _broyden(p, x, r, span)
            if cost < p.cost:
                p.stepping = p.cost - cost > 1e-3
                p.x, p.r, p.cost, p.damping = x, r, cost, p.damping / 4
            else:
                p.damping = max(p.damping * 8, 1e-3)
    return points


def _next_distance(side: _Side, target: float) -> float | None:
    """The side's next trial distance, or None once its end is found (then set): within
    a bracket, regula falsi (bisection where the last two trials fell on the same side of
    the threshold, as on a staircase's jump); a bracket narrowed to the tolerance ends at
    its outer end."""
    below = [(t, z) for t, z in side.tried if z < target]
    above = [(t, z) for t, z in side.tried if z >= target]
    t_lo, z_lo = max(below, default=(0.0, 0.0))
    hi = min(above, default=None)
    close = [t for t, z in side.tried if abs(z - target) <= PROFILE_TOLERANCE * target]
    if hi is None:
        if t_lo >= side.reach:
            side.end, side.open = side.reach, True
            return None
        guess = t_lo * target / z_lo * (1 + PROFILE_TOLERANCE) if z_lo > 0 else 4 * t_lo
        return min(max(guess, 1.2 * t_lo), 4 * t_lo, side.reach)
    t_hi, z_hi = hi
    between = (
        t_lo + (target - z_lo) * (t_hi - t_lo) / (z_hi - z_lo) if math.isfinite(z_hi) else 0.5 * (t_lo + t_hi)
    )
    if close:
        side.end = between
        return None
    if t_hi - t_lo <= PROFILE_TOLERANCE * t_hi:
        side.end = t_hi
        return None
    last = [z < target for _, z in side.tried[-2:]]
    if len(last) == 2 and last[0] == last[1]:
        return 0.5 * (t_lo + t_hi)
    margin = 0.05 * (t_hi - t_lo)
    return min(max(between, t_lo + margin), t_hi - margin)


def profiles(
    residuals: Callable[[np.ndarray], np.ndarray],
    x: np.ndarray,
    r0: np.ndarray,
    J: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    scale: float,
    budget: int,
) -> tuple[list[Profile], int]:
    """Each parameter's :class:`Profile` about the optimum ``x`` (residuals ``r0``,
    Jacobian ``J``) at the noise scale ``s² = scale``, its trial points' runs made by
    ``residuals`` (a row of residuals per row of its argument, NaN where a run cannot
    be made), all sides' points in one batch per step, at most ``budget`` runs; and the
    runs made. A parameter the outputs do not depend on (a zero column of ``J``) is open
    to both bounds without a run."""
    x = np.asarray(x, float)
    cost = float(r0 @ r0)
    target = math.sqrt(CHI2_95 * scale)
    runs = _Runs(residuals, budget)
    span = upper - lower
    scaled = J * span
    inverse = np.linalg.pinv(scaled.T @ scaled)
    sides = []
    for k in range(x.size):
        anchor = _Point(k, x, r0, J, cost)
        for sign, reach in ((-1.0, x[k] - lower[k]), (1.0, upper[k] - x[k])):
            side = _Side(k, sign, float(reach), [], anchor)
            if not np.any(J[:, k]):
                side.end, side.open = side.reach, True
            elif reach <= 0:  # on its bound: the bound is that side's end
                side.end, side.open = 0.0, True
            sides.append(side)
    lowest = np.full(x.size, cost)
    first = [target * span[s.k] * math.sqrt(max(inverse[s.k, s.k], 0.0)) for s in sides]
    pending = {id(s): min(t, s.reach) if t > 0 else s.reach for s, t in zip(sides, first)}
    for _ in range(PROFILE_ROUNDS):
        live = [s for s in sides if s.end is None]
        if not live:
            break
        points = _refitted(runs, [(s.anchor, x[s.k] + s.sign * pending[id(s)]) for s in live], lower, upper)
        if points is None:
            break
        for side, point in zip(live, points):
            lowest[side.k] = min(lowest[side.k], point.cost)
            z = math.sqrt(max(point.cost - cost, 0.0)) if math.isfinite(point.cost) else math.inf
            side.tried.append((pending[id(side)], z))
            if math.isfinite(point.cost) and z < target:
                side.anchor = point  # the next trial starts from the farthest point inside
            following = _next_distance(side, target)
            if following is not None:
                pending[id(side)] = following
    found = []
    for k in range(x.size):
        below, above = sides[2 * k], sides[2 * k + 1]
        ends = [_settled(side, target) for side in (below, above)]
        found.append(
            Profile(
                float(x[k] - ends[0]),
                float(x[k] + ends[1]),
                (below.open, above.open),
                below.end is not None and above.end is not None,
                float(lowest[k]),
            )
        )
    return found, runs.made


def _settled(side: _Side, target: float) -> float:
    """A side's end distance: found, or else the nearest trial beyond the threshold (the
    wider choice), or else the next extrapolation."""
    if side.end is not None:
        return side.end
    beyond = [t for t, z in side.tried if z >= target]
    if beyond:
        return min(beyond)
    guess = _next_distance(side, target)
    return side.end if side.end is not None else side.reach if guess is None else guess


# ------------------------------------------------------------ the estimates
def profiled(
    found: dict[str, Estimate], found_profiles: list[Profile], cost: float, scale: float
) -> dict[str, Estimate]:
    """The estimates with their profile intervals as ``ci95`` (the linearised kept as
    ``ci95_linear``), each labelled (one the outputs do not depend on keeps no interval);
    not identifiable where the profile is flat to both
    bounds; a note where a side was not settled (its end then the nearest trial beyond
    the threshold), or where the profile met a χ² lower than the fit's by more than the
    noise scale."""
    out = {}
    for (key, e), p in zip(found.items(), found_profiles):
        if not math.isfinite(e.std):  # the outputs do not depend on it: no interval at all
            out[key] = e
            continue
        label = PROFILE_LABEL
        opened = [bound for bound, is_open in zip(("min", "max"), p.open) if is_open]
        if opened:
            label += f", open to its {' and '.join(opened)} (the bound)"
        if not p.found:
            label += ", not settled within its rounds or intervals.max_evaluations (the nearest trial beyond)"
        reasons = []
        if all(p.open) and math.isfinite(e.std):
            reasons.append("its profile is flat to both bounds")
        if p.lowest < cost - scale:
            reasons.append(
                f"its profile meets χ² = {p.lowest:.6g}, below the fit's {cost:.6g}: the fit's minimum "
                "is not the lowest"
            )
        out[key] = replace(
            e,
            ci95=(p.low, p.high),
            identifiable=e.identifiable and not reasons,
            reason="; ".join([e.reason, *reasons] if e.reason else reasons),
            interval=label,
        )
    return out


# ------------------------------------------------------------ a fit's intervals
@dataclass(frozen=True)
class Intervals:
    """How a fit's intervals were made: ``method`` (``"profile"`` or ``"linear"``), the
    :class:`NoiseScale`, the profile's runs (``evaluations``) and why a profile asked
    for was not made (``note``)."""

    method: str
    noise: NoiseScale
    evaluations: int = 0
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "ci95": PROFILE_LABEL if self.method == "profile" else LINEAR_LABEL,
            "ci95_linear": LINEAR_LABEL,
            **self.noise.to_dict(),
            "evaluations": self.evaluations,
            **({"note": self.note} if self.note else {}),
        }

    def describe(self) -> str:
        """The intervals' method and noise scale, in words (for the report)."""
        noise = self.noise
        said = (
            f"Intervals: {PROFILE_LABEL if self.method == 'profile' else LINEAR_LABEL}"
            f"{f' ({self.evaluations} runs)' if self.method == 'profile' else ''}; "
            f"the noise variance scaled by s² = {noise.scale:.4g}: model discrepancy "
            f"max(1, χ²/(N − p)) = {noise.discrepancy:.4g} × correlation inflation {noise.inflation:.4g} "
            f"({noise.method}, effective sample size {noise.effective_points:.5g})."
        )
        beyond = {name: error for name, error in noise.model_error.items() if error > 0}
        if noise.discrepancy > 1 + 3 * math.sqrt(2 / noise.points) and beyond:  # beyond χ²'s scatter
            said += (
                " The model's error beyond the noise: "
                + ", ".join(f"{name} {error:.3g} [SI] RMS" for name, error in beyond.items())
                + "."
            )
        return said + (f" {self.note}." if self.note else "")


def fit_intervals(
    fit: Fit, objective: Objective, found: dict[str, Estimate], x: np.ndarray, r0: np.ndarray,
    J: np.ndarray, noise: NoiseScale, converged: bool,
) -> tuple[dict[str, Estimate], Intervals]:  # fmt: skip
    """The estimates of a fit (its ``objective``, beyond whose budget the profile makes its
    own runs) at its optimum ``x`` with their profile intervals (``[intervals] method =
    "profile"``, a converged fit), or as they are (linearised), and how they were made."""
    options = fit.spec.intervals
    if options.method == "linear":
        return found, Intervals("linear", noise)
    if not converged:
        return found, Intervals("linear", noise, note="the fit did not converge: no profile, linearised")
    cost = float(r0 @ r0)
    with objective.capped(options.max_evaluations, past_budget=True):
        found_profiles, runs = profiles(
            objective.residuals, x, r0, J, fit.lower, fit.upper, noise.scale, options.max_evaluations
        )
    return profiled(found, found_profiles, cost, noise.scale), Intervals("profile", noise, runs)


# ------------------------------------------------------------ the step check
#: Richardson's factor of the step check: the error of an estimate at the step ``h`` is
#: ``2^q/(2^q − 1)·|x(h) − x(h/2)|`` for an error of order ``q`` in ``h``; ``q = 1``
#: (the friction's events leave even the second-order method first order where they fall
#: within a step), so twice the shift.
STEP_ERROR_FACTOR = 2.0


def step_errors(
    objective: Objective, x: np.ndarray, r0: np.ndarray, J: np.ndarray, span: np.ndarray
) -> np.ndarray:
    """Each parameter's error due to the model's step [its unit]: the shift of the
    optimum ``x`` (residuals ``r0``, Jacobian ``J``) that the residuals of a run at half
    the step make, the Gauss–Newton step ``−J⁺(r_{h/2} − r_h)`` (in the bounds' scale
    ``span``), times :data:`STEP_ERROR_FACTOR`; zero where that run cannot be made."""
    finer = objective.at_half_step()
    (r_finer,) = finer.residuals(np.asarray(x, float)[None, :])
    if not np.all(np.isfinite(r_finer)):
        return np.zeros(len(x))
    scaled = np.linalg.lstsq(J * span, -(r_finer - r0), rcond=None)[0]
    return STEP_ERROR_FACTOR * np.abs(scaled * span)


def widened(found: dict[str, Estimate], errors: np.ndarray) -> dict[str, Estimate]:
    """The estimates with each ``ci95`` widened on both sides by its step error (within
    its bounds)."""
    out = {}
    for (key, e), error in zip(found.items(), errors):
        low, high = e.ci95
        if math.isfinite(low) and math.isfinite(high) and error > 0:
            low, high = float(max(low - error, e.min)), float(min(high + error, e.max))
        out[key] = replace(e, ci95=(low, high), step_error=float(error))
    return out
