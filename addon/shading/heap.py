"""Keeping a bake's temporaries in memory the process already has.

glibc's ``malloc`` serves a block above its mmap threshold (128 KiB at first) with a fresh
mapping and unmaps it when freed; memory freed at the top of its heap beyond the trim
threshold (twice the mmap threshold) goes back to the system. Both thresholds rise by
themselves when a mapped block up to 32 MiB is freed, to that block's size. A bake's
temporaries are a few MiB each: until something in the process has freed a larger
block, every bake gets them from fresh pages, which the kernel faults in one 4 KiB page at
a time on their first write, and gives them back at its end for the next bake to fault in
again.

Measured (bpy 5.0.1, numpy 1.26.4, glibc 2.36, the bench's 100k-vertex grid, Gouraud
cold, one bake after another in a new process): 4,594 page faults a bake and a median of
30.9–36.4 ms; after a Cycles bake in the same process (which frees large blocks) no fault
and 12.7 ms; after :func:`settle`, no fault and 13.6 ms. ``bench/heap.py`` measures it.

:func:`settle` frees one block just under 32 MiB, which raises the thresholds as the
process's next large free would anyway (glibc's own rule, nothing set by hand): at most
64 MiB of freed memory then stays in the process for the next bake. Other allocators
(macOS, Windows, a preloaded one) are not affected by it; it costs microseconds (the
block is never written, so no page of it is touched).
"""

from __future__ import annotations

import numpy as np

# glibc's DEFAULT_MMAP_THRESHOLD_MAX on 64-bit systems is 32 MiB, and a freed mapped block
# raises the thresholds only when its size (the request, its header and page rounding) is
# at most that: two pages under it leaves room for both.
SETTLE_BYTES = (32 << 20) - (8 << 10)


def settle() -> None:
    """Allocate and free one block of :data:`SETTLE_BYTES` (see the module's docstring)."""
    np.empty(SETTLE_BYTES, np.uint8)
