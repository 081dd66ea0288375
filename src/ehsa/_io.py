"""Output files that appear whole or not at all."""

import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import ExitStack, contextmanager
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def _temporary_beside(path: Path) -> Iterator[Path]:
    """A temporary file beside ``path``, renamed to it when the block ends without an
    error and removed otherwise. An ``OSError`` names ``path``, never the temporary."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as error:
        raise OSError(error.errno, error.strerror, str(path)) from None
    os.close(fd)
    try:
        try:
            yield Path(tmp)
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 is not what a user expects
        except OSError as error:
            raise OSError(error.errno, error.strerror, str(path)) from None
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_atomically(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, then rename it to ``path``."""
    path = Path(path)
    with _temporary_beside(path) as tmp:
        write(tmp)
    return path


def write_all_atomically(writes: Mapping[Path, Callable[[Path], None]]) -> None:
    """Write every file of ``writes`` (path → ``write(tmp)``) to its temporary first and
    rename them only when all succeeded, last to first (so the first, the main file,
    appears when what describes it is there)."""
    with ExitStack() as stack:
        for path, write in writes.items():
            write(stack.enter_context(_temporary_beside(Path(path))))


def write_text_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def check_writable_folder(folder: str | Path) -> Path:
    """``folder``, created if need be, once a file could be made in it (so a job
    fails before its work, not after); ``OSError`` naming the folder otherwise."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".ehsa-probe-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as error:
        raise OSError(error.errno, error.strerror, str(folder)) from None
    return folder
