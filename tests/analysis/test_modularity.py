"""Newman's Q: hand-computed values on small graphs, the graph of a Net, and (when networkx is
installed) the same Q networkx computes for the partition found."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from dxnn_db.analysis import modularity as mod
from dxnn_db.runtime.substrate import as_net


def ring(n: int) -> np.ndarray:
    a = np.zeros((n, n))
    for i in range(n):
        a[i, (i + 1) % n] = a[(i + 1) % n, i] = 1.0
    return a


def cliques(count: int, size: int) -> np.ndarray:
    a = np.zeros((count * size, count * size))
    for c in range(count):
        for i, j in itertools.combinations(range(c * size, (c + 1) * size), 2):
            a[i, j] = a[j, i] = 1.0
    return a


def test_two_disconnected_cliques_q_one_half():
    # each clique holds half the edges and half the degree: Q = 2 (1/2 - 1/4) = 1/2
    for size in (4, 6):
        q, labels, _ = mod.best_partition(cliques(2, size))
        assert q == pytest.approx(0.5)
        assert len(set(labels[:size])) == 1 and labels[0] != labels[-1]
    # three cliques: 3 (1/3 - 1/9) = 2/3
    assert mod.best_partition(cliques(3, 5))[0] == pytest.approx(2 / 3)


def test_rings_q_of_the_best_arcs():
    # a ring of n cut into k arcs of n/k nodes: Q = 1 - k/n - 1/k (by hand: each arc holds n/k - 1
    # of the n edges and a 1/k share of the degree)
    assert mod.best_partition(ring(12))[0] == pytest.approx(1 - 3 / 12 - 1 / 3)  # 5/12
    # 30 nodes: the spectral search is a heuristic, and ends in arcs of 4-6 (0.6289) just short
    # of the best, 5 arcs of 6 or 6 of 5 (0.6333); before its leading eigenspace (two-
    # dimensional on a ring) was handled, which of the two it found depended on the BLAS kernel
    q = mod.best_partition(ring(30))[0]
    assert 1 - 5 / 30 - 1 / 5 - 0.01 < q <= 1 - 5 / 30 - 1 / 5 + 1e-12
    # 8 nodes (exhaustive): arcs of 3, 3, 2 beat 2 × 4 and 4 × 2 —
    # 2 (2/8 - (6/16)²) + (1/8 - (4/16)²) = 9/32
    q, labels, method = mod.best_partition(ring(8))
    assert method == "exhaustive" and q == pytest.approx(9 / 32)
    assert sorted(np.bincount(labels).tolist()) == [2, 3, 3]


@pytest.mark.parametrize("n", [12, 20, 30])
def test_a_repeated_leading_eigenvalue_splits_the_same_whatever_basis_eigh_returns(n, monkeypatch):
    """A ring's leading eigenvalue is double, and the basis eigh gives its eigenspace depends on
    the BLAS kernel (OPENBLAS_CORETYPE): every rotation of that basis must give one partition."""
    eigh = np.linalg.eigh
    expected = mod.best_partition(ring(n))

    def rotated(angle):
        def eigh_rotated(matrix):
            values, vectors = eigh(matrix)
            if len(values) > 1 and abs(values[-1] - values[-2]) < 1e-9 * max(1, abs(values[-1])):
                c, s = np.cos(angle), np.sin(angle)
                u, w = vectors[:, -2].copy(), vectors[:, -1].copy()
                vectors = vectors.copy()
                vectors[:, -2], vectors[:, -1] = c * u - s * w, -(s * u + c * w)
            return values, vectors

        return eigh_rotated

    for angle in (0.3, 1.1, 2.0, 2.9):
        monkeypatch.setattr(mod.np.linalg, "eigh", rotated(angle))
        q, labels, method = mod.best_partition(ring(n))
        assert (q, labels.tolist(), method) == (expected[0], expected[1].tolist(), expected[2])


def test_q_of_a_given_partition_by_hand():
    a = ring(4)
    assert mod.modularity(a, [0, 0, 0, 0]) == pytest.approx(0.0)
    # arcs {0, 1}, {2, 3}: 2 (1/4 - (4/8)²) = 0
    assert mod.modularity(a, [0, 0, 1, 1]) == pytest.approx(0.0)
    # {0, 2}, {1, 3}: no edge inside: -1/2
    assert mod.modularity(a, [0, 1, 0, 1]) == pytest.approx(-0.5)


def test_the_exhaustive_and_spectral_searches_agree_on_small_graphs():
    rng = np.random.default_rng(3)
    for _ in range(4):
        n = 9
        a = np.triu((rng.random((n, n)) < 0.35) * rng.random((n, n)), 1)
        a = a + a.T
        exhaustive = mod.best_partition(a)[0]
        spectral = mod.modularity(a, mod._move_vertices(a, mod._spectral(a)))
        assert spectral <= exhaustive + 1e-12
        assert spectral >= exhaustive - 0.05


def test_the_graph_of_a_net_weights_by_absolute_value_and_drops_zero_links():
    # 3 inputs → 2 outputs; output 0 reads inputs 0, 1 (weights 2, -1), output 1 input 2 (0.5)
    net = as_net((3, 2), [np.array([[2.0, -1.0, 0.0], [0.0, 0.0, 0.5]])], 3.0)
    a, nodes = mod.net_graph(net)
    assert nodes.tolist() == [0, 1, 2, 3, 4]
    assert a[3, 0] == 2.0 and a[0, 3] == 2.0 and a[3, 1] == 1.0 and a[4, 2] == 0.5
    assert np.count_nonzero(a) == 6
    found = mod.net_modularity(net)
    assert found["communities"] == 2 and found["edges"] == 3
    # two components {0, 1, 3} (weight 3) and {2, 4} (0.5): 2m = 7,
    # Q = 3/3.5 - (6/7)² + 0.5/3.5 - (1/7)² = 12/49
    assert found["q"] == pytest.approx(12 / 49)


def test_same_q_as_networkx_for_the_partition_found():
    nx = pytest.importorskip("networkx")  # compared only where it is installed
    from networkx.algorithms.community import modularity as nx_modularity

    rng = np.random.default_rng(0)
    for _ in range(3):
        n = 20
        a = np.triu((rng.random((n, n)) < 0.2) * rng.random((n, n)), 1)
        a = a + a.T
        q, labels, _ = mod.best_partition(a)
        graph = nx.from_numpy_array(a)
        communities = [set(np.flatnonzero(labels == c).tolist()) for c in np.unique(labels)]
        assert q == pytest.approx(nx_modularity(graph, communities, weight="weight"))
        louvain = nx.algorithms.community.louvain_communities(graph, weight="weight", seed=1)
        assert q >= nx_modularity(graph, louvain, weight="weight") - 1e-9
