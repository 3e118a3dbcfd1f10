"""The process heap kept for reuse during a run of many points (:func:`keep_heap`).

A chunk's numpy temporaries are megabytes each. glibc's malloc serves such blocks by ``mmap``
and returns them to the system on ``free`` (its threshold adapts only upwards and only after
a free), so each pass over a chunk could pay the kernel to map, zero-fill and unmap its pages
again: measured, a third of the time of G_min's dozens of passes over (N, 32) arrays, and
5–15 % of a whole map. Raising the mmap and trim thresholds keeps freed blocks in the heap for
the next chunk. The process's peak memory is what it was; only its return to the system waits
for the process's end. Elsewhere than glibc (macOS, musl) this does nothing.
"""

from __future__ import annotations

_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_THRESHOLD = -1, -2, -3
#: blocks up to this size come from the heap (glibc's largest allowed threshold on 64 bits)
MMAP_THRESHOLD = 32 << 20
#: freed memory at the heap's top is kept up to this much
TRIM_THRESHOLD = 256 << 20
_done: list[bool] = []


def keep_heap() -> bool:
    """Set malloc's thresholds once per process (True when they were set, now or before)."""
    if _done:
        return _done[0]
    import ctypes  # here: only a run of many points pays for the import
    import ctypes.util

    ok = False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None)
        mallopt = getattr(libc, "mallopt", None)
        if mallopt is not None:
            mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
            ok = bool(mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD)) \
                and bool(mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD)) \
                and bool(mallopt(_M_TOP_PAD, 16 << 20))
    except OSError:
        ok = False
    _done.append(ok)
    return ok
