"""The numba kernel of :mod:`logging_io.scatter` (imported on first use: importing numba costs
about 0.3 s, which commands that never decode a chunk should not pay)."""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

__all__ = ["scatter"]


def _unaligned_load(bits: int):
    """A numba intrinsic ``f(buf, p)``: the little-endian ``uint{bits}`` at byte ``p`` of a uint8
    array, as one unaligned load (byte-wise shifts and ors are not folded into one by LLVM here)."""

    @intrinsic
    def load(typingctx, buf, pos):
        rtype = getattr(types, f"uint{bits}")

        def codegen(context, builder, sig, args):
            ary = context.make_array(sig.args[0])(context, builder, args[0])
            ptr = builder.gep(ary.data, [args[1]])
            return builder.load(builder.bitcast(ptr, ir.IntType(bits).as_pointer()), align=1)

        return rtype(buf, pos), codegen

    return load


_u64 = _unaligned_load(64)
_u32 = _unaligned_load(32)
_u16 = _unaligned_load(16)


@njit(cache=True, nogil=True, boundscheck=False)
def scatter(buf, offsets, rec_size, length_field, channel_id, cdr, lo, hi, t0, at_sec, at_nsec,
            offs8, offs4, offs1, t_out, lt_out, st_out, out8, out4, out1, i0):  # pragma: no cover - compiled
    """See :func:`logging_io.scatter.scatter_records` (``hi`` inclusive here, ``len(buf) >= rec_size``)."""
    n = offsets.shape[0]
    end = np.uint64(buf.shape[0] - rec_size)  # last byte a record may start at
    k = i0
    nxt = np.uint64(0)  # the next record may start here (file order, no overlap)
    for j in range(n):
        q = offsets[j]
        if q > end:
            return 2, j
        if j > 0 and q < nxt:
            return 1, j
        nxt = q + np.uint64(rec_size)
        p = np.int64(q)
        if (buf[p] != 5 or _u64(buf, p + 1) != length_field
                or _u16(buf, p + 9) != channel_id
                or _u32(buf, p + 31) != cdr):
            return 3, j
        lt = _u64(buf, p + 15)
        if lt < lo or lt > hi:  # kept: lo <= log_time <= hi
            continue
        lti = np.int64(lt)
        lt_out[k] = lti
        t_out[k] = np.float64(lti - t0) * 1e-9  # t = (log_time - t0) [s]
        sec = np.int64(np.int32(_u32(buf, p + at_sec)))
        st_out[k] = sec * 1_000_000_000 + np.int64(_u32(buf, p + at_nsec))  # stamp = sec * 1e9 + nanosec
        for c in range(offs8.shape[0]):
            out8[c, k] = _u64(buf, p + offs8[c])
        for c in range(offs4.shape[0]):
            out4[c, k] = _u32(buf, p + offs4[c])
        for c in range(offs1.shape[0]):
            out1[c, k] = buf[p + offs1[c]]
        k += 1
    return 0, k - i0
