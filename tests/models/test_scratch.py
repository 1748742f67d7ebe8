"""models/scratch.py: views without a reference count, and ``keep`` holding their array.

numba frees an array after its last use, and a ``noref`` view is not a use: without
``keep`` the memory goes back to the allocator while the view still writes there (an
allocation made meanwhile gets it). Every kernel with such views calls ``keep`` after the
loop that uses them."""

from __future__ import annotations

import numpy as np
from numba import njit

from pfscreen.models.scratch import keep, noref


@njit(cache=False)
def _write_through_view(n):
    own = np.zeros(64)
    v = noref(own)
    bad = 0
    for k in range(n):
        for j in range(64):
            v[j] = k + j
        a = np.full(64, -1.0)          # would be handed own's memory were it freed
        b = np.full(64, -2.0)
        for j in range(64):
            if v[j] != k + j:
                bad += 1
        bad += int(a[0] + 1.0) + int(b[0] + 2.0)
    keep(own)
    return bad, v[63]          # (not own[63]: a use of own would keep it alive by itself)


@njit(cache=False)
def _tuple_and_dtypes():
    f, i, u = np.arange(6.0).reshape(2, 3), np.arange(4), np.zeros(3, np.uint8)
    fv, iv, uv = noref(f), noref(i), noref(u)
    uv[1] = 7
    fv[0, 0] = -1.0
    s = fv[1, 2] + iv[3]
    keep((f, i, u))
    return s, u[1], f[0, 0]


def test_view_stays_valid_until_keep():
    bad, last = _write_through_view(50)
    assert bad == 0
    assert last == 49 + 63


def test_views_of_any_dtype_share_memory():
    assert _tuple_and_dtypes() == (8.0, 7, -1.0)
