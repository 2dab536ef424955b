"""The daemon keeps the C heap's pages from one control cycle to the next (carbot/daemon/heap.py)."""

import ctypes
import subprocess
import sys

import pytest

# A cycle's worth of big temporaries, made and dropped again and again; the minor page faults
# of the loop are printed (the first rounds warm up).
LOOP = """
import resource, sys
import numpy as np
if sys.argv[1] == "keep":
    from carbot.daemon.heap import keep_heap
    assert keep_heap()
def cycle():
    rays = np.arange(40_000) - np.repeat(np.arange(400), 100)
    return (rays * 0.5 + 1.0).sum()
for _ in range(5):
    cycle()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(200):
    cycle()
print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before)
"""


def _faults(heap: str) -> int:
    done = subprocess.run([sys.executable, "-c", LOOP, heap], capture_output=True, text=True, check=True)
    return int(done.stdout)


@pytest.mark.skipif(not sys.platform.startswith("linux") or not hasattr(ctypes.CDLL(None), "mallopt"),
                    reason="glibc's malloc (mallopt)")
def test_with_the_heap_kept_big_arrays_made_again_fault_no_pages_in():
    default, kept = _faults("default"), _faults("keep")
    assert default >= 200  # glibc's own thresholds: pages given back and faulted in again each round
    assert kept < 20
