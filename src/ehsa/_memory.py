"""Memory a job would need, checked before it is spent."""

import os
from pathlib import Path

from .errors import ScenarioError


def available_memory() -> int:
    """Bytes a new allocation can get without swapping [B]: Linux's ``MemAvailable``,
    capped by a cgroup (container) limit; elsewhere the physical memory."""
    available = None
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                available = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    if available is None:
        try:
            available = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
        except (ValueError, OSError, AttributeError):
            return 2**62
    try:
        limit = Path("/sys/fs/cgroup/memory.max").read_text().strip()
        used = int(Path("/sys/fs/cgroup/memory.current").read_text())
        if limit != "max":
            available = min(available, int(limit) - used)
    except (OSError, ValueError):
        pass
    return max(available, 0)


def size_text(nbytes: float) -> str:
    """``1.5 GiB``, ``320 MiB``…"""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if nbytes >= size:
            return f"{nbytes / size:.3g} {unit}"
    return f"{nbytes:.0f} B"


#: Jobs smaller than this are not checked [B]: any machine that runs Python has it free,
#: and reading the free memory costs more than a short run.
UNCHECKED_BYTES = 64 * 2**20


def require_memory(nbytes: float, what: str, remedy: str, argument: str | None = None) -> None:
    """Refuse a job whose ``what`` would need ``nbytes`` of memory, more than the
    machine has free; the message says the size and ``remedy`` (the key to change)."""
    if nbytes < UNCHECKED_BYTES:
        return
    free = available_memory()
    if nbytes > free:
        raise ScenarioError(
            f"{what} would need {size_text(nbytes)} of memory, more than the "
            f"{size_text(free)} available; {remedy}",
            argument,
        )
