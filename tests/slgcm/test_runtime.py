"""Process settings of slgcm.training.runtime, each checked in a fresh process: page faults counted, subnormals flushed."""

import json
import subprocess
import sys

import pytest

CHILD = r"""
import json, resource, sys, torch
from slgcm.training.runtime import tune_process
applied = tune_process() if sys.argv[1] == "on" else None
def cycle():
    # eight 26 MB arrays alive at once (a batch-256 training step holds about ten), then all freed
    xs = [torch.empty(25_600, 256).fill_(1.0) for _ in range(8)]
    del xs
faults = None
if sys.argv[2] == "faults":  # 8 GB written: only where the faults are counted
    cycle()
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(40):
        cycle()
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
torch.set_num_threads(2)
# 1e-40 is a float32 subnormal; 4 million elements are split over torch's worker threads too
tiny = torch.full((4_000_000,), 1e-20) * torch.full((4_000_000,), 1e-20)
print(json.dumps({"applied": applied, "faults": faults, "tiny_max": float(tiny.max()), "tiny_min": float(tiny.min())}))
"""


def _child(mode, faults=False):
    out = subprocess.run([sys.executable, "-c", CHILD, mode, "faults" if faults else "-"], capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


TOUCHED = 40 * 8 * 6_400  # pages written by the 40 measured cycles


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc mallopt")
def test_retained_memory_is_not_faulted_in_again():
    on = _child("on", faults=True)
    assert on["applied"]["retain_freed_memory"] is True
    # measured: 6,400-44,800 faults with the setting; 108,000-2,047,000 without it (glibc's own heuristics vary
    # from run to run, so the default is only reported, never required)
    assert on["faults"] < TOUCHED / 25, (on, _child("off", faults=True))


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="x86 FTZ/DAZ")
def test_subnormals_are_flushed_only_when_asked():
    on, off = _child("on"), _child("off")
    if not on["applied"]["flush_denormal"]:
        pytest.skip("this CPU has no flush-to-zero mode")
    assert on["tiny_max"] == 0.0  # in every thread, not only the main one
    assert off["tiny_min"] == pytest.approx(1e-40, rel=0.01)
