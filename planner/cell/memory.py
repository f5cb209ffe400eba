"""How much memory this process may still take (the operating system's view), and the budget a
run is held to: the work estimate (:mod:`planner.cell.estimate`) and ``verify`` ask here.
"""

from __future__ import annotations

import os

from coordmotion.planner.cell.table import MAX_SAMPLES

#: Memory per row of a program CSV that ``verify`` reads (its rows, FK and checks), bytes: the
#: bound of most_rows().
BYTES_PER_SAMPLE = 2_500
#: Most memory (bytes) a cell may ask for; also at most half of what the machine has free,
#: since other work shares it.
MEMORY_BUDGET_BYTES = 4 * 2**30


def available_memory_bytes() -> int:
    """Memory this process may still take: what the machine has free now (MemAvailable of
    /proc/meminfo, else the free pages), or less where the process runs under an address-space
    limit (``ulimit -v``, RLIMIT_AS): that limit less the address space it already holds."""
    free = _machine_free_bytes()
    room = _address_space_room_bytes()
    return free if room is None else min(free, room)


def _address_space_room_bytes() -> int | None:
    """RLIMIT_AS less this process's present virtual size (VmSize), or None without a limit."""
    try:
        import resource

        limit = resource.getrlimit(resource.RLIMIT_AS)[0]
        if limit == resource.RLIM_INFINITY or limit < 0:
            return None
        with open("/proc/self/statm", "rb") as f:
            size = int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (ImportError, OSError, ValueError, IndexError):
        return None
    return max(0, limit - size)


def _machine_free_bytes() -> int:
    """What the machine has free now: MemAvailable of /proc/meminfo, else the free pages."""
    try:
        with open("/proc/meminfo", "rb") as f:
            for line in f.read(64 * 1024).decode("ascii", "replace").splitlines():
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return MEMORY_BUDGET_BYTES


def memory_budget_bytes() -> int:
    """Most memory one run may take: half of what is free now, at most MEMORY_BUDGET_BYTES."""
    return min(MEMORY_BUDGET_BYTES, available_memory_bytes() // 2)


def most_rows() -> int:
    """Most rows of a program the tool holds (a CSV to verify): MAX_SAMPLES, or what fits the
    memory budget at BYTES_PER_SAMPLE a row."""
    return int(min(MAX_SAMPLES, memory_budget_bytes() // BYTES_PER_SAMPLE))


def bytes_text(count: float) -> str:
    """Bytes for a person: GB (2**30) with one decimal from 1 GB up, else whole MB (2**20)."""
    return f"{count / 2**30:.1f} GB" if count >= 2**30 else f"{count / 2**20:.0f} MB"
