"""Newman's modularity Q of a network: how much more of its link weight lies inside communities
than a random graph of the same degrees would put there (Newman, "Modularity and community
structure in networks", PNAS 103(23):8577-8582, 2006).

The graph of a `Net` (a neural core, or a decoded substrate: every scape evaluates one): nodes are
its inputs and neurons (neurodes), an edge joins two nodes wherever a link of nonzero weight runs
between them, in either direction, weighted by |w| (both directions summed; self-loops left out,
since they join no two nodes). Nodes without an edge are left out: they change no term of Q.

    Q = (1 / 2m) Σ_ij [A_ij - k_i k_j / 2m] δ(c_i, c_j),   k_i = Σ_j A_ij,  2m = Σ_i k_i

The best split is searched as Newman 2006 does: repeated spectral bisection of the generalized
modularity matrix B^(g) (split a community by the signs of the leading eigenvector, only while
that raises Q), each bisection refined by his vertex-moving fine-tuning (the Kernighan-Lin-like
pass: move every vertex once, each time the one that raises Q most, keep the best state seen,
repeat while it helps), and the final partition refined again by moving single vertices between
communities. On graphs of at most EXHAUSTIVE_NODES nodes every partition is tried instead, so
there Q is the true maximum.
"""

from __future__ import annotations

from typing import Any

import numpy as np

EXHAUSTIVE_NODES = 9  # Bell(9) = 21,147 partitions
_EPS = 1e-12
_DEGENERATE = 1e-9  # relative: eigenvalues (and Q values) this close are equal


def net_graph(net) -> tuple[np.ndarray, np.ndarray]:
    """(A, nodes): the symmetric weight matrix of the net's graph over its connected nodes, and
    those nodes' indices (0 … n_inputs - 1 the inputs, n_inputs + j neuron j)."""
    n_in, n = net.n_inputs, net.n_neurons
    size = n_in + n
    a = np.zeros((size, size))
    weights = np.abs(np.asarray(net.params[: net.n_edges], dtype=np.float64))
    for j in range(n):
        post = n_in + j
        for e in range(net.edge_ptr[j], net.edge_ptr[j + 1]):
            source = int(net.edge_src[e])
            if source >= n_in:  # this or the last cycle's output of a neuron
                source = n_in + (source - n_in) % n
            if source == post or weights[e] == 0.0:
                continue
            a[post, source] += weights[e]
            a[source, post] += weights[e]
    nodes = np.flatnonzero(a.sum(axis=1) > 0)
    return a[np.ix_(nodes, nodes)], nodes


def modularity(a: np.ndarray, communities) -> float:
    """Q of a partition (community label per node) of the graph with weight matrix `a`."""
    k = a.sum(axis=1)
    two_m = k.sum()
    if two_m == 0:
        return 0.0
    labels = np.asarray(communities)
    same = labels[:, None] == labels[None, :]
    return float(((a - np.outer(k, k) / two_m) * same).sum() / two_m)


def best_partition(a: np.ndarray) -> tuple[float, np.ndarray, str]:
    """(Q, community label per node, method) of the best split found (module docstring)."""
    n = len(a)
    if n == 0 or a.sum() == 0:
        return 0.0, np.zeros(n, dtype=np.int64), "empty"
    if n <= EXHAUSTIVE_NODES:
        q, labels = _exhaustive(a)
        return q, labels, "exhaustive"
    labels = _spectral(a)
    labels = _move_vertices(a, labels)
    return modularity(a, labels), _relabelled(labels), "spectral+refined"


def _relabelled(labels: np.ndarray) -> np.ndarray:
    """Labels 0, 1, … in order of first appearance (one partition, one labelling)."""
    _, first, inverse = np.unique(labels, return_index=True, return_inverse=True)
    order = np.argsort(np.argsort(first))
    return order[inverse].astype(np.int64)


def _partitions(n: int):
    """Every partition of n nodes as restricted growth strings (node 0 in community 0)."""
    labels = [0] * n

    def grow(i: int, top: int):
        if i == n:
            yield list(labels)
            return
        for c in range(top + 2):
            labels[i] = c
            yield from grow(i + 1, max(top, c))

    if n:
        yield from grow(1, 0)


def _exhaustive(a: np.ndarray) -> tuple[float, np.ndarray]:
    k = a.sum(axis=1)
    b = (a - np.outer(k, k) / k.sum()) / k.sum()
    best_q, best = -np.inf, None
    for labels in _partitions(len(a)):
        lab = np.array(labels)
        q = float((b * (lab[:, None] == lab[None, :])).sum())
        if q > best_q + _EPS:
            best_q, best = q, lab
    return best_q, best


def _spectral(a: np.ndarray) -> np.ndarray:
    """Repeated bisection by the leading eigenvector of B^(g) (Newman 2006, eq. 6), each split
    fine-tuned, a community left whole when no split raises Q."""
    k = a.sum(axis=1)
    two_m = k.sum()
    b = a - np.outer(k, k) / two_m
    labels = np.zeros(len(a), dtype=np.int64)
    pending = [np.arange(len(a))]
    next_label = 1
    while pending:
        group = pending.pop()
        if len(group) < 2:
            continue
        bg = b[np.ix_(group, group)]
        bg = bg - np.diag(bg.sum(axis=1))  # B^(g)_ij = B_ij - δ_ij Σ_l∈g B_il
        values, vectors = np.linalg.eigh(bg)
        if values[-1] <= _EPS:
            continue
        s = _best_split(bg, values, vectors)
        gain = float(s @ bg @ s) / (4 * two_m)
        if gain <= _EPS or abs(s.sum()) == len(s):
            continue
        second = group[s < 0]
        labels[second] = next_label
        next_label += 1
        pending += [group[s > 0], second]
    return labels


def _best_split(bg: np.ndarray, values: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """The fine-tuned bisection by the signs of the leading eigenvector. When the leading
    eigenvalue is repeated (a ring's is), eigh's basis of its eigenspace depends on the BLAS
    kernel and the eigenspace does not: every column of its projector is tried, the best kept
    (the first among equals), so the split is the same on every machine."""
    top = values[-1]
    leading = vectors[:, values >= top - _DEGENERATE * max(1.0, abs(top))]
    candidates = leading.T if leading.shape[1] == 1 else leading @ leading.T
    best, best_value = None, -np.inf
    for v in candidates:
        s = _fine_tune(bg, _signs(v))
        value = float(s @ bg @ s)
        if value > best_value + _DEGENERATE * max(1.0, abs(value)):
            best, best_value = s, value
    return best


def _signs(v: np.ndarray) -> np.ndarray:
    """±1 by the signs of v, with v's own sign fixed (its largest entry, the first of equals,
    positive) and entries within rounding of 0 counted positive: no sign left to the kernel."""
    magnitude = np.abs(v)
    tolerance = _DEGENERATE * magnitude.max()
    if v[int(np.argmax(magnitude >= magnitude.max() - tolerance))] < 0:
        v = -v
    return np.where(v >= -tolerance, 1.0, -1.0)


def _fine_tune(bg: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Newman's fine-tuning of a bisection: each pass moves every vertex once, always the one
    whose move raises sᵀB^(g)s most (or lowers it least), and keeps the best state of the pass;
    passes repeat while they improve it."""
    s = s.copy()
    best_value = s @ bg @ s
    while True:
        trial = s.copy()
        moved = np.zeros(len(s), dtype=bool)
        pass_best, pass_state = best_value, None
        value = best_value
        for _ in range(len(s)):
            # flipping i changes sᵀBs by -4 s_i Σ_{j≠i} B_ij s_j
            delta = -4 * trial * (bg @ trial - np.diag(bg) * trial)
            delta[moved] = -np.inf
            i = int(np.argmax(delta))
            trial[i] = -trial[i]
            moved[i] = True
            value += delta[i]
            if value > pass_best + _EPS:
                pass_best, pass_state = value, trial.copy()
        if pass_state is None:
            return s
        s, best_value = pass_state, pass_best


def _move_vertices(a: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Move single vertices to the community (or a new one) that raises Q most, while any does."""
    labels = labels.copy()
    q = modularity(a, labels)
    improved = True
    while improved:
        improved = False
        for i in range(len(a)):
            best_q, best_label = q, labels[i]
            for c in [*np.unique(labels), labels.max() + 1]:
                if c == labels[i]:
                    continue
                old = labels[i]
                labels[i] = c
                trial = modularity(a, labels)
                labels[i] = old
                if trial > best_q + _EPS:
                    best_q, best_label = trial, c
            if best_label != labels[i]:
                labels[i] = best_label
                q = best_q
                improved = True
    return labels


def net_modularity(net) -> dict[str, Any]:
    """Q of a network's best split, with the split: {"q", "method", "communities", "nodes",
    "edges", "node_ids", "labels"} (node ids as in `net_graph`)."""
    a, nodes = net_graph(net)
    q, labels, method = best_partition(a)
    return {
        "q": q,
        "method": method,
        "communities": int(labels.max() + 1) if len(labels) else 0,
        "nodes": len(nodes),
        "edges": int(np.count_nonzero(np.triu(a))),
        "node_ids": [int(v) for v in nodes],
        "labels": [int(v) for v in labels],
    }


# The retina's nodes by side (sims/retina.py): pixels x = k % 4 < 2 are the left half.
_LEFT_PIXELS, _RIGHT_PIXELS = (0, 1, 4, 5), (2, 3, 6, 7)


def retina_modularity(net) -> dict[str, Any]:
    """What the retina stores of a champion: Q of its network's best split, the number of
    communities, and whether that split separates the two sides — no community holds both a
    left node (a left pixel or the left answer) and a right node (a right pixel or the right
    answer), counting only nodes with links."""
    found = net_modularity(net)
    community = dict(zip(found["node_ids"], found["labels"], strict=True))
    outputs = [int(s) for s in net.out_src]  # buffer index of each answer's neuron (or -1)

    def communities_of(pixels, answer):
        nodes = [p for p in pixels if p in community]
        source = outputs[answer]
        if source >= net.n_inputs:
            node = net.n_inputs + (source - net.n_inputs) % net.n_neurons
            if node in community:
                nodes.append(node)
        return {community[v] for v in nodes}

    left, right = communities_of(_LEFT_PIXELS, 0), communities_of(_RIGHT_PIXELS, 1)
    return {
        "modularity_q": found["q"],
        "modularity_method": found["method"],
        "communities": found["communities"],
        "graph_nodes": found["nodes"],
        "graph_edges": found["edges"],
        "left_right_separate": bool(left and right and not left & right),
    }
