"""A monotonic clock inside compiled code, so the compiled loop times its controller per step.

numba has no ``time.perf_counter``; a ctypes pointer to ``clock_gettime`` would work but makes
every kernel that uses it uncacheable (an address baked into the code). This intrinsic calls the
C library's ``clock_gettime(CLOCK_MONOTONIC)`` by name instead, which the cache keeps. It reads
the same clock as ``time.monotonic`` (Linux; elsewhere :data:`AVAILABLE` is false and the loop
logs NaN times).
"""

from __future__ import annotations

import sys

import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["AVAILABLE", "monotonic"]

AVAILABLE = sys.platform.startswith("linux")
_CLOCK_MONOTONIC = 1  # Linux's value


@intrinsic
def _monotonic_ns(typingctx):
    sig = types.int64()

    def codegen(context, builder, signature, args):
        i32, i64 = ir.IntType(32), ir.IntType(64)
        timespec = ir.LiteralStructType([i64, i64])  # struct timespec on 64-bit Linux
        fnty = ir.FunctionType(i32, [i32, timespec.as_pointer()])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "clock_gettime")
        ts = cgutils.alloca_once(builder, timespec)
        builder.call(fn, [ir.Constant(i32, _CLOCK_MONOTONIC), ts])
        zero = ir.Constant(i32, 0)
        sec = builder.load(builder.gep(ts, [zero, zero]))
        nsec = builder.load(builder.gep(ts, [zero, ir.Constant(i32, 1)]))
        return builder.add(builder.mul(sec, ir.Constant(i64, 1_000_000_000)), nsec)

    return sig, codegen


if AVAILABLE:

    @numba.njit(cache=True)
    def monotonic() -> float:
        """Seconds on the monotonic clock (the same as ``time.monotonic``)."""
        return _monotonic_ns() * 1e-9

else:  # pragma: no cover - not Linux

    @numba.njit(cache=True)
    def monotonic() -> float:
        return float("nan")
