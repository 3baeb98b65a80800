"""The compiled sparse bookkeeping (``squirm/fem/sparse.py``) against SciPy."""

import numpy as np
import scipy.sparse as sp

from squirm.fem.sparse import coo_to_csr, merge_upper, scatter_add, stencil_triplets, symmetric_matvec


def test_coo_to_csr_sums_duplicates_and_sorts_like_scipy():
    rng = np.random.default_rng(0)
    n, k = 50, 3000
    r, c, v = rng.integers(0, n, k), rng.integers(0, n, k), rng.normal(size=k)
    A = coo_to_csr(n, r, c, v)
    B = sp.coo_matrix((v, (r, c)), shape=(n, n)).tocsr()
    B.sort_indices()
    assert np.array_equal(A.indptr, B.indptr) and np.array_equal(A.indices, B.indices)
    assert np.abs(A.data - B.data).max() < 1e-12


def test_merge_upper_is_the_upper_triangle_of_the_kept_rows_and_columns():
    """Upper triangle of a + e on the kept rows and columns, renumbered in order."""
    rng = np.random.default_rng(1)
    n, na = 40, 30
    a = sp.random(na, n, density=0.2, random_state=2, format="csr")
    e = sp.random(n, n, density=0.1, random_state=3, format="csr")
    a.sort_indices()
    e.sort_indices()
    keep = rng.random(n) > 0.2
    U = merge_upper(n, a, e, keep)
    full = sp.vstack([a, sp.csr_matrix((n - na, n))]).tocsr() + e
    idx = np.nonzero(keep)[0]
    want = np.triu(full.toarray()[np.ix_(idx, idx)])
    assert U.shape == (len(idx), len(idx)) and U.has_sorted_indices
    assert np.abs(U.toarray() - want).max() < 1e-14
    x = rng.normal(size=len(idx))
    S = want + np.triu(want, 1).T
    assert np.abs(symmetric_matvec(U, x) - S @ x).max() < 1e-12


def test_scatter_and_stencil_triplets():
    out = np.zeros(5)
    scatter_add(out, np.array([[0, 1], [1, 4]]), np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert out.tolist() == [1.0, 5.0, 0.0, 0.0, 4.0]
    nodes = np.array([[0, 2]])
    M = np.array([[[1.0, 2.0], [3.0, 4.0]]])
    r, c, v = stencil_triplets([(nodes, [0, 10], M)])
    assert r.tolist() == [0, 0, 2, 2, 10, 10, 12, 12] and c.tolist() == [0, 2, 0, 2, 10, 12, 10, 12]
    assert v.tolist() == [1.0, 2.0, 3.0, 4.0] * 2


def test_upper_stencil_triplets_after_a_head_give_the_upper_triangle_of_the_symmetric_sum():
    rng = np.random.default_rng(3)
    nodes = rng.choice(40, size=(30, 4), replace=True)  # repeated nodes within a face too
    M = rng.standard_normal((30, 4, 4))
    M = M + M.transpose(0, 2, 1)
    head = (np.array([1, 5]), np.array([7, 5]), np.array([0.5, -2.0]))
    full = coo_to_csr(90, *stencil_triplets([(nodes, [0, 45], M)]))
    up = coo_to_csr(90, *stencil_triplets([(nodes, [0, 45], M)], upper=True, head=head))
    hd = sp.csr_matrix((head[2], (head[0], head[1])), shape=(90, 90))
    assert np.abs((up - hd - sp.triu(full)).toarray()).max() < 1e-13
    assert (sp.tril(up, -1).nnz == 0)


def test_element_pattern_is_scipys_pattern_of_the_element_stencils():
    """The compiled pattern equals SciPy's COO -> CSR of every element's (a, b) entry, and each
    element's positions point at its own (row, column), repeated DOFs included."""
    from squirm.fem.sparse import element_pattern, positions

    rng = np.random.default_rng(3)
    n, ne, nl = 40, 30, 5
    edofs = rng.integers(0, n, size=(ne, nl))
    edofs[0, 1] = edofs[0, 0]  # a DOF twice in one element
    indptr, indices, elem_idx = element_pattern(edofs, n)
    rows = np.repeat(edofs, nl, axis=1).ravel()
    cols = np.tile(edofs, (1, nl)).ravel()
    S = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(n, n)).tocsr()
    S.sum_duplicates()
    assert np.array_equal(indptr, S.indptr) and np.array_equal(indices, S.indices)
    r = np.repeat(np.arange(n), np.diff(indptr))
    assert np.array_equal(r[elem_idx.ravel()], rows) and np.array_equal(indices[elem_idx.ravel()], cols)
    assert np.array_equal(positions(indptr, indices, rows, cols), elem_idx.ravel())
    missing = np.setdiff1d(np.arange(n), indices[indptr[0]:indptr[1]])
    assert (positions(indptr, indices, np.zeros(len(missing), dtype=int), missing) == -1).all()
