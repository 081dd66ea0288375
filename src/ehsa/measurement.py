"""Measured records in: a test-bench recording or a flight-data extract as ehsa's
channels, in SI units.

``read_measurement`` reads a CSV file (a header row of column names, then numbers), a
Parquet file or a MATLAB ``.mat`` file (v5 through scipy; v7.3, an HDF5 file, through
h5py, the extra ``mat``). A channel is the file's column of the same name (``t``,
``com``, ``xj``, ``p12``…, :data:`CHANNELS`) unless ``columns`` maps it to another
column with a scale factor to SI::

    columns = {"t": "time_s", "xj": {"name": "pos_mm", "scale": 1e-3}}

Column names compare without the blanks around them (a header ``t, com, xj`` names
``xj``). A column the record does not read is ignored, whatever its name (empty, or
the name of another); a column it reads must be the only one of its name.

The times must be finite and increase strictly (the sampling may be non-uniform); no
value may be NaN or infinite, unless ``drop_nan`` drops the rows that hold one. Every
fault is one line naming the file, the column and the first bad row (rows count from
1, the first row of data).
"""

import hashlib
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from ._memory import require_memory
from .errors import ScenarioError
from .result import TRACES

#: The channels a measurement of the servomechanism can carry, with their SI units.
CHANNELS = {name: unit for name, (unit, _) in TRACES.items() if name not in ("x", "v", "force")}

#: The file formats read, by suffix.
FORMATS = {".csv": "CSV", ".parquet": "Parquet", ".pq": "Parquet", ".mat": "MATLAB"}


@dataclass(frozen=True, eq=False)
class Measurement:
    """A validated record: the times ``t`` [s] and each channel read, by ehsa's name, in
    SI units; ``columns`` says which column of ``path`` each came from."""

    path: str
    t: np.ndarray
    channels: dict[str, np.ndarray]
    columns: dict[str, str]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.channels[name]

    def __contains__(self, name: str) -> bool:
        return name in self.channels

    @property
    def duration(self) -> float:
        """``t[-1] − t[0]`` [s]."""
        return float(self.t[-1] - self.t[0])

    @property
    def shortest_interval(self) -> float:
        """The smallest time between two samples [s]."""
        return float(np.min(np.diff(self.t)))

    @cached_property
    def digest(self) -> str:
        """Equal for two measurements exactly when their times and channels are."""
        content = hashlib.sha256(self.t.tobytes())
        for name in sorted(self.channels):
            content.update(name.encode() + self.channels[name].tobytes())
        return content.hexdigest()

    def require(self, names: Iterable[str], role: str) -> None:
        """Refuse a record without the channels ``names``, which ``role`` needs."""
        missing = [name for name in names if name not in self.channels]
        if missing:
            have = ", ".join(self.channels) or "none"
            raise ScenarioError(
                f"measurement {self.path!r}: {role} needs the channel{'s' * (len(missing) > 1)} "
                f"{', '.join(missing)}, which it does not have (it has {have}; map a column to "
                "a channel with columns)"
            )


@dataclass(frozen=True, eq=False)
class Measurements(Measurement):
    """Several records of one unit, compared together (a joint fit): ``parts``, each a
    :class:`Measurement`; as one, their samples end to end (each record's times follow
    the last sample before it by its own first interval) with the channels they all
    have, so that what reads a record whole (its residuals, its figure) reads them all."""

    parts: tuple[Measurement, ...] = ()

    @classmethod
    def of(cls, parts: Iterable[Measurement]) -> "Measurements":
        parts = tuple(parts)
        shared = [name for name in parts[0].channels if all(name in part for part in parts)]
        times, end = [], 0.0
        for part in parts:
            shifted = part.t - part.t[0] + (end + float(part.t[1] - part.t[0]) if times else 0.0)
            times.append(shifted)
            end = float(shifted[-1])
        return cls(
            " + ".join(part.path for part in parts),
            np.concatenate(times),
            {name: np.concatenate([part[name] for part in parts]) for name in shared},
            {name: parts[0].columns.get(name, name) for name in shared},
            parts,
        )

    @cached_property
    def digest(self) -> str:
        """Equal for two lists of records exactly when their records, in order, are."""
        return hashlib.sha256("".join(part.digest for part in self.parts).encode()).hexdigest()

    def require(self, names: Iterable[str], role: str) -> None:
        """Refuse the records if one of them lacks a channel of ``names``."""
        for part in self.parts:
            part.require(names, role)

    def locate(self, index: int) -> tuple[Measurement, float]:
        """The record that holds the sample ``index`` of the records end to end, and its
        time [s from that record's start]."""
        for part in self.parts:
            if index < part.t.size:
                return part, float(part.t[index] - part.t[0])
            index -= part.t.size
        raise IndexError(index)


def read_measurement(
    path: str | Path, columns: Mapping[str, Any] | None = None, drop_nan: bool = False
) -> Measurement:
    """Read a measured record as ehsa's channels.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.csv`` (header row of column names), ``.parquet`` or ``.mat`` file.
    columns : mapping, optional
        Channel name → the file's column name, or ``{"name": COLUMN, "scale": FACTOR}``
        (the value in SI is the column's times the factor). A channel not mapped is
        read from the column of its own name, when there is one.
    drop_nan : bool, optional
        Drop the rows where a channel is NaN or infinite instead of refusing them.

    Returns
    -------
    Measurement
        The times (column ``t``) and every channel found, SI units.

    Raises
    ------
    ScenarioError
        One line naming the fault: no such file, an unknown format or channel, a
        missing or non-numeric column, a time that does not increase, a value that is
        not finite (the column and the first bad row).
    """
    if not isinstance(path, (str, Path)):
        raise TypeError(f"read_measurement(path): expected a file path, got {type(path).__name__}")
    if not isinstance(drop_nan, bool):
        raise ScenarioError(f"drop_nan = {drop_nan!r}: must be true or false")
    path = Path(path)
    name = f"measurement {str(path)!r}"
    mapping = _mapping(columns or {})
    if not path.is_file():
        raise ScenarioError(f"{name}: not a file" if path.exists() else f"{name}: no such file")
    suffix = path.suffix.lower()
    if suffix not in FORMATS:
        raise ScenarioError(f"{name}: unknown format {path.suffix!r} (allowed: .csv, .parquet, .mat)")
    table = {".csv": _csv_columns, ".mat": _mat_columns}.get(suffix, _parquet_columns)(path, name)
    sources = {channel: mapping.get(channel, (channel, 1.0)) for channel in CHANNELS}
    for channel, (column, _) in mapping.items():
        if column not in table.names:
            raise ScenarioError(
                f"{name}: columns.{channel} = {column!r} is not a column of the file (it has {table.listing})"
            )
    if sources["t"][0] not in table.names:
        raise ScenarioError(
            f"{name}: no time column {sources['t'][0]!r} (map it with columns.t; the file has "
            f"{table.listing})"
        )
    found = {channel: source for channel, source in sources.items() if source[0] in table.names}
    values = {
        channel: _scaled(_numbers(table.column(channel, column, name), column, name), channel, scale, name)
        for channel, (column, scale) in found.items()
    }
    for channel, column in values.items():
        if column.size != values["t"].size:
            raise ScenarioError(
                f"{name}: column {found[channel][0]!r} ({channel}) has {column.size} rows, the "
                f"time column {found['t'][0]!r} {values['t'].size}"
            )
    values = _finite(values, found, name, drop_nan)
    t = values.pop("t")
    if t.size < 2:
        raise ScenarioError(f"{name}: needs at least two rows of data, it has {t.size}")
    steps = np.diff(t)
    if not np.all(steps > 0):
        row = int(np.argmax(~(steps > 0))) + 1
        raise ScenarioError(
            f"{name}: column {found['t'][0]!r} (t) must increase strictly; row {row + 1} "
            f"({float(t[row])!r}) follows {float(t[row - 1])!r}"
        )
    return Measurement(str(path), t, values, {channel: column for channel, (column, _) in found.items()})


def _mapping(columns: Mapping[str, Any]) -> dict[str, tuple[str, float]]:
    """``columns`` as channel → (column, scale), each entry checked."""
    if not isinstance(columns, Mapping):
        raise ScenarioError(f"columns = {columns!r}: must be a table of channel = column name")
    mapping = {}
    for channel, source in columns.items():
        where = f"columns.{channel}"
        if channel not in CHANNELS:
            raise ScenarioError(f"{where}: {channel!r} is not a channel (allowed: {', '.join(CHANNELS)})")
        given, source = source, {"name": source} if isinstance(source, str) else source
        if (
            not isinstance(source, Mapping)
            or not isinstance(source.get("name"), str)
            or not source["name"].strip()
        ):
            raise ScenarioError(
                f"{where} = {given!r}: must be a column name or {{name = COLUMN, scale = FACTOR}}"
            )
        unknown = set(source) - {"name", "scale"}
        if unknown:
            raise ScenarioError(f"{where}.{sorted(unknown)[0]}: unknown key (allowed: name, scale)")
        scale = source.get("scale", 1.0)
        if (
            isinstance(scale, bool)
            or not isinstance(scale, (int, float))
            or not np.isfinite(scale)
            or scale == 0
        ):
            raise ScenarioError(f"{where}.scale = {scale!r}: must be a finite number other than 0")
        mapping[channel] = (source["name"].strip(), float(scale))
    return mapping


def _scaled(values: np.ndarray, channel: str, scale: float, name: str) -> np.ndarray:
    """``values`` times ``scale``; refuse a factor that makes a finite value overflow."""
    with np.errstate(over="ignore"):
        scaled = values * scale
    overflow = np.isfinite(values) & ~np.isfinite(scaled)
    if overflow.any():
        row = int(np.argmax(overflow))
        raise ScenarioError(
            f"{name}: columns.{channel}.scale = {scale!r} makes row {row + 1}'s {float(values[row])!r} "
            "overflow (must keep every value finite)"
        )
    return scaled


def _numbers(values: Any, column: str, name: str) -> np.ndarray:
    """A column as floats (a missing cell as NaN); refuse one that holds text."""
    if isinstance(values, np.ndarray) and values.dtype.kind in "fiub":
        return values.astype(float).ravel()
    cells = list(values)
    for row, cell in enumerate(cells, start=1):
        if cell is None:
            continue
        try:
            float(cell)
        except (TypeError, ValueError):
            raise ScenarioError(f"{name}: column {column!r}, row {row}: {cell!r} is not a number") from None
    return np.array([np.nan if cell is None else float(cell) for cell in cells])


def _finite(values: dict, found: dict, name: str, drop_nan: bool) -> dict:
    """Every channel finite: the rows with a NaN or infinite value dropped (with
    ``drop_nan``), or the first such value refused."""
    bad = np.zeros(values["t"].size, dtype=bool)
    for channel, column in values.items():
        finite = np.isfinite(column)
        if drop_nan:
            bad |= ~finite
        elif not finite.all():
            row = int(np.argmin(finite))
            raise ScenarioError(
                f"{name}: column {found[channel][0]!r} ({channel}) is {float(column[row])!r} at row "
                f"{row + 1} (drop_nan = true drops such rows)"
            )
    return {channel: column[~bad] for channel, column in values.items()} if bad.any() else values


# ---------------------------------------------------------------- the formats
@dataclass(frozen=True)
class _Columns:
    """A file's columns: their names in the file's order, without the blanks around
    them (a name may repeat, or be empty), and ``read(i)``, the values of the i-th
    (numbers as an array, anything else as Python values); ``numbered`` when a
    column's place in the file is its place here (a table's, not a MAT file's)."""

    names: list[str]
    read: Callable[[int], Any]
    numbered: bool

    @property
    def listing(self) -> str:
        """The first distinct names, for a message (an empty one as ``''``)."""
        unique = list(dict.fromkeys(self.names))
        shown = ", ".join(column or "''" for column in unique[:12])
        return shown + ("…" if len(unique) > 12 else "")

    def column(self, channel: str, column: str, name: str) -> Any:
        """The values of the only column named ``column``, which ``channel`` reads."""
        positions = [i for i, other in enumerate(self.names) if other == column]
        if len(positions) > 1:
            where = f" (columns {', '.join(str(i + 1) for i in positions)})" if self.numbered else ""
            raise ScenarioError(
                f"{name}: {len(positions)} columns are named {column!r}{where}, the name the "
                f"channel {channel} reads; rename them in the file, or map {channel} to another "
                f"column with columns.{channel}"
            )
        return self.read(positions[0])


def _csv_columns(path: Path, name: str) -> _Columns:
    import pyarrow as pa
    import pyarrow.csv as csv

    size = path.stat().st_size
    require_memory(8 * size, f"{name} ({size} B)", "read a shorter record or resample it")
    try:
        table = csv.read_csv(path)
        names = table.column_names  # decoded here: a header that is not UTF-8 fails here
    except (pa.ArrowException, OSError, UnicodeDecodeError) as error:
        raise ScenarioError(
            f"{name}: not a readable CSV file ({' '.join(str(error).split())[:160]})"
        ) from None
    if len(names) == 1 and any(sep in names[0] for sep in (";", "\t")):
        raise ScenarioError(f"{name}: its columns must be separated by commas (the header is {names[0]!r})")
    return _arrow_columns(table)


def _parquet_columns(path: Path, name: str) -> _Columns:
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        metadata = pq.read_metadata(path)
        require_memory(
            16 * metadata.num_rows * metadata.num_columns, name, "read a shorter record or fewer columns"
        )
        table = pq.ParquetFile(path).read()  # as stored: read_table refuses a repeated name
    except (pa.ArrowException, OSError) as error:
        raise ScenarioError(
            f"{name}: not a readable Parquet file ({' '.join(str(error).split())[:160]})"
        ) from None
    return _arrow_columns(table)


def _arrow_columns(table) -> _Columns:
    """An Arrow table's columns, by position (its names may repeat)."""
    names = [column.strip() for column in table.column_names]
    return _Columns(names, lambda i: _arrow_column(table.column(i)), numbered=True)


def _arrow_column(column) -> Any:
    """Numbers as a float array (nulls as NaN); anything else as Python values."""
    import pyarrow as pa

    if pa.types.is_integer(column.type) or pa.types.is_floating(column.type):
        return column.to_numpy(zero_copy_only=False).astype(float)
    if pa.types.is_null(column.type):
        return np.full(len(column), np.nan)
    return column.to_pylist()


def _mat_columns(path: Path, name: str) -> _Columns:
    """The vectors of a MAT file by variable name (a struct's fields as
    ``variable.field``)."""
    import scipy.io

    require_memory(4 * path.stat().st_size, name, "read a shorter record")
    try:
        content = scipy.io.loadmat(path, squeeze_me=True, struct_as_record=False)
    except NotImplementedError:  # v7.3: an HDF5 file
        return _mat73_columns(path, name)
    except MemoryError:
        raise
    except Exception as error:  # scipy's parser fails on damaged files in many ways
        raise ScenarioError(
            f"{name}: not a readable MAT file ({' '.join(str(error).split())[:160]})"
        ) from None
    columns = []
    for variable, value in content.items():
        if variable.startswith("__"):
            continue
        if isinstance(value, scipy.io.matlab.mat_struct):
            for field in value._fieldnames:
                columns.append((f"{variable}.{field}", np.asarray(getattr(value, field))))
        else:
            columns.append((variable, np.asarray(value)))
    return _vectors(columns)


def _mat73_columns(path: Path, name: str) -> _Columns:
    try:
        import h5py
    except ImportError:
        raise ScenarioError(
            f"{name}: a MATLAB v7.3 file needs h5py (pip install 'ehsa[mat]'), or save it with -v7"
        ) from None
    columns = []
    try:
        with h5py.File(path, "r") as content:
            for variable, item in content.items():
                if variable.startswith("#"):  # MATLAB's references
                    continue
                fields = item.items() if isinstance(item, h5py.Group) else [(None, item)]
                for field, dataset in fields:
                    if _mat73_numbers(dataset):
                        key = variable if field is None else f"{variable}.{field}"
                        columns.append((key, np.asarray(dataset[()]).squeeze()))
    except OSError as error:
        raise ScenarioError(
            f"{name}: not a readable MAT v7.3 file ({' '.join(str(error).split())[:160]})"
        ) from None
    return _vectors(columns)


def _mat73_numbers(dataset) -> bool:
    """A v7.3 dataset that holds numbers: not text (class ``char``, stored as uint16)
    and not an empty array (stored as its dimensions, with ``MATLAB_empty``)."""
    import h5py

    if not isinstance(dataset, h5py.Dataset) or dataset.dtype.kind not in "fiu":
        return False
    matlab_class = dataset.attrs.get("MATLAB_class", b"")
    matlab_class = matlab_class.decode() if isinstance(matlab_class, bytes) else str(matlab_class)
    return matlab_class != "char" and not dataset.attrs.get("MATLAB_empty", 0)


def _vectors(columns: list[tuple[str, np.ndarray]]) -> _Columns:
    """The vectors of numbers among a MAT file's named values (``variable.field`` may
    also be a variable's name in a v7.3 file: both are kept, as a repeated name)."""
    kept = [(column.strip(), value) for column, value in columns if _is_vector(value)]
    return _Columns([column for column, _ in kept], lambda i: kept[i][1], numbered=False)


def _is_vector(value: np.ndarray) -> bool:
    return value.ndim == 1 and value.dtype.kind in "fiub" and value.size > 0
