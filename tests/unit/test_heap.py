"""shading.heap.settle: after it, a bake's few-MiB temporaries come from memory the process
keeps, so the same work again faults in no page (glibc; measured in a fresh interpreter,
whose heap no earlier test has grown)."""

import platform
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Eight 3.2 MB temporaries, written (as a pass writes its output), then freed: a bake's shape.
PROBE = """
import resource, sys
import numpy as np
sys.path.insert(0, {root!r})
from addon.shading import heap

def work():
    arrays = [np.empty(400_000) for _ in range(8)]
    for a in arrays:
        a.fill(1.0)

def faults():
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    work()
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before

work()
unsettled = [faults() for _ in range(3)]
heap.settle()
work()  # the heap grows once to hold them
settled = [faults() for _ in range(3)]
print(min(unsettled), max(settled))
"""


@pytest.mark.skipif(platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="glibc's malloc")
def test_settled_heap_faults_in_no_page_for_the_same_work_again():
    done = subprocess.run([sys.executable, "-c", PROBE.format(root=str(ROOT))], capture_output=True, text=True,
                          check=True)
    unsettled, settled = map(int, done.stdout.split())
    assert unsettled > 4000  # 25.6 MB of fresh 4 KiB pages each time: the cost settle removes
    assert settled < 50
