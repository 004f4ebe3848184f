"""The farthest key stored in a whole chunk of a row (banded_depth_buffer.HIZ_COLUMNS pixels), on
vectors: the bound the depth buffer's chunk test compares a span's keys with, where it
has to be computed again from the pixels.

`banded_depth_buffer._farthest_key` takes it in four scalar chains: LLVM does not reorder a
floating-point max, even with fastmath flags, so the loop stayed scalar (`vmaxsd`).
Here the chunk's lanes are loaded whole and reduced as a tree of `v > m ? v : m`, the
scalar loop's own comparison. The order does not change the result: the buffer never
holds a NaN (a key is written only where `key < stored`, and the buffer starts at
inf), and without one the largest value of a set is the same in any order, but for
which of +0 and -0 it is, which compare equal in every test the bound takes part in.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from .lanes import lanes_at

REGISTER_LANES = 4  # doubles in an AVX2 register


def farthest_in_chunk(columns: int):
    """The intrinsic for chunks of `columns` pixels (a multiple of REGISTER_LANES)."""
    registers = columns // REGISTER_LANES

    @intrinsic
    def farthest_key_of_chunk(typingctx, depth, j, a):
        """max(depth[j, a:a + columns]); needs a + columns <= the buffer's width."""

        def codegen(context, builder, sig, args):
            depth_value, j, a = args
            array = context.make_array(sig.args[0])(context, builder, depth_value)
            first = lanes_at(context, builder, array, j, a, ir.DoubleType(), REGISTER_LANES)
            values = [builder.load(builder.gep(first, [ir.Constant(ir.IntType(64), k)]), align=8)
                      for k in range(registers)]

            def larger(v, m):
                return builder.select(builder.fcmp_ordered(">", v, m), v, m)

            while len(values) > 1:
                values = [larger(values[k + 1], values[k]) if k + 1 < len(values) else values[k]
                          for k in range(0, len(values), 2)]
            m = values[0]
            scalars = [builder.extract_element(m, ir.Constant(ir.IntType(32), k)) for k in range(REGISTER_LANES)]
            while len(scalars) > 1:
                scalars = [larger(scalars[k + 1], scalars[k]) for k in range(0, len(scalars), 2)]
            return scalars[0]

        return types.float64(depth, j, a), codegen

    return farthest_key_of_chunk
