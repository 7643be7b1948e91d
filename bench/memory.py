"""Peak memory of one call above the baseline (Linux: VmHWM after resetting it).
"""

from __future__ import annotations

import contextlib
import gc
import sys
from collections.abc import Callable
from pathlib import Path


def proc_status_kib(key: str) -> int | None:
    """A field of /proc/self/status in KiB (VmRSS: resident now; VmHWM: its peak); None off Linux."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/self/status").read_text().splitlines():
            name, _, value = line.partition(":")
            if name == key:
                return int(value.split()[0])
    return None


def max_rss_kib() -> int:
    import resource  # Unix only: imported where it is needed

    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak // 1024 if sys.platform == "darwin" else peak  # bytes on macOS, KiB on Linux


def peak_memory_mib(run: Callable[[], object]) -> tuple[float, str]:
    """By how much ``run`` raised the resident memory at its peak (MiB), and how that was measured.

    Writing 5 to /proc/self/clear_refs resets VmHWM, the peak, to the current RSS (Linux), so
    VmHWM afterwards is the run's own peak. Without it ru_maxrss is the process's peak so far,
    which an earlier step may have set: an upper bound then.
    """
    gc.collect()
    baseline = proc_status_kib("VmRSS")
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        if baseline is None:
            baseline = max_rss_kib()
        run()
        return (max_rss_kib() - baseline) / 1024, "ru_maxrss after - RSS before (clear_refs not writable): an upper bound"
    run()
    return (proc_status_kib("VmHWM") - baseline) / 1024, "VmHWM after clear_refs=5 - VmRSS before"
