"""Process settings for CPU training: subnormal floats flushed to zero, freed memory kept in the heap.

``tune_process()`` applies both; ``slgcm-train`` calls it before any tensor work, and
``bench/slgcm_train_speed.py`` before every case.

Subnormals. Place-cell codes hold entries of about 1e-35 for distant cells; multiplied by gradients of 1e-5 they
give float32 subnormals (below 1.2e-38), which x86 processes through microcode assists: the weight gradient of the
initial-state maps took 0.5 ms instead of 0.01 ms at batch 10, and RMSProp updates on subnormal state were 30 times
slower. Flushing them to zero (FTZ/DAZ, ``torch.set_flush_denormal``) changes only values below 1.2e-38; TensorFlow
does the same in its CPU kernels by default (``port::ScopedFlushDenormal``), so DeepMind's models trained this way.
The setting is per thread and inherited by threads created later, so it must come before torch starts its pool.

Memory. glibc's ``malloc`` serves requests above its mmap threshold with fresh ``mmap`` pages and gives the heap's top
back to the kernel beyond its trim threshold. A training step at batch 256 allocates and frees a few dozen
(25,600 × 256) float32 arrays of 26 MB, so every step page-faulted and zero-filled them again: about 12 % of the
CPU time was system time, 5 % with this setting (bench/slgcm_train_speed.py). Raising both thresholds keeps the pages mapped and
reused, like the caching allocators of jemalloc or tcmalloc, without preloading another library. The peak resident
memory is unchanged; it is simply not returned to the system before the process ends.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["retain_freed_memory", "flush_subnormals", "tune_process"]

_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
#: glibc's largest allowed mmap threshold on 64-bit systems (``DEFAULT_MMAP_THRESHOLD_MAX``, 32 MiB)
MMAP_THRESHOLD_MAX = 32 * 1024 * 1024
_applied = False


def retain_freed_memory() -> bool:
    """Raise glibc's mmap threshold to 32 MiB and its trim threshold to 2 GiB for this process.

    Returns
    -------
    bool
        ``True`` when both settings took effect (or already had), ``False`` without glibc (macOS, musl, Windows),
        where nothing is changed.
    """
    global _applied
    if _applied:
        return True
    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    _applied = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_MAX)) and bool(mallopt(_M_TRIM_THRESHOLD, 2**31 - 1))
    return _applied


def flush_subnormals(enabled: bool = True) -> bool:
    """Treat float32/float64 subnormals as zero (``enabled``) or as IEEE numbers again, in this thread and the
    threads it starts later (x86 FTZ/DAZ).

    Returns
    -------
    bool
        ``False`` where the CPU has no such mode (nothing is changed).
    """
    import torch

    return bool(torch.set_flush_denormal(bool(enabled)))


def tune_process(*, flush_denormal: bool = True) -> dict[str, bool]:
    """Apply :func:`retain_freed_memory` and :func:`flush_subnormals` (``flush_denormal=False`` turns flushing off).

    Returns
    -------
    dict
        ``{"retain_freed_memory": bool, "flush_denormal": bool}``: whether each setting is now in effect.
    """
    flushed = flush_subnormals(flush_denormal) and bool(flush_denormal)
    return {"retain_freed_memory": retain_freed_memory(), "flush_denormal": flushed}
