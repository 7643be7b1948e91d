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
cold, one bake after another in a new process, ``bench/heap.py``): 4,594 page faults a bake
and a median of 29–36 ms; after :func:`settle`, 1 fault and 14–19 ms; after a Cycles bake in
the same process (which frees large blocks) no fault and 12.7 ms.

:func:`settle` frees one block just under 16 MiB, which raises the thresholds as a large
free in the process would (glibc's own rule, nothing set by hand): up to 32 MiB of freed
memory then stays in the process for the next bake, and blocks under 16 MiB come from the
heap. A block of 32 MiB did as well for the 100k bake, but its larger blocks from the heap
raised a 4096² float bake's peak from 568 to 677 MiB (16 MiB: 574); the 1M-vertex grid's
arrays (24–32 MB) stay mapped either way. Other allocators (macOS, Windows, a preloaded
one) are not affected; it costs microseconds (the block is never written, so no page of
it is touched).
"""

from __future__ import annotations

import numpy as np

# Two pages under 16 MiB: a freed mapped block raises the thresholds to its size (the
# request, its header and page rounding), up to glibc's DEFAULT_MMAP_THRESHOLD_MAX (32 MiB).
SETTLE_BYTES = (16 << 20) - (8 << 10)
# What the process may keep of the memory a bake freed: the trim threshold.
RETAINED_BYTES = 2 * SETTLE_BYTES


def settle() -> None:
    """Allocate and free one block of :data:`SETTLE_BYTES` (see the module's docstring)."""
    np.empty(SETTLE_BYTES, np.uint8)
