"""renderer.lanes.opaque: a vector passes through unchanged, whole or in register-sized
pieces, for every vector the depth buffer's narrow pair stores."""

import numpy as np
import pytest
from crossrender.renderer.fast import lanes
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic


def _through_opaque(lanes_count, dtype):
    element = ir.DoubleType() if dtype == np.float64 else ir.IntType(32)

    @intrinsic
    def copy_through(typingctx, source, target):
        def codegen(context, builder, sig, args):
            pointers = []
            for value, array_type in zip(args, sig.args):
                array = context.make_array(array_type)(context, builder, value)
                pointers.append(builder.bitcast(array.data, ir.VectorType(element, lanes_count).as_pointer()))
            # align 4: a numpy array's data is not aligned to a whole vector
            builder.store(lanes.opaque(builder, builder.load(pointers[0], align=4)), pointers[1], align=4)
            return context.get_dummy_value()

        return types.none(source, target), codegen

    @njit(cache=False)
    def run(source, target):
        copy_through(source, target)

    return run


@pytest.mark.parametrize("register_bits", [256, 128])
@pytest.mark.parametrize("lanes_count, dtype", [(2, np.float64), (4, np.float64), (8, np.float64), (16, np.float64),
                                                (2, np.int32), (4, np.int32), (8, np.int32)])
def test_opaque_passes_every_lane_through_unchanged(monkeypatch, register_bits, lanes_count, dtype):
    monkeypatch.setattr(lanes, "_REGISTER_BITS", register_bits)
    rng = np.random.default_rng(lanes_count)
    source = (rng.normal(size=lanes_count) if dtype == np.float64
              else rng.integers(-2**31, 2**31 - 1, lanes_count)).astype(dtype)
    source[0] = np.nan if dtype == np.float64 else source[0]  # a NaN's bits too
    target = np.zeros(lanes_count, dtype=dtype)
    _through_opaque(lanes_count, dtype)(source, target)
    assert np.array_equal(source.view(np.uint8), target.view(np.uint8))


def test_off_x86_the_value_is_left_as_it_is(monkeypatch):
    monkeypatch.setattr(lanes, "_X86", False)
    source = np.arange(8.0)
    target = np.zeros(8)
    run = _through_opaque(8, np.float64)
    run(source, target)
    assert np.array_equal(source, target)
    assert "APP" not in "\n".join(run.inspect_asm().values())  # no inline assembly was emitted
