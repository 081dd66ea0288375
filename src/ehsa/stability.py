"""Stability limits of the explicit stepping (docs: theory/stepping, its stability bounds).

Each limit is the smallest step at which one of Jury's conditions on the stepping's
recurrence fails, solved in closed form (no bisection, no cancellation), so that it is
exact to rounding for every magnitude of its terms.
"""

import cmath
import math


def _first_positive_root(a: float, b: float, c: float) -> float:
    """The smallest ``x > 0`` with ``a·x² + b·x + c = 0`` for ``c > 0`` (``inf``: none),
    by the root formulas that do not cancel."""
    if a == 0.0:
        return -c / b if b < 0 else math.inf
    disc = b * b - 4 * a * c
    if disc < 0:
        return math.inf
    q = -0.5 * (b + math.copysign(math.sqrt(disc), b))
    roots = [r for r in (q / a, c / q if q else math.inf) if r > 0]
    return min(roots, default=math.inf)


def explicit_step_limit(mass: float, damping: float, stiffness: float) -> float:
    """Largest stable step [s] of the velocity-then-position update of a mass [kg] with
    a damping [N·s/m] and a stiffness [N/m]: ``dt²·k/m + 2·dt·c/m < 4`` (Jury's test on
    its two-step recurrence), whose root is ``4·m/(c + √(c² + 4·k·m))``: ``2·m/c``
    without stiffness, ``2·√(m/k)`` without damping, ``inf`` with neither."""
    if damping == 0.0 and stiffness == 0.0:
        return math.inf
    alpha, root = damping / mass, math.sqrt(stiffness) / math.sqrt(mass)  # [1/s]: no overflow
    return 4 / (alpha + math.hypot(alpha, 2 * root))


def compressible_step_limit(mass: float, damping: float, stiffness: float, decay: float) -> float:
    """Largest stable step [s] of the velocity update coupled to a pressure state.

    With ``a = dt·c/m``, ``l = dt·λ`` (the pressure's own decay rate [1/s]) and
    ``e = dt²·k/m`` (``k`` the hydraulic and other stiffness [N/m]) the recurrence's
    characteristic polynomial is ``z² − (2 − a − l − e)·z + (1 − a)(1 − l)``; Jury's test
    asks ``4 − 2a − 2l − e + a·l > 0`` and ``|(1 − a)(1 − l)| ≤ 1``, three quadratics in
    ``dt`` whose first positive root is the limit."""
    alpha, ell, kappa = damping / mass, decay, stiffness / mass
    scale = alpha + ell + math.sqrt(kappa)  # [1/s]: solve in dt·scale, which is O(1)
    if scale == 0.0:
        return math.inf
    a, d, k = alpha / scale, ell / scale, (math.sqrt(kappa) / scale) ** 2  # per unit of dt·scale
    limits = [
        _first_positive_root(a * d - k, -2 * (a + d), 4.0),  # 1 + trace + det > 0
        _first_positive_root(a * d, -(a + d), 2.0),  # det > −1
        1 / a + 1 / d if a > 0 and d > 0 else math.inf,  # det ≤ 1
    ]
    return min(limits) / scale


def heun_step_limit(mass: float, damping: float, stiffness: float, decay: float) -> float:
    """Largest stable step [s] of Heun's method (the trapezoidal method's explicit
    stages) on the jack–chamber mode ``m·dv/dt = F − c·v``, ``dF/dt = −k·v − λ·F``.

    Heun's amplification factor is ``R(z) = 1 + z + z²/2``; the step is stable while
    ``|R(dt·μ)| ≤ 1`` for both eigenvalues ``μ`` of the mode (trace ``−(c/m + λ)``,
    determinant ``c·λ/m + k/m``). Unlike the reference stepping's recurrence, it needs
    damping: an undamped mode (``c = λ = 0``) is unstable at any step, limit 0."""
    trace, determinant = -(damping / mass + decay), damping * decay / mass + stiffness / mass
    root = cmath.sqrt(trace * trace - 4 * determinant)
    modes = [(trace + root) / 2, (trace - root) / 2]
    largest = max(abs(mu) for mu in modes)
    if largest == 0.0:
        return math.inf
    if trace == 0.0:  # no damping: |R(i·y)|² = 1 + y⁴/4 > 1 for every step
        return 0.0

    def stable(dt: float) -> bool:
        return all(abs(1 + dt * mu + (dt * mu) ** 2 / 2) <= 1 for mu in modes)

    reach = 2 / largest  # R's stable region lies within |z| ≤ 2
    scan = [reach * i / 512 for i in range(1, 513)]
    unstable = next((dt for dt in scan if not stable(dt)), None)
    if unstable is None:
        return reach
    low, high = unstable - reach / 512, unstable
    for _ in range(60):
        middle = (low + high) / 2
        low, high = (middle, high) if stable(middle) else (low, middle)
    return low


#: The implicit stage weight and the explicit weight of the second-order method's
#: ARS(2,2,2) pair (as :data:`ehsa.core.stepping.IMEX_GAMMA` and ``IMEX_DELTA``).
IMEX_GAMMA = 1.0 - math.sqrt(0.5)
IMEX_DELTA = 1.0 - 0.5 / IMEX_GAMMA


def imex_amplification(explicit, implicit, dt):
    """The matrices ``M`` of one step ``y' = M·y`` of ARS(2,2,2) on ``dy/dt = (E + I)·y``
    with ``E`` (``explicit``) and ``I`` (``implicit``) square arrays [1/s], for each step
    of the array ``dt`` [s]: ``Y2 = (1 − γ·dt·I)⁻¹(1 + γ·dt·E)·y`` and
    ``y' = (1 − γ·dt·I)⁻¹[(1 + δ·dt·E)·y + dt·((1 − δ)·E + (1 − γ)·I)·Y2]``."""
    import numpy as np

    h = np.asarray(dt, float).reshape(-1, 1, 1)
    unit = np.eye(explicit.shape[0])
    solve = unit - IMEX_GAMMA * h * implicit
    stage = np.linalg.solve(solve, unit + IMEX_GAMMA * h * explicit)
    coupling = h * ((1 - IMEX_DELTA) * explicit + (1 - IMEX_GAMMA) * implicit)
    return np.linalg.solve(solve, unit + IMEX_DELTA * h * explicit + coupling @ stage)


def imex_step_limit(explicit, implicit) -> float:
    """Largest stable step [s] of ARS(2,2,2) on the linear system ``dy/dt = (E + I)·y``:
    the first step at which the spectral radius of :func:`imex_amplification` exceeds
    1 (``inf``: none up to a thousand times ``2/ρ(E)``, the reach of the explicit part's
    fastest rate in Heun's stability interval, as where ``E`` vanishes, since the
    implicit part is L-stable; and for a system unstable in itself, whose step no bound
    keeps within the unit circle). Found on a logarithmic scan from a thousandth of that
    reach, then on finer scans of the bracket, to 1e-9 of the step."""
    import numpy as np

    reach = 2 / np.max(np.abs(np.linalg.eigvals(explicit))) if explicit.size else math.inf
    if not reach < math.inf or np.max(np.linalg.eigvals(explicit + implicit).real) > 0:
        return math.inf  # nothing explicit moves; or an unstable system, which no step keeps within 1

    def first_unstable(steps) -> int | None:
        radii = np.max(np.abs(np.linalg.eigvals(imex_amplification(explicit, implicit, steps))), axis=1)
        unstable = np.flatnonzero(~(radii <= 1 + 1e-12))
        return int(unstable[0]) if unstable.size else None

    steps = reach * np.logspace(-3, 3, 97)
    first = first_unstable(steps)
    if first is None:
        return math.inf
    if first == 0:
        return 0.0
    low, high = steps[first - 1], steps[first]
    while high - low > 1e-9 * high:
        steps = np.linspace(low, high, 65)
        first = first_unstable(steps)
        low, high = steps[first - 1], steps[first]
    return float(low)
