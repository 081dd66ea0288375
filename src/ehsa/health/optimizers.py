"""The optimizers of a fit: differential evolution over the bounds and bounded least
squares, each batch of candidates one batch-core call; the Jacobian by central
differences and the probe of a stall."""

import math
from dataclasses import dataclass, replace

import numpy as np

from .fitfile import POPULATION_PER_PARAMETER, Fit, final_runs, minimum_evaluations, population
from .objective import FAILED_COST, BudgetSpent, Objective

#: The population's spread, per parameter and as a fraction of its bounds, at which the
#: differential evolution stops.
GLOBAL_XTOL = 1e-6


#: A Jacobian's step, as a fraction of each parameter's bounds.
JACOBIAN_STEP = 1e-6


#: Beyond this relative difference between the forward and backward differences, a
#: Jacobian column jumps (the cost is a staircase there).
JUMP_LIMIT = 0.5


#: Least squares stops where its cost has fallen by less than ``STALL_CHI2·s²``
#: (``s² = max(1, χ²/N)``, the discrepancy factor of the noise) over its last
#: ``STALL_STEPS`` steps that lowered it: the cost is flat there to a hundredth of its
#: noise scale (a parameter a tenth of its standard error away changes χ² by as much,
#: Δχ² = (δ/σ)²), so the fit has converged in χ²; the intervals say how far the
#: parameters are pinned along the way it came.
STALL_CHI2 = 0.01
STALL_STEPS = 10


#: Where the Jacobian jumps, the local method probes the cost this far from its
#: optimum along the parameter (fractions of the bounds, both ways).
PROBE_STEPS = (1e-4, 1e-3, 1e-2, 3e-2)


# ---------------------------------------------------------------- optimizers
@dataclass
class _Optimum:
    x: np.ndarray
    cost: float
    ended_well: bool
    message: str


class _Stalled(Exception):
    """Least squares no longer makes significant progress (see :data:`STALL_CHI2`)."""


def _budget_spent(objective: Objective, where: str) -> str:
    return f"stopped: evaluation budget of {objective.budget} runs spent {where}"


def _global(objective: Objective, fit: Fit, budget: int) -> _Optimum:
    """Differential evolution over the bounds, a generation per batch-core call, then a
    local polish kept where it lowers the cost; at most ``budget`` runs in all (a fifth
    for the polish, unless the evolution then has less than a generation)."""
    from scipy.optimize import differential_evolution

    lower, upper = fit.lower, fit.upper
    p = len(lower)
    began = objective.evaluations
    members = population(p)
    polish = min(budget // 5, 30 * (2 * p + 1))
    if budget - polish < 2 * members:
        polish = 0
    spread = np.ones(p)  # the population's spread, as fractions of the bounds

    def watch(intermediate_result) -> bool:
        spread[:] = np.ptp(intermediate_result.population, axis=0) / (upper - lower)
        return bool(np.all(spread < GLOBAL_XTOL))

    found = differential_evolution(
        lambda X: objective.costs(np.asarray(X).T),
        list(zip(lower, upper)),
        vectorized=True,
        updating="deferred",
        popsize=POPULATION_PER_PARAMETER,
        maxiter=(budget - polish - members) // members,
        tol=0.0,
        atol=0.0,
        mutation=(0.5, 1.0),
        recombination=0.9,
        seed=np.random.default_rng(fit.spec.optimizer.seed),
        polish=False,
        callback=watch,
    )
    shrunk = bool(np.all(spread < GLOBAL_XTOL))
    generations = f"{found.nit} generation{'s' * (found.nit != 1)}"
    if shrunk:
        message = (
            f"differential evolution: the population shrank within {GLOBAL_XTOL:g} of the bounds "
            f"in {generations}"
        )
    elif found.success:  # its own criterion: every candidate has the same cost
        message = f"differential evolution: every candidate had the same cost after {generations}"
    else:
        widest = int(np.argmax(spread))
        message = _budget_spent(
            objective,
            f"after {generations} of differential evolution, the population still "
            f"spanning {spread[widest]:.2g} of the bounds of {fit.keys[widest]}",
        )
    ended = (shrunk or found.success) and found.fun < FAILED_COST
    best = _Optimum(np.asarray(found.x, float), float(found.fun), ended, message)
    if found.fun >= FAILED_COST:
        return best
    left = budget - (objective.evaluations - began)
    if left >= 1 + 2 * p:
        polished = _local(objective, best.x, lower, upper, left)
        if polished.cost < best.cost:
            best = replace(
                best, x=polished.x, cost=polished.cost, message=best.message + "; polished by least squares"
            )
    return best


def _local(
    objective: Objective, start: np.ndarray, lower: np.ndarray, upper: np.ndarray, budget: int
) -> _Optimum:
    """Bounded least squares from ``start``, each Jacobian one batch-core call, until
    its tolerances or ``budget`` runs (then its lowest cost so far). It steps in the
    fraction of each parameter's bounds, ``u = (x − min)/(max − min)`` in [0, 1]: a start
    on a bound is nudged inside by a fraction of the bounds then, never by the absolute
    amount least squares takes (10⁻¹⁰, which would be half the bounds of a leakage of
    10⁻¹¹ m³/(s·Pa)). It ends on its tolerances, on ``budget`` (not converged), or where
    its last :data:`STALL_STEPS` steps that lowered the cost lowered it by less than
    :data:`STALL_CHI2` ``·s²`` in all (a model that cannot follow the record crawls down
    a narrow valley for thousands of runs)."""
    from scipy.optimize import least_squares

    span = upper - lower
    cache: dict[bytes, np.ndarray] = {}
    lowest: list[float] = []  # the cost after each step that lowered it

    def fun(u):
        x = lower + u * span
        r = objective.residuals(np.atleast_2d(x))[0]
        if not np.all(np.isfinite(r)):
            r = np.full_like(r, math.sqrt(FAILED_COST / r.size))
        cache.clear()
        cache[np.asarray(u).tobytes()] = r
        cost = float(r @ r)
        if lowest and cost >= lowest[-1]:
            return r  # a rejected trial step: least squares shrinks its region, no progress to count
        lowest.append(cost)
        if len(lowest) > STALL_STEPS:
            scale = max(1.0, lowest[-1] / objective.points)
            if lowest[-1 - STALL_STEPS] - lowest[-1] < STALL_CHI2 * scale:
                raise _Stalled
        return r

    def jac(u):
        r0 = cache.get(np.asarray(u).tobytes())
        if r0 is None:
            r0 = fun(u)
        return jacobian(objective, lower + u * span, r0, lower, upper)[0] * span

    try:
        with objective.capped(budget):
            found = least_squares(
                fun,
                np.clip((start - lower) / span, 0.0, 1.0),
                jac=jac,
                bounds=(np.zeros_like(span), np.ones_like(span)),
                method="trf",
                xtol=1e-10,
                ftol=1e-10,
                gtol=1e-10,
                max_nfev=budget,  # the budget stops it: every evaluation is a run at least
            )
    except _Stalled:
        cost, x = objective.best
        return _Optimum(
            start if x is None else x,
            cost,
            cost < FAILED_COST,
            f"least squares: converged in χ² (the cost fell by less than {STALL_CHI2:g}·s² over its "
            f"last {STALL_STEPS} steps down)",
        )
    except BudgetSpent:
        cost, x = objective.best
        if x is None:
            return _Optimum(start, FAILED_COST, False, _budget_spent(objective, "in least squares"))
        return _Optimum(x, cost, False, _budget_spent(objective, "in least squares"))
    except ValueError as error:  # a start the runs cannot follow
        return _Optimum(start, FAILED_COST, False, f"least squares failed ({error})")
    cost = float(np.sum(found.fun**2))
    ended = found.status > 0 and cost < FAILED_COST
    return _Optimum(
        np.clip(lower + found.x * span, lower, upper), cost, ended, "least squares: " + found.message
    )


def grown(
    stages: list[Objective], objective: Objective, fit: Fit, start: np.ndarray, budget: int
) -> _Optimum:
    """The fit over a growing horizon: over each of ``stages`` (the record's leading
    parts, shortest first) and then ``objective`` (the whole record), each from the
    optimum of the one before — the global method's evolution over the shortest, least
    squares over the others. A stick-slip servo's record makes a rough cost of its
    friction forces (a rest ends where the stops before it left the jack, a breakaway
    happens or not): its first moves alone make a smooth one, from which each longer
    part is a short step; the whole record's least squares starts from the parts'
    optimum or from ``start``, whichever fits it better. At most ``budget`` runs in all,
    counted in ``objective``'s: the whole record keeps at least a third of them (and a
    least-squares step), the evolution takes what the other parts leave, a part too small
    for a step is skipped."""
    lower, upper = fit.lower, fit.upper
    step = 1 + 2 * len(lower)  # a run and a Jacobian
    evolving = fit.spec.optimizer.method == "global"
    began = objective.evaluations
    x, messages, ended = np.clip(start, lower, upper), [], True
    for k, stage in enumerate(stages):
        left = budget - (objective.evaluations - began)
        spare = left - max(step, left // 3)  # beyond the whole record's share
        if evolving and k == 0:
            share = spare - (len(stages) - 1) * step
            if share < minimum_evaluations("global", len(lower)) - final_runs(len(lower)):
                stages = []  # too few runs to grow: the evolution over the whole record
                break
            found = _global(stage, fit, share)
            ended, messages = found.ended_well, [found.message]
        else:
            share = spare // (len(stages) - k)
            if share < step:
                continue
            found = _local(stage, x, lower, upper, share)
        objective.absorb(stage)
        if found.cost < FAILED_COST:
            x = found.x
        elif evolving and k == 0:
            evolving = False  # the shortest part cannot be run: the whole record decides
    if evolving and not messages:  # no part took the evolution: the whole record does
        return _global(objective, fit, budget - (objective.evaluations - began))
    if not evolving and stages and not np.array_equal(x, start):
        x = _better_start(objective, x, start)
    found = _local(objective, x, lower, upper, budget - (objective.evaluations - began))
    messages.append(found.message)
    if stages:
        span = f"{len(stages) + 1} horizons, {stages[0].record.times[-1] * 1e3:.3g} ms to the whole record"
        messages[0] = f"grown over {span}: {messages[0]}"
    return _Optimum(found.x, found.cost, ended and found.ended_well, "; then ".join(messages))


def _better_start(objective: Objective, grown_x: np.ndarray, start: np.ndarray) -> np.ndarray:
    """Of the leading parts' optimum and the fit's own start, the one with the lower
    cost over the whole record (two runs): a short part may pull a parameter it
    barely shows towards a bound from which the whole record's least squares
    crawls, while the start (a diagnosis's best scanned value) is already close."""
    costs = objective.costs(np.array([grown_x, start]))
    return grown_x if costs[0] <= costs[1] else start


def jacobian(
    objective: Objective, x: np.ndarray, r0: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The residuals' Jacobian at ``x`` by central differences of step
    :data:`JACOBIAN_STEP` of the bounds (one-sided at a bound), its ``2p`` runs one
    batch-core call; and each column's jump, the relative difference of its forward
    and backward halves (0 where one side is missing)."""
    x = np.asarray(x, float)
    steps = JACOBIAN_STEP * (upper - lower)
    ahead = np.minimum(x + steps, upper)
    behind = np.maximum(x - steps, lower)
    p = x.size
    points = np.repeat(x[None, :], 2 * p, axis=0)
    points[np.arange(p), np.arange(p)] = ahead
    points[p + np.arange(p), np.arange(p)] = behind
    R = objective.residuals(points)
    R = np.where(np.isfinite(R), R, r0)  # a side that cannot be run counts as flat
    J = ((R[:p] - R[p:]) / (ahead - behind)[:, None]).T
    jumps = np.zeros(p)
    for k in range(p):
        if ahead[k] - x[k] >= 0.5 * steps[k] and x[k] - behind[k] >= 0.5 * steps[k]:
            forward = (R[k] - r0) / (ahead[k] - x[k])
            backward = (r0 - R[p + k]) / (x[k] - behind[k])
            size = max(np.linalg.norm(forward), np.linalg.norm(backward))
            jumps[k] = np.linalg.norm(forward - backward) / size if size > 0 else 0.0
    return J, jumps


def probe(
    objective: Objective,
    x: np.ndarray,
    cost: float,
    jumping: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
) -> tuple[int, float, float] | None:
    """Where least squares stopped on a jumping Jacobian, the cost along each jumping
    parameter at :data:`PROBE_STEPS` of its bounds either way (one batch-core call): the
    parameter, value and cost of a point lower by more than 1 in χ² (significant at the
    stated noise: a stall), or None."""
    points = []
    for k in jumping:
        for step in PROBE_STEPS:
            for sign in (-1.0, 1.0):
                point = x.copy()
                point[k] = np.clip(x[k] + sign * step * (upper[k] - lower[k]), lower[k], upper[k])
                points.append((k, point))
    costs = objective.costs(np.array([point for _, point in points]))
    best = int(np.argmin(costs))
    if costs[best] < cost - 1.0:
        k, point = points[best]
        return int(k), float(point[k]), float(costs[best])
    return None
