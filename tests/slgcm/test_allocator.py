"""The allocator setting keeps freed large arrays mapped: counted in page faults, in a fresh process each."""

import json
import subprocess
import sys

import pytest

CHILD = r"""
import json, resource, sys, torch
from slgcm.allocator import retain_freed_memory
applied = retain_freed_memory() if sys.argv[1] == "on" else None
def cycle():
    # eight 26 MB arrays alive at once (a batch-256 training step holds about ten), then all freed
    xs = [torch.empty(25_600, 256).fill_(1.0) for _ in range(8)]
    del xs
cycle()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(40):
    cycle()
print(json.dumps({"applied": applied, "faults": resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before}))
"""


def _faults(mode):
    out = subprocess.run([sys.executable, "-c", CHILD, mode], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


TOUCHED = 40 * 8 * 6_400  # pages written by the 40 measured cycles


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_retained_memory_is_not_faulted_in_again():
    on = _faults("on")
    assert on["applied"] is True
    # measured: 6,400-44,800 faults with the setting; 108,000-2,047,000 without it (glibc's own heuristics vary
    # from run to run, so the default is only reported, never required)
    assert on["faults"] < TOUCHED / 25, (on, _faults("off"))
