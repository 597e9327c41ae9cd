"""Compiled inner loops of the planners (numba): line of sight, A*, Lazy Theta*.

Everything works on a flat, padded occupancy array: the grid gets a border of blocked
cells, so neighbour lookups need no bounds checks. Cells are flat indices into it;
``strides`` converts between flat indices and coordinates. Compiled functions are cached
on disk by numba (``cache=True``).

Their first compile is what a fresh machine waits for, so they stay with scalar loops where
numba's array features compile slowly: ``np.sort`` of the heuristic's differences and the
heap's slice copies took 2.5 and 3.7 s of it, and a literal heap size compiled a heap function
twice. Written out by hand, a first plan (random_columns, AMD EPYC) compiles in 4.5-4.9 s instead
of 12.0-12.6 s, and every world's paths (Lazy Theta* and A*, both neighbourhoods, with and
without clearance) are the same cells.

Line of sight is the exact supercover of the segment between two cell centres: the
next boundary crossing on axis ``i`` is at ``t = num_i / (2 size_i)`` and crossings are
compared as ``num_i * size_j`` vs ``num_j * size_i`` in integers, so ties (passing through
a corner or an edge) are exact and the answer is the same from either end.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

INF = np.inf


@njit(cache=True)
def coords(flat, strides, dim, out):
    r = flat
    for i in range(dim):
        out[i] = r // strides[i]
        r -= out[i] * strides[i]


@njit(cache=True)
def _clear_segment(a, b, centres, radius2):
    """Whether segment a-b (coordinate arrays) keeps squared distance >= radius2 from all centres."""
    dim = a.shape[0]
    ab2 = 0.0
    for i in range(dim):
        ab2 += (b[i] - a[i]) ** 2
    for k in range(centres.shape[0]):
        t = 0.0
        if ab2 > 0.0:
            for i in range(dim):
                t += (centres[k, i] - a[i]) * (b[i] - a[i])
            t = min(max(t / ab2, 0.0), 1.0)
        d2 = 0.0
        for i in range(dim):
            d2 += (a[i] + t * (b[i] - a[i]) - centres[k, i]) ** 2
        if d2 < radius2:
            return False
    return True


@njit(cache=True)
def line_of_sight(blocked, strides, dim, a, b):
    """Supercover line of sight between flat cells ``a`` and ``b`` of the padded grid."""
    ca = np.empty(dim, np.int64)
    cb = np.empty(dim, np.int64)
    coords(a, strides, dim, ca)
    coords(b, strides, dim, cb)
    step = np.zeros(dim, np.int64)
    size = np.zeros(dim, np.int64)
    num = np.zeros(dim, np.int64)
    for i in range(dim):
        d = cb[i] - ca[i]
        size[i] = abs(d)
        step[i] = 1 if d > 0 else (-1 if d < 0 else 0)
        num[i] = 1
    cell = a
    if blocked[cell]:
        return False
    ties = np.empty(dim, np.int64)
    while cell != b:
        best = -1
        nt = 0
        for i in range(dim):
            if size[i] == 0 or num[i] > 2 * size[i]:
                continue
            if best < 0 or num[i] * size[best] < num[best] * size[i]:
                best = i
                ties[0] = i
                nt = 1
            elif num[i] * size[best] == num[best] * size[i]:
                ties[nt] = i
                nt += 1
        if nt > 1:  # through an edge or a corner: every cell sharing it is touched
            for mask in range(1, (1 << nt) - 1):
                c = cell
                for j in range(nt):
                    if mask & (1 << j):
                        c += step[ties[j]] * strides[ties[j]]
                if blocked[c]:
                    return False
        for j in range(nt):
            i = ties[j]
            cell += step[i] * strides[i]
            num[i] += 2
        if blocked[cell]:
            return False
    return True


@njit(cache=True)
def _heap_push(keys, vals, g_at_push, n, key, val, gval):
    if n == keys.shape[0]:
        new_keys = np.empty(2 * n, np.float64)
        new_vals = np.empty(2 * n, np.int64)
        new_g = np.empty(2 * n, np.float64)
        for j in range(n):  # element by element (see above)
            new_keys[j] = keys[j]
            new_vals[j] = vals[j]
            new_g[j] = g_at_push[j]
        keys, vals, g_at_push = new_keys, new_vals, new_g
    i = n
    keys[i] = key
    vals[i] = val
    g_at_push[i] = gval
    while i > 0:
        p = (i - 1) // 2
        # ties broken towards larger g (deeper nodes first), as usual for A*
        if keys[p] > keys[i] or (keys[p] == keys[i] and g_at_push[p] < g_at_push[i]):
            keys[p], keys[i] = keys[i], keys[p]
            vals[p], vals[i] = vals[i], vals[p]
            g_at_push[p], g_at_push[i] = g_at_push[i], g_at_push[p]
            i = p
        else:
            break
    return keys, vals, g_at_push, n + 1


@njit(cache=True)
def _heap_pop(keys, vals, g_at_push, n):
    key, val, gval = keys[0], vals[0], g_at_push[0]
    n -= 1
    keys[0], vals[0], g_at_push[0] = keys[n], vals[n], g_at_push[n]
    i = 0
    while True:
        left, right, m = 2 * i + 1, 2 * i + 2, i
        if left < n and (keys[left] < keys[m] or (keys[left] == keys[m] and g_at_push[left] > g_at_push[m])):
            m = left
        if right < n and (keys[right] < keys[m] or (keys[right] == keys[m] and g_at_push[right] > g_at_push[m])):
            m = right
        if m == i:
            break
        keys[m], keys[i] = keys[i], keys[m]
        vals[m], vals[i] = vals[i], vals[m]
        g_at_push[m], g_at_push[i] = g_at_push[i], g_at_push[m]
        i = m
    return key, val, gval, n


@njit(cache=True)
def _distance(a, b, strides, dim, ca, cb):
    coords(a, strides, dim, ca)
    coords(b, strides, dim, cb)
    s = 0.0
    for i in range(dim):
        s += float(ca[i] - cb[i]) ** 2
    return math.sqrt(s)


@njit(cache=True)
def _heuristic(a, b, strides, dim, kind, ca, cb):
    """kind 0: Euclidean; 1: Manhattan (4/6-neighbourhood); 2: octile (8/26-neighbourhood)."""
    if kind == 0:
        return _distance(a, b, strides, dim, ca, cb)
    coords(a, strides, dim, ca)
    coords(b, strides, dim, cb)
    # scalars sorted by hand, largest first (see above)
    d0 = float(abs(ca[0] - cb[0]))
    d1 = float(abs(ca[1] - cb[1]))
    d2 = float(abs(ca[2] - cb[2])) if dim == 3 else 0.0
    if kind == 1:
        return d0 + d1 + d2
    if d0 < d1:
        d0, d1 = d1, d0
    if d1 < d2:
        d1, d2 = d2, d1
        if d0 < d1:
            d0, d1 = d1, d0
    return d0 + (math.sqrt(2.0) - 1.0) * d1 + (math.sqrt(3.0) - math.sqrt(2.0)) * d2


@njit(cache=True)
def _move_ok(blocked, cell, k, deltas, required, n_required, strides, dim, centres, radius2, ca, cb):
    n = cell + deltas[k]
    if blocked[n]:
        return False
    for j in range(n_required[k]):
        if blocked[cell + required[k, j]]:
            return False
    if radius2 >= 0.0:
        coords(cell, strides, dim, ca)
        coords(n, strides, dim, cb)
        if not _clear_segment(ca.astype(np.float64), cb.astype(np.float64), centres, radius2):
            return False
    return True


@njit(cache=True)
def search(blocked, strides, dim, start, goal, deltas, costs, required, n_required, heuristic_kind, lazy_theta,
           centres, radius2):  # fmt: skip
    """A* (``lazy_theta=False``) or Lazy Theta* on the padded grid.

    Returns ``(parent, expansions)``; ``parent[goal] == -1`` when there is no path.
    ``radius2 >= 0`` adds the clearance test of every move and line of sight.
    """
    size = blocked.shape[0]
    g = np.full(size, INF)
    parent = np.full(size, -1, np.int64)
    closed = np.zeros(size, np.bool_)
    ca = np.empty(dim, np.int64)
    cb = np.empty(dim, np.int64)
    cap = 1024
    keys = np.empty(cap, np.float64)
    vals = np.empty(cap, np.int64)
    gpush = np.empty(cap, np.float64)
    g[start] = 0.0
    parent[start] = start
    # the start is the heap's only entry, placed rather than pushed, and n is typed int64 from the
    # start: a literal n (0 or 1) compiles the heap function it first meets a second time
    keys[0], vals[0], gpush[0] = _heuristic(start, goal, strides, dim, heuristic_kind, ca, cb), start, 0.0
    n = np.int64(1)
    expansions = 0
    n_moves = deltas.shape[0]
    while n > 0:
        _, cell, gc, n = _heap_pop(keys, vals, gpush, n)
        if closed[cell] or gc != g[cell]:
            continue  # stale entry: the cell was closed, improved, or corrected since
        if lazy_theta:
            p = parent[cell]
            visible = p == cell or line_of_sight(blocked, strides, dim, p, cell)
            if visible and radius2 >= 0.0 and p != cell:
                coords(p, strides, dim, ca)
                coords(cell, strides, dim, cb)
                visible = _clear_segment(ca.astype(np.float64), cb.astype(np.float64), centres, radius2)
            if not visible:  # SetVertex: best closed neighbour
                best, best_g = -1, INF
                for k in range(n_moves):
                    m = cell + deltas[k]
                    if (
                        closed[m]
                        and g[m] + costs[k] < best_g
                        and _move_ok(
                            blocked, cell, k, deltas, required, n_required, strides, dim, centres, radius2, ca, cb
                        )
                    ):
                        best, best_g = m, g[m] + costs[k]
                parent[cell] = best
                g[cell] = best_g
                # the correction raised g: expand only if still no worse than the open list,
                # else re-queue with the true key (guarantees a path no longer than A*'s)
                key = best_g + _heuristic(cell, goal, strides, dim, heuristic_kind, ca, cb)
                if n > 0 and keys[0] < key:
                    keys, vals, gpush, n = _heap_push(keys, vals, gpush, n, key, cell, best_g)
                    continue
        closed[cell] = True
        expansions += 1
        if cell == goal:
            break
        src = parent[cell] if lazy_theta else cell
        for k in range(n_moves):
            m = cell + deltas[k]
            if closed[m] or not _move_ok(blocked, cell, k, deltas, required, n_required, strides, dim, centres, radius2,
                                         ca, cb):  # fmt: skip
                continue
            if lazy_theta:
                new = g[src] + _distance(src, m, strides, dim, ca, cb)
            else:
                new = g[cell] + costs[k]
            if new < g[m]:
                g[m] = new
                parent[m] = src
                h = _heuristic(m, goal, strides, dim, heuristic_kind, ca, cb)
                keys, vals, gpush, n = _heap_push(keys, vals, gpush, n, new + h, m, new)
    if not closed[goal]:
        parent[goal] = -1
    return parent, expansions
