"""Fill-reducing elimination orders of cut-FEM's systems, without PARDISO's matching.

``metis_order`` (the default): METIS on this step's vertex graph (end of the module).
``dissect`` ... ``dof_order`` (``--solver pardiso-grid``): a geometric nested dissection.

The box's mesh is a structured grid, and every grid line is a separator of its element
graph (an element lies on one side of it; its nodes on that side or on the line).  So the
nodes are ordered by recursive bisection along grid lines, each cut the shorter separator
(two lines across a periodic direction: a loop needs both), children before their separator
(a postorder), down to leaves of a few nodes.  Within each block (a leaf or a separator)
the velocity unknowns come before the pressures, so that every pressure pivot is
eliminated after velocities it is coupled to: its Schur complement ``-B A^-1 B^T`` is
nonzero, and the saddle point needs no pivoting across blocks (no weighted matching).

Per step only the rigid unknowns ``V_i`` are placed: each with the smallest subtree that
holds every node coupled to it, after that subtree's separator (``rigid_blocks``).  What
changes from step to step -- which elements are cut, the ghost-penalty faces, the fixed
DOFs -- changes the pattern, not the order, so a step needs only the symbolic
factorisation of the given order (``PardisoSolver`` with ``perm``), not a new ordering and
matching (measured with benchmarks/step.py: docs/performance.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

LEAF = 16  # nodes per leaf block


@dataclass
class Dissection:
    """``block[a]``: the tree node holding node ``a``; ``post[T]``: the postorder index of tree
    node ``T``; ``parent[T]`` (-1 at the root); ``lo[T] .. post[T]``: the range of postorder
    indices of the subtree of ``T`` (a postorder puts ``T`` last in its subtree)."""

    block: np.ndarray
    post: np.ndarray
    parent: np.ndarray
    lo: np.ndarray


SHIFT = 3  # separator lines are chosen among the middle one and this many cells either side


def _line_index(axis_faces):
    """``{line: sorted positions along it}`` of the coupling faces lying on grid lines."""
    line, along = axis_faces
    out = {}
    if len(line):
        order = np.lexsort((along, line))
        line, along = line[order], along[order]
        cuts = np.nonzero(np.diff(line))[0] + 1
        for seg_l, seg_a in zip(np.split(line, cuts), np.split(along, cuts)):
            out[int(seg_l[0])] = seg_a
    return out


def dissect(X: np.ndarray, Y: np.ndarray, cell: int, Lx: int, Ly: int, wrap_x: bool, wrap_y: bool,
            leaf: int = LEAF, faces=None) -> Dissection:
    """Nested dissection of nodes at integer coordinates ``X, Y`` (grid lines at multiples of
    ``cell``; ``Lx, Ly`` the periods of wrapping directions).

    ``faces = ((x_line, y_along), (y_line, x_along))``: faces lying on grid lines whose
    couplings reach across them (the ghost-penalty faces); each separator is the line with
    the fewest of them within ``SHIFT`` cells of the middle, since each one lifts nodes
    into the separator (``lift_crossings``)."""
    n = len(X)
    block = np.full(n, -1, dtype=np.int64)
    parent, post = [], []
    counter = [0]
    index = [_line_index(f) for f in faces] if faces is not None else [{}, {}]
    X, Y = X.copy(), Y.copy()
    for axis, (wrap, L) in enumerate(((wrap_x, Lx), (wrap_y, Ly))):
        if not wrap or not index[axis]:
            continue
        half = (L // (2 * cell)) * cell
        tot = lambda line: len(index[axis].get(int(line % L), ()))  # noqa: E731
        k = min(range(-SHIFT, SHIFT + 1), key=lambda k: (tot(k * cell) + tot(k * cell + half), abs(k)))
        s0 = (k * cell) % L
        C = X if axis == 0 else Y
        C[:] = (C - s0) % L
        index[axis] = {(line - s0) % L: a for line, a in index[axis].items()}

    def crossings(axis, line, lo, hi):
        a = index[axis].get(int(line))
        if a is None:
            return 0
        return int(np.searchsorted(a, hi, side="right") - np.searchsorted(a, lo, side="left"))

    def split_line(axis, other, lo, hi):
        """The grid line strictly inside [lo, hi] near the middle with the fewest crossing faces
        along ``other`` (the region's extent in the other direction), or None."""
        m = int(round((lo + hi) / 2 / cell)) * cell
        best, score = None, None
        olo, ohi = other.min(), other.max()
        for k in range(SHIFT + 1):
            for cand in ((m,) if k == 0 else (m - k * cell, m + k * cell)):
                if lo < cand < hi:
                    sc = (crossings(axis, cand, olo, ohi), k)
                    if score is None or sc < score:
                        best, score = cand, sc
            if score is not None and score[0] == 0:
                break
        return best

    # explicit stack (postorder without recursion): (nodes, wrap_x, wrap_y, parent id, state)
    stack = [(np.arange(n), wrap_x, wrap_y, -1, None)]
    while stack:
        nodes, wx, wy, par, kids = stack.pop()
        if kids is not None:  # children done: this node's own block comes now
            tid = kids
            post[tid] = counter[0]
            counter[0] += 1
            continue
        tid = len(parent)
        parent.append(par)
        post.append(-1)
        sep, children = None, []
        if len(nodes) > leaf:
            x, y = X[nodes], Y[nodes]
            ex = Lx if wx else x.max() - x.min()
            ey = Ly if wy else y.max() - y.min()
            # the axis whose separator is shorter: a wrapping direction needs two lines (the box
            # periodic in x only is a cylinder, cut first across its height by one line); on a
            # tie the wrapping axis (its pieces stop wrapping), else the longer extent
            cost0, cost1 = (2 if wx else 1) * ey, (2 if wy else 1) * ex
            first = 0 if (cost0, -wx, -ex) <= (cost1, -wy, -ey) else 1
            for axis in ((0, 1) if first == 0 else (1, 0)):
                c, wrap, L = (x, wx, Lx) if axis == 0 else (y, wy, Ly)
                other = y if axis == 0 else x
                if wrap:  # the coordinates were shifted so that lines 0 and L/2 cross the fewest faces
                    half = (L // (2 * cell)) * cell
                    s = (c == 0) | (c == half)
                    parts = [(c > 0) & (c < half), (c > half)]
                else:
                    mid = split_line(axis, other, c.min(), c.max())
                    if mid is None:
                        continue
                    s = c == mid
                    parts = [c < mid, c > mid]
                sep = nodes[s]
                nw = (False, wy) if axis == 0 else (wx, False)
                children = [(nodes[p], *nw) for p in parts if p.any()]
                break
        if sep is None:  # a leaf: all its nodes are its block
            block[nodes] = tid
            stack.append((None, None, None, None, tid))
            continue
        block[sep] = tid
        stack.append((None, None, None, None, tid))  # after the children
        for ch, cwx, cwy in children:
            stack.append((ch, cwx, cwy, tid, None))
    parent = np.array(parent, dtype=np.int64)
    post = np.array(post, dtype=np.int64)
    # subtree ranges: a subtree occupies the postorder indices [lo, post]
    lo = post.copy()
    order = np.argsort(post)  # children have smaller postorder than parents
    for t in order:
        p = parent[t]
        if p >= 0 and lo[t] < lo[p]:
            lo[p] = lo[t]
    return Dissection(block, post, parent, lo)


def _is_ancestor(d: Dissection, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Whether tree node ``t`` is ``u`` or one of its ancestors (elementwise)."""
    pu = d.post[u]
    return (d.lo[t] <= pu) & (pu <= d.post[t])


def lca(d: Dissection, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The lowest common ancestors of tree nodes ``a`` and ``b`` (elementwise)."""
    t = a.copy()
    todo = ~_is_ancestor(d, t, b)
    while todo.any():
        t[todo] = d.parent[t[todo]]
        todo[todo] = ~_is_ancestor(d, t[todo], b[todo])
    return t


def lift_crossings(d: Dissection, block: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """The node blocks with every coupling ``(i[k], j[k])`` between nodes of unrelated subtrees
    removed by lifting node ``i[k]`` into the separator of their lowest common ancestor.

    The grid lines separate the element graph, but a ghost penalty on a face lying on a
    line couples the two elements' far nodes across it, and one such coupling joins two
    sibling subtrees: elimination then fills both.  The lifted nodes are few (those of
    the cut elements' faces on separator lines)."""
    block = block.copy()
    for _ in range(8):
        a, b = block[i], block[j]
        bad = ~(_is_ancestor(d, a, b) | _is_ancestor(d, b, a))
        if not bad.any():
            return block
        t = lca(d, a[bad], b[bad])
        nodes, first = np.unique(i[bad], return_index=True)
        block[nodes] = t[first]
    raise RuntimeError("couplings across separators remain after 8 lifts")  # pragma: no cover


def rigid_blocks(d: Dissection, coupled: list[np.ndarray], block: np.ndarray | None = None) -> np.ndarray:
    """For each rigid body, the postorder index of the smallest subtree holding all the nodes
    ``coupled[i]`` (its block comes right after that subtree's separator)."""
    block = d.block if block is None else block
    out = np.empty(len(coupled), dtype=np.int64)
    for i, nodes in enumerate(coupled):
        if not len(nodes):  # couples to nothing: anywhere will do, the root's block
            out[i] = d.post.max()
            continue
        pos = d.post[block[nodes]]
        a, b = pos.min(), pos.max()
        t = block[nodes[np.argmin(pos)]]
        while not (d.lo[t] <= a and d.post[t] >= b):
            t = d.parent[t]
        out[i] = d.post[t]
    return out


def dof_order(d: Dissection, dof_node: np.ndarray, dof_kind: np.ndarray, rigid_post: np.ndarray,
              block: np.ndarray | None = None) -> np.ndarray:
    """The elimination order (the unknown eliminated k-th, PARDISO's ``perm`` minus one): fluid
    DOFs (node ``dof_node``, kind 0 velocity, 1 pressure) by the block of their node
    (``block``, default ``d.block``), velocities before pressures; the 3 unknowns of each
    rigid body after the block ``rigid_post``."""
    block = d.block if block is None else block
    nfl = len(dof_node)
    nr = len(rigid_post)
    blk = np.concatenate([d.post[block[dof_node]], np.repeat(rigid_post, 3)])
    kind = np.concatenate([dof_kind, np.full(3 * nr, 2)])
    return np.lexsort((np.arange(nfl + 3 * nr), kind, blk))


# -- METIS on the vertex graph (the default order of ``--solver pardiso``) -----------------

@numba.njit(cache=True)
def _node_graph(indptr, indices, keep, dof_node, n_nodes):  # pragma: no cover - compiled
    """The graph of the nodes coupled by the kept entries of an upper-triangle pattern: both
    directions of every entry between two distinct nodes, each neighbour once (a marker per
    row, no sort), and the kept DOFs of each node (its vertex weight)."""
    n = indptr.size - 1
    cnt = np.zeros(n_nodes + 1, np.int64)
    wt = np.zeros(n_nodes, np.int64)
    for r in range(n):
        if not keep[r]:
            continue
        g = dof_node[r]
        wt[g] += 1
        for k in range(indptr[r], indptr[r + 1]):
            c = indices[k]
            if keep[c] and dof_node[c] != g:
                cnt[g + 1] += 1
                cnt[dof_node[c] + 1] += 1
    for i in range(n_nodes):
        cnt[i + 1] += cnt[i]
    pos = cnt[:-1].copy()
    adj = np.empty(cnt[-1], np.int32)
    for r in range(n):
        if not keep[r]:
            continue
        g = dof_node[r]
        for k in range(indptr[r], indptr[r + 1]):
            c = indices[k]
            h = dof_node[c]
            if keep[c] and h != g:
                adj[pos[g]] = h
                pos[g] += 1
                adj[pos[h]] = g
                pos[h] += 1
    # renumber the nodes holding kept DOFs 0, 1, ... and drop repeated neighbours
    new = np.full(n_nodes, -1, np.int64)
    m = 0
    for i in range(n_nodes):
        if wt[i] > 0:
            new[i] = m
            m += 1
    xadj = np.zeros(m + 1, np.int64)
    out = np.empty(cnt[-1], np.int64)
    mark = np.full(n_nodes, -1, np.int64)
    w = 0
    for i in range(n_nodes):
        if wt[i] == 0:
            continue
        for k in range(cnt[i], cnt[i + 1]):
            h = adj[k]
            if mark[h] != i:
                mark[h] = i
                out[w] = new[h]
                w += 1
        xadj[new[i] + 1] = w
    return xadj, out[:w], wt[wt > 0], new


def _nested_dissection(xadj, adj, wt):
    """METIS's nested dissection, seed 0, in a child process that keeps the run's signals
    away from METIS (``metis.py``: METIS traps SIGTERM with a ``longjmp``)."""
    from .metis import nested_dissection

    return nested_dissection(xadj, adj, wt)


def metis_order(indptr: np.ndarray, indices: np.ndarray, keep: np.ndarray, vertex: np.ndarray, ends: np.ndarray,
                n_vertices: int, kind: np.ndarray, node: np.ndarray) -> np.ndarray:
    """The elimination order of this step's system from METIS's nested dissection of its
    vertex graph (pymetis).

    ``vertex``: the graph vertex of each unknown (a mesh vertex: its velocities and pressure;
    a rigid body: its three unknowns), -1 for the unknowns of P2 edge nodes, which are left
    out of the graph and eliminated right after the earlier of their two end vertices
    (``ends``, (n, 2), read where ``vertex`` is -1); ``kind``: 0 velocity, 1 pressure, 2
    rigid; ``node``: the mesh node (or body) of each unknown, so that a node's unknowns stay
    together.

    The graph has an edge per coupling of the pattern (the upper triangle ``indptr,
    indices``) between kept (not fixed) unknowns: element, ghost-penalty and rigid couplings
    alike, so its separators can run through the disks (no kept unknowns) and cross the fluid
    in the gaps between them.  A separator of the vertex graph is one of the whole system once
    each edge node joins its earlier vertex: an element meeting one side of it has its other
    vertices on that side or in it.  Each vertex's group eliminates its velocities (vertex
    and edge nodes) before its pressure, so no pivot is left without a coupled velocity
    (PARDISO needs no matching: 0 perturbed pivots measured); unknowns not kept (if any)
    come first.  Deterministic (METIS's seed fixed), so a resumed run orders as the
    uninterrupted one.  At the 30 % rheometer (1.2 M unknowns, 108 k graph vertices) METIS
    takes 0.5 s and the factor needs 68 GFlop, against 136 for the grid-line order and 97
    for PARDISO's METIS with matching on the unknowns' graph (8 s; benchmarks/step.py)."""

    keep = np.ascontiguousarray(keep, dtype=np.bool_)
    vertex = np.asarray(vertex, dtype=np.int64)
    in_graph = vertex >= 0
    xadj, adj, wt, new = _node_graph(np.asarray(indptr), np.asarray(indices), keep & in_graph,
                                     np.where(in_graph, vertex, 0), int(n_vertices))
    # vertex weights: the kept unknowns of the vertex and of the edge nodes at its first end
    host = np.where(in_graph, vertex, ends[:, 0])
    g = new[host[keep]]
    wt = np.bincount(g[g >= 0], minlength=len(wt))
    perm = _nested_dissection(xadj, adj, wt)
    rank_g = np.empty(len(wt), dtype=np.int64)
    rank_g[np.asarray(perm)] = np.arange(len(wt))  # the position of each graph vertex in the order
    rank = np.where(new >= 0, rank_g[np.maximum(new, 0)], -1)  # per vertex id; -1: no kept unknown
    ra, rb = rank[ends[:, 0]], rank[ends[:, 1]]
    r_edge = np.where(ra < 0, rb, np.where(rb < 0, ra, np.minimum(ra, rb)))
    pos = np.where(in_graph, rank[np.maximum(vertex, 0)], r_edge)
    pos = np.where(keep, pos, -1)
    return np.lexsort((np.arange(len(pos)), node, kind, pos))
