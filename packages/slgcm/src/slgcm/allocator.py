"""Keep freed memory in the process heap (glibc), so that each training step's large arrays are not faulted in afresh.

glibc's ``malloc`` serves requests above its mmap threshold with fresh ``mmap`` pages and gives the heap's top
back to the kernel beyond its trim threshold. A training step at batch 256 allocates and frees a few dozen
(25,600 × 256) float32 arrays of 26 MB, so every step page-faulted and zero-filled them again: about 12 % of the
CPU time was system time, 5 % with this setting (bench/slgcm_train_speed.py). Raising both thresholds keeps the pages mapped and
reused, like the caching allocators of jemalloc or tcmalloc, without preloading another library. The peak resident
memory is unchanged; it is simply not returned to the system before the process ends.
"""

from __future__ import annotations

import ctypes
import ctypes.util

__all__ = ["retain_freed_memory"]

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
