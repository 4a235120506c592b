"""fusion.surface.connected_components equals SciPy's connected_components of the same undirected graph
(count and labels), on random graphs shaped like the echo links (edges to the next K nodes) and on
arbitrary ones."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components as scipy_components

from lasertherm.fusion.surface import connected_components


def test_equal_to_scipy_on_random_graphs() -> None:
    rng = np.random.default_rng(12)
    for trial in range(1500):
        n = int(rng.integers(1, 500))
        if trial % 3:  # banded, as the links of echoes in bearing order
            k = int(rng.integers(1, 25))
            i = np.arange(n)[:, None]
            j = np.minimum(i + np.arange(1, k + 1)[None, :], n - 1)
            ok = (j > i) & (rng.uniform(0, 1, j.shape) < rng.uniform(0.01, 0.7))
            ri, ci = np.broadcast_to(i, ok.shape)[ok], j[ok]
        else:  # any edges, either direction, repeated ones, self-loops
            m = int(rng.integers(0, 2 * n))
            ri, ci = rng.integers(0, n, m), rng.integers(0, n, m)
        graph = coo_matrix((np.ones(ri.size), (ri, ci)), shape=(n, n))
        want_n, want = scipy_components(graph, directed=False)
        got_n, got = connected_components(n, ri.astype(np.intp), ci.astype(np.intp))
        assert got_n == want_n, trial
        np.testing.assert_array_equal(got, want)


def test_no_edges_and_one_chain() -> None:
    n, labels = connected_components(4, np.zeros(0, np.intp), np.zeros(0, np.intp))
    assert n == 4 and labels.tolist() == [0, 1, 2, 3]
    chain = np.arange(199, dtype=np.intp)
    n, labels = connected_components(201, chain[::-1], chain[::-1] + 1)  # a path, hooked from its far end
    assert n == 2 and labels.tolist() == [0] * 200 + [1]
