"""Output files that appear whole or not at all, and errors that name them (never the
temporary file they were written to); folders that belong to one writer at a time.

A file is written to a temporary beside it, ``.NAME.XXXXXXXX.tmp``, then renamed to
``NAME``. A writer killed (``kill -9``) before the rename leaves its temporary: the
next writer of the folder, holding its lock (:func:`locked_folder`), knows that no
write is under way there and removes the temporaries of its own files
(:func:`remove_temporaries`).
"""

import os
import re
import tempfile
import threading
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from fnmatch import fnmatchcase
from pathlib import Path

from .errors import ScenarioError, argument_error

#: The file of a folder whose lock its writer holds (see :func:`locked_folder`).
LOCK = ".lock"
#: A temporary of :func:`write_all_atomically`: ``.NAME.XXXXXXXX.tmp`` for the file ``NAME``.
TEMPORARY = re.compile(r"\.(?P<target>.+)\.[^.]+\.tmp")
#: The folders this process holds, each with the thread holding it.
_held: set[tuple[str, int]] = set()


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _named(error: OSError, path: Path) -> OSError:
    return OSError(error.errno, error.strerror, str(path))


def _temporary(path: Path) -> Path:
    """A new, empty temporary file beside ``path``."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as error:
        raise _named(error, path) from None
    os.close(fd)
    return Path(tmp)


def write_all_atomically(writes: Mapping[Path, Callable[[Path], None]]) -> None:
    """Write every file of ``writes`` (path → ``write(tmp)``), each to a temporary beside
    it, then put them in place, last to first (the first, the main file, appears when
    what describes it is there). If any write or move fails, none of the files is left
    new; the error names the file, not its temporary."""
    temporaries: list[tuple[Path, Path]] = []
    placed: list[Path] = []
    try:
        for path, write in writes.items():
            path = Path(path)
            tmp = _temporary(path)
            temporaries.append((path, tmp))
            try:
                write(tmp)
                os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a user expects
            except OSError as error:
                raise _named(error, path) from None
        for path, tmp in reversed(temporaries):
            if path.is_dir():
                raise OSError(21, "Is a directory", str(path))
            try:
                os.replace(tmp, path)
            except OSError as error:
                raise _named(error, path) from None
            placed.append(path)
    except BaseException:
        for path in placed:
            path.unlink(missing_ok=True)
        raise
    finally:
        for _, tmp in temporaries:
            tmp.unlink(missing_ok=True)


def write_atomically(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``."""
    write_all_atomically({Path(path): write})
    return Path(path)


def write_text_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def check_writable_folder(folder: str | Path) -> Path:
    """``folder``, created if need be, once a file could be made in it (so a job
    fails before its work, not after); ``OSError`` naming the folder otherwise."""
    folder = Path(folder)
    if str(folder) == "":
        raise OSError(22, "an output folder needs a name", "")
    if folder.exists() and not folder.is_dir():
        raise OSError(20, "Not a folder", str(folder))
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".ehsa-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise _named(error, folder) from None
    return folder


# ------------------------------------------------------------ folders of one writer
@contextmanager
def locked_folder(out: Path, noun: str) -> Iterator[None]:
    """Hold ``out/.lock`` (``out`` created if need be) for the block: a second writer,
    in this process or another, gets a clear error naming the holder, not a folder of
    interleaved results. The lock ends with the process, however it ends; a folder
    this block created is removed if it fails before anything but the lock is in it.
    The thread that holds the folder may enter the block again (a writer called by the
    job that holds it)."""
    out = Path(out)
    if str(out) in ("", "."):
        raise argument_error("out", str(out), f"must name the {noun}'s own folder")
    held = (str(out.resolve()), threading.get_ident())
    if held in _held:
        yield
        return
    created = not out.exists()
    if out.exists() and not out.is_dir():
        raise OSError(20, "Not a folder", str(out))
    try:
        out.mkdir(parents=True, exist_ok=True)
        handle = open(out / LOCK, "a+")  # noqa: SIM115 (held open while the job writes)
    except OSError as error:
        raise _named(error, out) from None
    with handle:
        if not _try_lock(handle):
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise ScenarioError(
                f"out = {str(out)!r}: in use by another ehsa {noun} ({holder}); "
                "wait for it to end or choose another folder",
                "out",
            )
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}\n")
        handle.flush()
        _held.add(held)
        try:
            yield
        except BaseException:
            if created and [p.name for p in out.iterdir()] == [LOCK]:  # refused before any work
                (out / LOCK).unlink()
                out.rmdir()
            raise
        finally:
            _held.discard(held)


def _try_lock(handle) -> bool:
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(handle.fileno(), msvcrt.LK_NBLCK, 1)
            return True
        except OSError:
            return False
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except OSError:
        return False


def remove_temporaries(folder: Path, *targets: str) -> set[str]:
    """Remove the temporaries that writes of files named like ``targets`` (glob
    patterns, such as ``"part-*.arrow"``) left in ``folder``, and return the names of
    the files they were for. Call it holding the folder's lock: no write of its own is
    then under way, and a temporary is a killed writer's."""
    removed: set[str] = set()
    if not Path(folder).is_dir():
        return removed
    for entry in Path(folder).iterdir():
        match = TEMPORARY.fullmatch(entry.name)
        if match and any(fnmatchcase(match["target"], target) for target in targets) and entry.is_file():
            entry.unlink(missing_ok=True)
            removed.add(match["target"])
    return removed
