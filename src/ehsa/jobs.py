"""Jobs of many runs written into a folder that belongs to them: parameter sweeps
(:mod:`ehsa.sweep`) and fleet identifications (``ehsa.health.fleet``).

A job numbers its runs ``0 … runs − 1`` and makes the rows (and, optionally, the
traces) of a chunk of consecutive runs. Each finished chunk is written as an Arrow IPC
part file under ``DIR/parts/`` (and ``DIR/trace-parts/``), whole or not at all, and the
parts are compacted into the job's Parquet table at the end, a part at a time; an
interrupted job keeps every finished chunk and ``resume`` runs only the missing ones
(the temporaries a killed job leaves are removed by the next run into its folder).
The folder belongs to its job: ``DIR/<manifest>`` records the resolved job and ehsa's
version, a resume with anything else is refused, and while a job writes, ``DIR/.lock``
keeps any other out. Chunks run in this process (the batch core's threads), in local
processes of one thread each, or as tasks of an existing Dask cluster, with the same
table either way.
"""

import contextlib
import json
import math
import multiprocessing
import os
import shutil
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from ._io import LOCK, locked_folder, remove_temporaries, write_atomically, write_text_atomically
from ._memory import require_memory, size_text
from .errors import ScenarioError, argument_error


class Job(Protocol):
    """What :func:`run_job` needs of a job: its name in messages (``noun``), the files
    it names (``manifest_name``, ``table_name``), its run count, its row table's Arrow
    ``schema`` (a ``run`` column first), whether it keeps traces and their bytes a run,
    the most runs a default chunk holds, what to lower when the disk is too small
    (``fewer_runs``), its resolved form (:meth:`resolved`) and the rows and traces of a
    chunk (:meth:`run_chunk`). A job is pickled to the processes and tasks that run it."""

    noun: str
    manifest_name: str
    table_name: str
    runs: int
    schema: Any
    keeps_traces: bool
    largest_chunk: int
    fewer_runs: str

    def trace_bytes_per_run(self) -> int: ...

    def resolved(self) -> dict[str, Any]: ...

    def run_chunk(self, runs: range) -> tuple[list[dict[str, Any]], Any]: ...


def _one_thread() -> None:
    """Worker processes share the cores: one numba thread each."""
    import numba

    numba.set_num_threads(1)


def _worker_start(parent: int) -> None:
    """A spawned worker: one numba thread, and a watch that ends it when its parent,
    ``parent``, dies (even by ``kill -9``), rather than leaving it waiting forever."""
    _one_thread()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


def _run_chunk(job: "Job", runs: range) -> tuple[list[dict[str, Any]], Any]:
    return job.run_chunk(runs)


def _run_task(job: "Job", runs: range) -> tuple[list[dict[str, Any]], Any]:
    """A chunk as a Dask task: the cluster's threads share the cores, so the batch core
    runs on this one alone (numba's thread count is per calling thread)."""
    _one_thread()
    return job.run_chunk(runs)


#: Runs per chunk at most by default: enough for the batch core's threads and for a part
#: file to cost little beside its runs (a run of 6·10⁴ steps takes about 2 ms).
DEFAULT_CHUNK = 256
#: Chunks per worker at least by default, so that workers finishing early find more.
CHUNKS_PER_WORKER = 4
#: The kept traces a default chunk holds at most in memory [bytes].
TRACE_CHUNK_BYTES = 256 * 2**20
#: How long a Dask cluster may not answer, or have no worker, before the job stops [s].
CLUSTER_TIMEOUT = 60.0


def run_job(
    job: "Job",
    out: Path,
    workers: int = 1,
    resume: bool = False,
    chunk: int | None = None,
    progress: Callable[[int], None] | None = None,
    scheduler: str | None = None,
    timeout: float = CLUSTER_TIMEOUT,
) -> Path:
    """Run every (missing) run of ``job`` into the folder ``out`` (see the module) and
    return its compacted table; the arguments are :func:`ehsa.run_sweep`'s."""
    check_options(workers, chunk, timeout)
    if scheduler is not None:
        check_scheduler(scheduler)
    out = Path(out)
    with locked_folder(out, job.noun):
        fresh = _claim(out, job, resume)
        pending = _missing(job.runs, [] if fresh else finished_ranges(out, job))
        _check_sizes(job, out, pending, chunk)
        import pyarrow as pa

        for rows, traces in _chunk_results(job, pending, chunk, workers, scheduler, timeout):
            if fresh:  # the folder is the job's from its first part on
                write_text_atomically(
                    out / job.manifest_name, json.dumps(_manifest(job), indent=1, default=str)
                )
                fresh = False
            first = rows[0]["run"]
            if traces is not None:  # before the rows: a finished chunk has its traces
                _write_part(_part_path(out, first, "trace-parts"), traces)
            _write_part(_part_path(out, first), pa.Table.from_pylist(rows, schema=job.schema))
            if progress:
                progress(len(rows))
        return compact(out, job)


def check_options(workers: int = 1, chunk: int | None = None, timeout: float = CLUSTER_TIMEOUT) -> None:
    """Refuse :func:`run_job`'s options where they are not what it takes."""
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise argument_error("chunk", chunk, "must be a whole number ≥ 1 (runs per chunk)")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise argument_error("workers", workers, "must be a whole number ≥ 1")
    if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) or not 0 < timeout < math.inf:
        raise argument_error("timeout", timeout, "must be a finite number > 0 [s]")


# ------------------------------------------------------ the folder of a job
def _manifest(job: "Job") -> dict[str, Any]:
    from . import __version__

    return {"ehsa_version": __version__, job.noun: job.resolved()}


def _claim(out: Path, job: "Job", resume: bool) -> bool:
    """Whether ``out`` is free for this job (True), or is this job's to resume
    (False); refuse another job's results, a folder of something else, or this job
    again without ``resume``. The temporaries of a killed job's files (its manifest,
    tables and parts) are removed first: the lock is ours, no write is under way."""
    remove_temporaries(out, job.manifest_name, job.table_name, "traces.parquet")
    for kind in ("parts", "trace-parts"):
        remove_temporaries(out / kind, "part-*.arrow")
    noun = job.noun
    manifest = out / job.manifest_name
    mine = _manifest(job)
    if manifest.exists():
        try:
            theirs = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise ScenarioError(
                f"out = {str(out)!r}: its {job.manifest_name} is unreadable ({error}); choose another folder",
                "out",
            ) from None
        if theirs != json.loads(json.dumps(mine, default=str)):
            raise ScenarioError(
                f"out = {str(out)!r}: holds another {noun}'s results "
                f"({_difference(theirs, mine, noun)}); choose another folder",
                "out",
            )
        if not resume:
            raise ScenarioError(
                f"out = {str(out)!r}: holds this {noun} already; resume it or choose another folder", "out"
            )
        return False
    others = [p.name for p in out.iterdir() if p.name != LOCK]
    if others:
        raise ScenarioError(
            f"out = {str(out)!r}: not empty and not a {noun}'s folder (it holds "
            f"{', '.join(sorted(others)[:3])}{'…' if len(others) > 3 else ''}); "
            "choose an empty or new folder",
            "out",
        )
    return True


def _difference(theirs: dict, mine: dict, noun: str) -> str:
    if theirs.get("ehsa_version") != mine["ehsa_version"]:
        return f"made by ehsa {theirs.get('ehsa_version')}, this is {mine['ehsa_version']}"
    old, new = theirs.get(noun, {}), json.loads(json.dumps(mine[noun], default=str))
    differ = [key for key in new if old.get(key) != new[key]]
    if "traces" in differ and old.get("traces") is None:
        return "it kept no traces, and traces cannot be added to finished runs"
    return f"not the same: {', '.join(differ)}"


def _part_path(folder: Path, first: int, kind: str = "parts") -> Path:
    return folder / kind / f"part-{first:012d}.arrow"


def _parts(out: Path, kind: str = "parts") -> list[Path]:
    return sorted((out / kind).glob("part-*.arrow"))


def _write_part(path: Path, table) -> None:
    """A chunk's table as an Arrow IPC file: several times cheaper to write and read
    back than Parquet, which only the compacted tables need."""
    import pyarrow.feather as feather

    write_atomically(path, lambda tmp: feather.write_feather(table, tmp, compression="uncompressed"))


def _read_part(path: Path, schema=None, columns=None):
    """A part file's table; ``ScenarioError`` naming the file where it is damaged or
    not of this job (its columns differ from ``schema``)."""
    import pyarrow as pa
    import pyarrow.feather as feather

    try:
        table = feather.read_table(path, columns=columns, memory_map=True)
    except (pa.ArrowException, OSError, ValueError) as error:
        raise ScenarioError(
            f"part file {str(path)!r} is damaged ({' '.join(str(error).split())[:120]}); "
            "delete it and resume to run its chunk again"
        ) from None
    if schema is not None and columns is None and not table.schema.equals(schema):
        raise ScenarioError(
            f"part file {str(path)!r} does not belong to this job (its columns "
            "differ); delete it and resume to run its chunk again"
        )
    return table


def finished_ranges(out: Path, job: "Job | None" = None) -> list[range]:
    """The runs written in ``out``'s part files, as ascending ranges (a part holds
    the consecutive runs of one chunk). With ``job``, each part is checked against
    its schema and, where traces are kept, its trace part must be there."""
    ranges = []
    for part in _parts(out):
        runs = _read_part(part, job.schema if job else None).column("run").to_numpy()
        if not runs.size or not np.array_equal(runs, np.arange(runs[0], runs[0] + runs.size)):
            raise ScenarioError(
                f"part file {str(part)!r} does not hold one chunk of consecutive "
                "runs; delete it and resume to run its chunk again"
            )
        if ranges and runs[0] < ranges[-1].stop:
            raise ScenarioError(
                f"part file {str(part)!r} repeats runs of the part before it; delete it and resume"
            )
        traced = _part_path(out, int(runs[0]), "trace-parts")
        if job is not None and job.keeps_traces and not traced.exists():
            raise ScenarioError(
                f"trace part {str(traced)!r} is missing for runs {runs[0]}–{runs[-1]}; "
                f"delete {str(part)!r} and resume to run them again"
            )
        ranges.append(range(int(runs[0]), int(runs[-1]) + 1))
    return ranges


def finished_runs(out: str | Path) -> set[int]:
    """The run ids already written in ``out``'s part files (for a small job)."""
    return {run for block in finished_ranges(Path(out)) for run in block}


def _missing(runs: int, done: list[range]) -> list[range]:
    """The runs of ``range(runs)`` not in the ascending ranges ``done``."""
    missing, start = [], 0
    for block in done:
        if block.start > start:
            missing.append(range(start, block.start))
        start = max(start, block.stop)
    if start < runs:
        missing.append(range(start, runs))
    return missing


def _check_sizes(job: "Job", out: Path, pending: list[range], chunk: int | None) -> None:
    """Refuse up front a job whose chunks would not fit in memory or whose tables would
    not fit on the disk: the run table (each column's bytes, messages counted long)
    written twice (parts, then Parquet), and the kept traces likewise."""
    runs = sum(len(block) for block in pending)
    per_row = 8 * len(job.schema) + 200
    per_run = per_row + (job.trace_bytes_per_run() if job.keeps_traces else 0)
    needed = 2 * runs * per_run
    free = shutil.disk_usage(out).free
    if needed > free:
        raise ScenarioError(
            f"the {job.noun}'s {runs} runs would need about {size_text(needed)} on disk in "
            f"{str(out)!r}, more than the {size_text(free)} free; {job.fewer_runs}"
        )
    if job.keeps_traces:
        largest = min(chunk or job.largest_chunk, runs) or 1
        require_memory(
            largest * 2 * job.trace_bytes_per_run(),
            f"a chunk of {largest} runs keeping traces",
            "keep fewer traces (traces.every, traces.names) or lower chunk",
        )


def _chunks(
    pending: list[range], chunk: int | None, workers: int, largest: int = DEFAULT_CHUNK
) -> list[range]:
    """The ascending ``pending`` ranges in chunks of ``chunk`` runs, or by default of at
    most ``largest``, fewer to give each of ``workers`` several; a chunk never spans a
    gap (finished runs), so that every part file holds a range of runs and the parts in
    order hold the runs in order."""
    if chunk is None:
        total = sum(len(block) for block in pending)
        balanced = total // (CHUNKS_PER_WORKER * workers) if workers > 1 else largest
        chunk = max(min(largest, balanced), 1)
    return [block[i : i + chunk] for block in pending for i in range(0, len(block), chunk)]


def _chunk_results(
    job: "Job", pending: list[range], chunk: int | None, workers: int, scheduler: str | None, timeout: float
) -> Iterable[tuple[list[dict[str, Any]], Any]]:
    """The rows and traces of each chunk, as they finish."""
    largest = job.largest_chunk
    if scheduler:
        yield from _on_cluster(job, pending, chunk, largest, scheduler, timeout)
    elif workers <= 1:
        yield from (job.run_chunk(c) for c in _chunks(pending, chunk, 1, largest))
    else:
        # spawned, not forked: a fork would copy numba's running thread pool
        spawn = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(
            max_workers=workers, mp_context=spawn, initializer=_worker_start, initargs=(os.getpid(),)
        ) as pool:
            chunks = _chunks(pending, chunk, workers, largest)
            yield from pool.map(_run_chunk, [job] * len(chunks), chunks)


def _on_cluster(
    job: "Job", pending: list[range], chunk: int | None, largest: int, scheduler: str, timeout: float
) -> Iterable[tuple[list[dict[str, Any]], Any]]:
    """The chunks as tasks of the Dask cluster at ``scheduler``, as they finish; a
    cluster that does not answer, loses every worker or fails a task stops the job
    with one clear error within ``timeout`` seconds."""
    try:
        import distributed
    except ImportError:
        raise ScenarioError(
            "scheduler: needs dask.distributed (pip install 'ehsa[cluster]')", "scheduler"
        ) from None
    restore = _quiet_loggers("distributed", "tornado")  # its failures reach the user as one line
    try:
        client = _connect(distributed, scheduler, timeout)
        try:
            yield from _tasks(distributed, client, job, pending, chunk, largest, scheduler, timeout)
        except (OSError, distributed.comm.core.CommClosedError) as error:
            raise ScenarioError(
                f"scheduler = {scheduler!r}: the cluster stopped answering ({error}); the "
                "finished chunks are kept (resume later)",
                "scheduler",
            ) from None
        finally:
            _close(client)
    finally:
        restore()


def _tasks(distributed, client, job, pending, chunk, largest, scheduler, timeout):
    """The chunks' results as the cluster's workers finish them; no worker for
    ``timeout`` seconds stops the job."""
    chunks = _chunks(pending, chunk, max(sum(client.nthreads().values()), 1), largest)
    # each task carries the job (a few kB): a lost worker's tasks can run elsewhere
    waiting = set(client.map(_run_task, [job] * len(chunks), chunks, pure=False))
    idle_since = time.monotonic()
    while waiting:
        done, waiting = _wait_some(distributed, waiting, min(1.0, timeout))
        for future in done:
            yield _task_result(future, scheduler)
        if done or _has_workers(client, timeout):
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since > timeout:
            raise ScenarioError(
                f"scheduler = {scheduler!r}: the cluster has had no worker for "
                f"{timeout:g} s; the finished chunks are kept (resume later)",
                "scheduler",
            )


def check_scheduler(scheduler: str) -> None:
    """Refuse what is not a Dask scheduler address, ``tcp://HOST:PORT`` (or ``tls://``,
    ``ws://``, ``wss://``), before any work."""
    scheme, sep, location = str(scheduler).partition("://")
    host, _, port = location.rpartition(":")
    try:
        valid = sep and scheme in ("tcp", "tls", "ws", "wss") and host and 0 < int(port) < 65536
    except ValueError:
        valid = False
    if not valid:
        raise argument_error(
            "scheduler",
            scheduler,
            "must be a Dask scheduler address, "
            "tcp://HOST:PORT (or tls://, ws://, wss://) with a port from 1 to 65535",
        )


def _connect(distributed, scheduler: str, timeout: float):
    """A client of the scheduler at ``scheduler``, or ``ScenarioError`` within
    ``timeout`` seconds: nothing listening, or something that is not a Dask scheduler
    (which can leave a handshake hanging, hence the watch)."""
    check_scheduler(scheduler)
    made: dict = {}

    def connect() -> None:
        try:
            made["client"] = distributed.Client(scheduler, timeout=f"{timeout}s")
        except Exception as error:  # reported below, in one line
            made["error"] = error

    thread = threading.Thread(target=connect, daemon=True)
    thread.start()
    thread.join(timeout)
    if "client" in made:
        return made["client"]
    reason = made.get("error") or f"no answer within {timeout:g} s: not a Dask scheduler?"
    raise ScenarioError(
        f"scheduler = {scheduler!r}: no Dask scheduler answers ({' '.join(str(reason).split())[:160]})",
        "scheduler",
    )


def _quiet_loggers(*names: str) -> Callable[[], None]:
    """Silence the loggers ``names`` below CRITICAL; the function returned restores them."""
    import logging

    loggers = [logging.getLogger(name) for name in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)

    def restore() -> None:
        for logger, level in zip(loggers, levels):
            logger.setLevel(level)

    return restore


def _wait_some(distributed, futures: set, seconds: float) -> tuple[set, set]:
    """The futures done within ``seconds`` (at least one, unless the time runs out);
    a future the cluster lost or cancelled counts as done (its result says why)."""
    try:
        done, waiting = distributed.wait(futures, timeout=seconds, return_when="FIRST_COMPLETED")
    except TimeoutError:
        return set(), futures
    except Exception:  # cancelled futures: report the first as failed
        lost = {f for f in futures if f.cancelled() or f.status in ("error", "lost")}
        return lost or set(list(futures)[:1]), futures - lost
    return set(done), set(waiting)


def _has_workers(client, timeout: float) -> bool:
    try:
        return bool(client.nthreads())
    except Exception:  # an unreachable scheduler has no worker for us
        return False


def _task_result(future, scheduler: str):
    """A finished chunk's rows and traces, or the error of a chunk the cluster lost."""
    try:
        result = future.result()
    except ScenarioError:
        raise
    except Exception as error:  # a worker killed, a task lost
        why = f"{type(error).__name__}: {' '.join(str(error).split())[:160]}"
    else:
        if isinstance(result, tuple):
            return result
        why = f"the task ended {future.status}"
    raise ScenarioError(
        f"scheduler = {scheduler!r}: a chunk failed on the cluster ({why}); the "
        "finished chunks are kept (resume later)",
        "scheduler",
    )


def _close(client) -> None:
    with contextlib.suppress(Exception):  # a cluster that is gone needs no goodbye
        client.close(timeout=5)


def compact(out: Path, job: "Job") -> Path:
    """Gather the part files into the job's table (``runs.parquet`` of a sweep), sorted
    by run, and the trace parts of finished chunks into ``traces.parquet``, one row
    group per chunk, a part at a time (each file whole or not at all)."""
    import pyarrow.parquet as pq

    finished_ranges(out, job)  # every part whole, of this job, in order
    parts = _parts(out)
    schema = job.schema

    def write_rows(tmp: Path) -> None:
        with pq.ParquetWriter(tmp, schema) as writer:
            for part in parts:
                writer.write_table(_read_part(part, schema))

    path = out / job.table_name
    write_atomically(path, write_rows)
    if job.keeps_traces:
        traced = [out / "trace-parts" / p.name for p in parts]
        write_atomically(out / "traces.parquet", lambda tmp: _concatenate(traced, tmp))
    return path


def _concatenate(parts: list[Path], path: Path) -> None:
    """Stream the Arrow IPC ``parts`` into one Parquet file, a part at a time."""
    import pyarrow.parquet as pq

    schema = _read_part(parts[0]).schema  # floats: dictionaries would only cost time
    with pq.ParquetWriter(path, schema, use_dictionary=False) as writer:
        for part in parts:
            writer.write_table(_read_part(part, schema))
