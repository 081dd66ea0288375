"""Hostile inputs for the fuzz suite (``tests/test_fuzz.py``): values a scenario key,
a record's cell or a request may be given, from the plausible to the absurd."""

import math

from hypothesis import strategies as st

from ehsa.result import TRACES
from ehsa.scenario.describe import key_infos

#: The edges of the floats: the signed zeros, the subnormals, the extremes, NaN and ∞.
EDGE_FLOATS = [0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e308, -1e308, 1.7976931348623157e308]
EDGE_FLOATS += [math.nan, math.inf, -math.inf]

#: Strings a hostile hand types where a number or a word goes.
HOSTILE_TEXT = ["", " ", "nan", "inf", "-inf", "1e999", "auto", "trim", "none", "0x10", "1,5", "é", "\0"]

#: Keys that are no scenario key: unknown names, empty parts, a key below a value.
UNKNOWN_KEYS = ["bogus", "friction", "friction.bogus", "friction.", ".model", "friction..model"]
UNKNOWN_KEYS += ["", "solver.dt.x", "command.kind.more", "a.b.c.d", "FRICTION.MODEL", "friction.model "]

SERVO_KEYS = [info.key for info in key_infos("ehsa")]
MECHANISM_KEYS = [info.key for info in key_infos("mechanism")]
DEFAULTS = {info.key: info.default for info in key_infos("ehsa")}
CHOICES = {info.key: info.choices for info in key_infos("ehsa") if info.choices}

#: The keys that choose how the compiled loop is specialised (the blocks, the method,
#: a digital loop or an ideal one): a new value compiles a new loop, for minutes.
COMPILING_KEYS = {*CHOICES, "controller.sample_time", "controller.delay", "sensor.noise"}
COMPILING_KEYS |= {"sensor.delay", "sensor.quantum", "solver.dt", "solver.duration", "solver.output_dt"}
#: The numeric keys of the servomechanism a run can take many values of with one compiled loop.
NUMERIC_KEYS = sorted(
    key
    for key, value in DEFAULTS.items()
    if key not in COMPILING_KEYS and isinstance(value, (int, float)) and not isinstance(value, bool)
)

edge_floats = st.sampled_from(EDGE_FLOATS)
any_float = st.floats(allow_nan=True, allow_infinity=True) | edge_floats
huge_int = st.integers(min_value=-(2**70), max_value=2**70)


def scalars() -> st.SearchStrategy:
    """One value of any plain type a TOML file or a Python caller can give."""
    return st.one_of(
        any_float,
        huge_int,
        st.booleans(),
        st.sampled_from(HOSTILE_TEXT),
        st.text(max_size=8),
    )


def sampled_text() -> st.SearchStrategy:
    """Text (or a bool) where a number goes: a hostile word, or any short string."""
    return st.sampled_from(HOSTILE_TEXT) | st.text(max_size=8) | st.booleans()


def hostile_values() -> st.SearchStrategy:
    """A scalar, a list, or a nested table: what a key may be handed."""
    return st.one_of(
        scalars(),
        st.lists(scalars(), max_size=4),
        st.dictionaries(st.sampled_from(["kind", "a", "value", ""]), scalars(), max_size=2),
        st.none(),
    )


def near(default: float) -> st.SearchStrategy:
    """A number around a key's default: scaled by a sign, a decade or an extreme, or an edge."""
    factors = st.sampled_from([0.0, -1.0, 0.5, 0.9, 1.1, 2.0, 10.0, 1e3, 1e-3, 1e6, -1e6, 1e30])
    scaled = factors.map(lambda f: float(default) * f if default else f)
    return scaled | edge_floats


def mostly(good: st.SearchStrategy, bad: st.SearchStrategy) -> st.SearchStrategy:
    """``good`` three draws in four, ``bad`` the fourth: most inputs get past the first
    check, to reach the code behind it."""
    return st.integers(0, 3).flatmap(lambda draw: bad if draw == 3 else good)


def plausible(default: float) -> st.SearchStrategy:
    """A number a user may well set: from a tenth to ten times a key's default."""
    if not default:
        return st.sampled_from([0.0, 1e-6, 1e-3, 1.0])
    return st.floats(0.1, 10.0).map(lambda f: float(default) * f)


def key_value(keys: list[str]) -> st.SearchStrategy:
    """A (key, value) pair: a known key with a value near its default, one of its
    choices, or anything; or an unknown key."""

    def value_for(key: str) -> st.SearchStrategy:
        default = DEFAULTS.get(key)
        good = []
        if key in CHOICES:
            good.append(st.sampled_from(CHOICES[key]))
        if isinstance(default, (int, float)) and not isinstance(default, bool):
            good += [plausible(default), near(default)]
        return mostly(st.one_of(*good), hostile_values()) if good else hostile_values()

    known = st.sampled_from(keys).flatmap(lambda key: st.tuples(st.just(key), value_for(key)))
    unknown = st.tuples(st.sampled_from(UNKNOWN_KEYS) | st.text(max_size=6), hostile_values())
    return mostly(known, unknown)


def overrides(keys: list[str], max_size: int = 4) -> st.SearchStrategy:
    """A mapping of dotted keys to values, as ``load_scenario`` takes it."""
    return st.lists(key_value(keys), max_size=max_size).map(dict)


def numeric_overrides(max_size: int = 3) -> st.SearchStrategy:
    """Overrides of the keys a run takes without compiling a new loop, each plausible,
    near its default or at an edge of the floats."""

    def value(key: str) -> st.SearchStrategy:
        return st.one_of(plausible(DEFAULTS[key]), near(DEFAULTS[key]))

    pair = st.sampled_from(NUMERIC_KEYS).flatmap(lambda key: st.tuples(st.just(key), value(key)))
    return st.lists(pair, max_size=max_size).map(dict)


# ------------------------------------------------------------------ records
#: Column names a record may have: every channel, and names that are none of them.
COLUMN_NAMES = [*TRACES, "time_s", "", " t ", "xj ", "T", "pos_mm"]

cells = st.one_of(
    st.floats(min_value=-1e3, max_value=1e3),
    any_float,
    st.sampled_from(["", "abc", "1e999", "nan", "-", "1.0.0"]),
)


@st.composite
def times(draw, size: int) -> list[float]:
    """Sample times: from a start, steps of a sampling interval with glitches (a step
    a million times shorter), repeats, steps back, and the odd non-finite time."""
    start = draw(st.sampled_from([0.0, 1.0, -5.0, 1e9]))
    interval = draw(st.sampled_from([1e-4, 1e-5, 3.3e-5]))
    steps = draw(
        st.lists(
            st.sampled_from([1.0] * 12 + [1e-6, 0.0, -1.0, 2.5, 1e-300, math.nan]),
            min_size=size,
            max_size=size,
        )
    )
    t, out = start, []
    for step in steps:
        out.append(t)
        t = t + step * interval
    return out


@st.composite
def record_tables(draw) -> tuple[list[str], list[list]]:
    """A record as columns: names (a time column most often), each with its cells
    (numbers most often, with the odd hostile cell)."""
    rows = draw(st.integers(min_value=0, max_value=30))
    names = draw(st.lists(st.sampled_from(COLUMN_NAMES), min_size=1, max_size=5))
    if draw(st.integers(0, 3)):
        names = ["t", *names]
    columns = []
    for name in names:
        if name == "t" and draw(st.integers(0, 3)):
            columns.append(draw(times(rows)) if draw(st.booleans()) else [k * 1e-4 for k in range(rows)])
        elif draw(st.integers(0, 3)):
            columns.append(draw(st.lists(st.floats(-1e-3, 1e-3), min_size=rows, max_size=rows)))
        else:
            columns.append(draw(st.lists(cells, min_size=rows, max_size=rows)))
    return names, columns


@st.composite
def two_columns(draw) -> tuple[list[str], list[list]]:
    """A table signal's two columns, time and value, with the odd glitch or hostile cell."""
    rows = draw(st.integers(min_value=0, max_value=20))
    t = draw(times(rows)) if draw(st.booleans()) else [k * 1e-4 for k in range(rows)]
    values = draw(
        mostly(
            st.lists(st.floats(-1e-3, 1e-3), min_size=rows, max_size=rows),
            st.lists(cells, min_size=rows, max_size=rows),
        )
    )
    return draw(st.sampled_from([["t", "com"], ["time", "value"], ["0", "0"]])), [t, values]
