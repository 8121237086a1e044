"""Threads that share the chunks of a batch, and the atomic operations they use.

The batched kernel (:mod:`.integration`) publishes a batch in an int64 *control block*; the
calling thread and the helper threads of a :class:`HelperThreads` pool take its chunks by
compare-and-swap on one control word.  The intrinsics here are the atomic int64 operations
(sequentially consistent, LLVM's ``atomicrmw``/``cmpxchg``/atomic load and store) and the two
reinterpretations a control block needs (the bits of a float, an address as a pointer).
See docs/performance.md.
"""
import os
import threading

import numpy as np
from llvmlite import ir
from numba.core import cgutils, types

from .codegen import intrinsic

#: Idle reads of the control word (each followed by a sched_yield, ~0.2 us on an idle core)
#: after which a helper goes to sleep: about a millisecond.
HELPER_SPINS = 5000


def _on_element(counters, signature, emit):
    """Type an intrinsic on the element ``counters[index]`` of an int64 array (None if not one).

    ``signature`` is the intrinsic's; ``emit(builder, pointer, operands)`` writes the operation
    on the element's pointer, ``operands`` the intrinsic's further arguments as int64, and
    returns its value (ignored when the intrinsic returns none).  Return (signature, codegen).
    """
    if not (isinstance(counters, types.Array) and counters.dtype == types.int64):
        return None

    def codegen(context, builder, signature, args):
        array_type, index_type = signature.args[:2]
        array = context.make_array(array_type)(context, builder, args[0])
        position = context.cast(builder, args[1], index_type, types.intp)
        pointer = cgutils.get_item_pointer(context, builder, array_type, array, [position])
        operands = [context.cast(builder, value, kind, types.int64)
                    for value, kind in zip(args[2:], signature.args[2:])]
        value = emit(builder, pointer, operands)
        return context.get_dummy_value() if signature.return_type == types.none else value
    return signature, codegen


def _by_one(operation):
    """Return the ``emit`` of LLVM's ``atomicrmw operation`` by 1 (the value before)."""
    def emit(builder, pointer, operands):
        return builder.atomic_rmw(operation, pointer, ir.Constant(ir.IntType(64), 1), 'seq_cst')
    return emit


@intrinsic
def atomic_increment(typingctx, counters, index):
    """Atomically add 1 to int64 ``counters[index]``; return the value before."""
    return _on_element(counters, types.int64(counters, index), _by_one('add'))


@intrinsic
def atomic_decrement(typingctx, counters, index):
    """Atomically subtract 1 from int64 ``counters[index]``; return the value before."""
    return _on_element(counters, types.int64(counters, index), _by_one('sub'))


@intrinsic
def atomic_read(typingctx, counters, index):
    """Atomically read int64 ``counters[index]``."""
    return _on_element(counters, types.int64(counters, index),
                       lambda builder, pointer, _: builder.load_atomic(pointer, 'seq_cst', 8))


@intrinsic
def atomic_write(typingctx, counters, index, value):
    """Atomically store int64 ``value`` in ``counters[index]`` (after every earlier store)."""
    return _on_element(counters, types.none(counters, index, value),
                       lambda builder, pointer, operands:
                       builder.store_atomic(operands[0], pointer, 'seq_cst', 8))


@intrinsic
def atomic_swap_if(typingctx, counters, index, expected, value):
    """Atomically set ``counters[index]`` to ``value`` if it is ``expected``; return success."""
    def emit(builder, pointer, operands):
        pair = builder.cmpxchg(pointer, *operands, 'seq_cst', 'seq_cst')
        return builder.extract_value(pair, 1)
    return _on_element(counters, types.boolean(counters, index, types.int64, types.int64), emit)


@intrinsic
def float_bits(typingctx, value):
    """Reinterpret the 64 bits of a float64 as an int64 (no conversion)."""
    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))
    return types.int64(types.float64), codegen


@intrinsic
def float_pointer(typingctx, address):
    """Return the int64 data address ``address`` as a float64 pointer (for numba.carray)."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], ir.PointerType(ir.DoubleType()))
    return types.CPointer(types.float64)(types.int64), codegen


class HelperThreads:
    """Persistent daemon threads that join the calling thread on the chunks of a batch.

    Work sharing without a barrier: the caller publishes a batch in the control block and takes
    chunks itself, the helpers take the others, and the caller returns as soon as every chunk
    is done.  A helper that is late (its core busy with another process) finds no chunk left
    and costs nothing, where a fork-join pool (numba's prange) would make the caller wait for
    it.  A helper spins for the next batch for about a millisecond
    (:func:`~.integration._serve_batches`) before it sleeps, so consecutive batches of an
    optimiser need no wake-up.  One caller at a time uses the helpers (``lock``); a concurrent
    caller computes its batch alone.
    """

    def __init__(self, control_size, awake, failed, serve):
        """Make an idle pool; ``serve(control, spins)`` is a helper's compiled loop."""
        self.lock = threading.Lock()
        self.control = np.zeros(control_size, dtype=np.int64)
        self._awake, self._failed, self._serve_batches = awake, failed, serve
        self._wakes = []
        os.register_at_fork(after_in_child=self._forget_in_child)

    def _forget_in_child(self):
        """Start afresh after fork(): the child has none of the parent's helper threads."""
        self.lock = threading.Lock()
        self.control[:] = 0
        self._wakes = []

    def wake(self, helpers):
        """Have ``helpers`` threads serve the batches (started on first use, woken if asleep)."""
        while len(self._wakes) < helpers:
            wake = threading.Event()
            threading.Thread(target=self._serve, args=(wake,), daemon=True,
                             name=f'reentry-kernel-{len(self._wakes) + 1}').start()
            self._wakes.append(wake)
        if self.control[self._awake] < helpers:
            for wake in self._wakes[:helpers]:
                wake.set()

    def _serve(self, wake):
        while True:
            wake.wait()
            wake.clear()
            try:
                self._serve_batches(self.control, HELPER_SPINS)
            except BaseException:  # noqa: B902 -- flag it; a helper fails holding no chunk
                self.control[self._failed] = 1


@intrinsic
def yield_processor(typingctx):
    """Call the C library's ``sched_yield()``: let another runnable thread have this core."""
    def codegen(context, builder, signature, args):
        function = cgutils.get_or_insert_function(builder.module,
                                                  ir.FunctionType(ir.IntType(32), []),
                                                  'sched_yield')
        builder.call(function, [])
        return context.get_dummy_value()
    return types.none(), codegen
