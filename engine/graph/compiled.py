"""Compiled graph algorithms: the (2, 3) pebble game and the degree-k peel, as serial
Taichi kernels on integer ndarrays (so they run on the engine's runtime, any precision).

Both are inherently sequential (each step depends on the last), so each kernel runs one
serialized loop; compiled, they take seconds at 10⁶ vertices where plain Python takes
tens of minutes (the pebble game) or tens of seconds (the peel). The pure-Python versions
in `engine.graph.pebble` and `engine.graph.peel` are the oracles they are tested against,
and they serve small graphs, where compiling would cost more than running.
"""

import numpy as np

#: Graphs with at least this many vertices use the compiled kernels (`auto`).
COMPILED_FROM = 3000

_KERNELS = None


def _kernels(runtime: tuple[str, int]):
    """Initialise Taichi (the run's precision and threads) and build the kernels once."""
    global _KERNELS
    from ..taichi_runtime import ensure_runtime

    ensure_runtime(*runtime)
    if _KERNELS is None:
        _KERNELS = _build()
    return _KERNELS


def _build():
    import taichi as ti

    nd = ti.types.ndarray()

    @ti.func
    def _fetch(root, other, out: ti.template(), peb: ti.template(), stamp: ti.template(),
               parent: ti.template(), queue: ti.template(), state: ti.template()) -> ti.i32:
        """Bring a free pebble to ``root`` along a directed path avoiding ``other`` (BFS);
        out[a] is a list of ≤ 2 heads, kept compact (slot 0 first) like a Python list."""
        state[1] += 1
        mark = state[1]
        stamp[root] = mark
        stamp[other] = mark
        head = 0
        tail = 1
        queue[0] = root
        found = -1
        while head < tail and found < 0:
            a = queue[head]
            head += 1
            for s in range(2):
                b = out[a, s]
                if found < 0 and b >= 0 and stamp[b] != mark:
                    stamp[b] = mark
                    parent[b] = a
                    if peb[b] > 0:
                        found = b
                    else:
                        queue[tail] = b
                        tail += 1
        got = 0
        if found >= 0:
            got = 1
            peb[found] -= 1
            peb[root] += 1
            b = found
            while b != root:  # reverse the path root → … → b
                a = parent[b]
                if out[a, 0] == b:  # remove b from out[a], keeping the list compact
                    out[a, 0] = out[a, 1]
                out[a, 1] = -1
                if out[b, 0] < 0:  # append a to out[b]
                    out[b, 0] = a
                else:
                    out[b, 1] = a
                b = a
        return got

    @ti.kernel
    def pebble(ends: nd, out: nd, peb: nd, stamp: nd, parent: nd, queue: nd, deg: nd,
               first: nd, state: nd):
        """The pebble game over ``ends`` [l, 2] in order; state[0] = first dependent edge
        (−1: none). An edge with an endpoint of degree ≤ 1 so far (not a duplicate) is
        independent and is covered by that endpoint at once (`engine.graph.pebble`)."""
        for _ in range(1):  # one serial thread: the inner loops run in order
            for e in range(ends.shape[0]):
                if state[0] < 0:
                    u = ends[e, 0]
                    v = ends[e, 1]
                    ok = 1
                    cover = -1
                    if deg[v] == 0 or (deg[v] == 1 and first[v] != u):
                        cover = v
                    elif deg[u] == 0 or (deg[u] == 1 and first[u] != v):
                        cover = u
                    while cover < 0 and ok == 1 and peb[u] + peb[v] < 4:
                        got = 0
                        if peb[u] < 2:
                            got = _fetch(u, v, out, peb, stamp, parent, queue, state)
                        if got == 0 and peb[v] < 2:
                            got = _fetch(v, u, out, peb, stamp, parent, queue, state)
                        if got == 0:
                            ok = 0
                    if ok == 1:
                        if cover < 0:
                            cover = u
                        head = v if cover == u else u
                        peb[cover] -= 1
                        if out[cover, 0] < 0:
                            out[cover, 0] = head
                        else:
                            out[cover, 1] = head
                        for w in ti.static(range(2)):
                            x = ends[e, w]
                            if deg[x] == 0:
                                first[x] = ends[e, 1 - w]
                            deg[x] += 1
                    else:
                        state[0] = e

    @ti.kernel
    def peel(offsets: nd, adj: nd, deg: nd, alive: nd, queue: nd, order: nd, anchors: nd,
             state: nd, k: ti.i32):
        """Remove vertices of degree ``k`` while more than ``k`` remain; ``order`` gets them
        in removal order with their ``k`` neighbours in ``anchors`` [n, k]; state[0] =
        removals. k = 2: the plane's degree-2 peel; k = 3: space's degree-3 peel."""
        for _ in range(1):
            n = deg.shape[0]
            head = 0
            tail = 0
            for v in range(n):
                if deg[v] == k:
                    queue[tail] = v
                    tail += 1
            count = 0
            while head < tail and n - count > k:
                v = queue[head]
                head += 1
                if alive[v] == 1 and deg[v] == k:
                    slot = 0
                    for c in range(offsets[v], offsets[v + 1]):
                        w = adj[c]
                        if alive[w] == 1:
                            anchors[v, slot] = w
                            slot += 1
                    alive[v] = 0
                    order[count] = v
                    count += 1
                    for m in range(k):
                        w = anchors[v, m]
                        deg[w] -= 1
                        if deg[w] == k:
                            queue[tail] = w
                            tail += 1
            state[0] = count

    return {"pebble": pebble, "peel": peel}


def _nd(values: np.ndarray):
    import taichi as ti

    a = ti.ndarray(ti.i32, shape=values.shape)
    a.from_numpy(np.ascontiguousarray(values, dtype=np.int32))
    return a


def pebble_game_compiled(n: int, edges: np.ndarray, runtime: tuple[str, int] = ("f64", 0)
                         ) -> tuple[int, np.ndarray, np.ndarray]:
    """(first dependent edge or −1, free pebbles [n], cover heads [n, 2]) of the game."""
    if len(edges) == 0:  # Taichi has no empty ndarrays; nothing to cover
        return -1, np.full(n, 2), np.full((n, 2), -1)
    k = _kernels(runtime)
    out = _nd(np.full((n, 2), -1))
    peb = _nd(np.full(n, 2))
    arrays = [_nd(np.asarray(edges).reshape(-1, 2)), out, peb, _nd(np.zeros(n)),
              _nd(np.zeros(n)), _nd(np.zeros(n)), _nd(np.zeros(n)), _nd(np.full(n, -1)),
              _nd(np.array([-1, 0]))]
    k["pebble"](*arrays)
    return int(arrays[-1].to_numpy()[0]), peb.to_numpy(), out.to_numpy()


def peel_compiled(n: int, offsets: np.ndarray, adj: np.ndarray, deg: np.ndarray,
                  runtime: tuple[str, int] = ("f64", 0), degree: int = 2
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(removal order [count], anchors [n, degree]) of the peel of vertices of ``degree``
    (2 in the plane, 3 in space)."""
    if adj.size == 0:  # no edges: no vertex to peel
        return np.zeros(0, dtype=np.int64), np.full((n, degree), -1, dtype=np.int64)
    k = _kernels(runtime)
    order, anchors = _nd(np.full(n, -1)), _nd(np.full((n, degree), -1))
    state = _nd(np.zeros(1))
    # a vertex enters the queue at the start and once per decrement of its degree
    queue = _nd(np.zeros((degree + 1) * n + 2))
    k["peel"](_nd(offsets), _nd(adj), _nd(deg), _nd(np.ones(n)), queue, order, anchors,
              state, degree)
    count = int(state.to_numpy()[0])
    return order.to_numpy()[:count].astype(np.int64), anchors.to_numpy().astype(np.int64)
