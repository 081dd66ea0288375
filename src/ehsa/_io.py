"""Output files that appear whole or not at all, and errors that name them (never the
temporary file they were written to)."""

import os
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path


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
