"""Work arrays without reference counting, for the compiled kernels.

A numba array carries a reference count: passing one to a compiled helper, or slicing
it, costs a pair of atomic operations each time. A family kernel that hands its work
arrays to helpers once per device paid more for that than for its arithmetic (GENROU's
residual: 99 ns a device, 38 ns with these views). So a kernel allocates its work
arrays as usual, works on ``noref`` views of them, and calls ``keep`` on each array
after the last use of its views (numba frees an array after its last use; the views do
not count as uses). The engine's own buffers are such views too (``engine/kernels.py``).
"""

from __future__ import annotations

from numba import carray, njit, types
from numba.extending import intrinsic


def _address_as(ty):
    """An intrinsic that turns an address (int) into a pointer to ``ty``."""
    @intrinsic
    def ptr(typingctx, addr):
        sig = types.CPointer(ty)(types.intp)

        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(ty)))
        return sig, codegen
    return ptr


f8ptr = _address_as(types.float64)
i8ptr = _address_as(types.int64)


@intrinsic
def _data(typingctx, arr):
    """The data pointer of an array, typed by its dtype."""
    sig = types.CPointer(arr.dtype)(arr)

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data
    return sig, codegen


@njit(cache=True, inline="always")
def noref(a):
    """A view of the C-contiguous array ``a`` without a reference count: ``a`` must stay
    alive while it is used (``keep``; an argument of the calling function is)."""
    return carray(_data(a), a.shape)


@intrinsic
def keep(typingctx, arrays):
    """A use of an array (or a tuple of arrays) that compiles to nothing: called after the
    last use of their ``noref`` views, it keeps them alive until then. (An intrinsic, not
    a compiled function: every family calls it, and a shared compiled function would tie
    all of them into one group for ``engine/precompile.py``.)"""
    sig = types.none(arrays)

    def codegen(context, builder, signature, args):
        return context.get_dummy_value()
    return sig, codegen
