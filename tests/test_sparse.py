"""The compiled sparse bookkeeping (``squirm/fem/sparse.py``) against SciPy."""

import numpy as np
import scipy.sparse as sp

from squirm.fem.sparse import coo_to_csr, merge_upper, scatter_add, stencil_upper, symmetric_matvec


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


def test_scatter_add_sums_repeated_indices():
    out = np.zeros(5)
    scatter_add(out, np.array([[0, 1], [1, 4]]), np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert out.tolist() == [1.0, 5.0, 0.0, 0.0, 4.0]


def test_stencil_upper_is_the_upper_triangle_of_the_symmetric_sum_with_its_summation_order():
    """``stencil_upper`` against SciPy's COO -> CSR of every local entry (the upper triangle), and
    bit for bit against ``coo_to_csr`` of the upper triplets in face order (the sums it replaces)."""
    rng = np.random.default_rng(3)
    nodes = rng.choice(40, size=(30, 4), replace=True)  # repeated nodes within a face too
    M = rng.standard_normal((30, 4, 4))
    M = M + M.transpose(0, 2, 1)
    up = stencil_upper(nodes, M, 40)
    rows, cols = np.repeat(nodes, 4, axis=1).ravel(), np.tile(nodes, (1, 4)).ravel()
    full = sp.coo_matrix((M.ravel(), (rows, cols)), shape=(40, 40)).tocsr()
    assert np.abs((up - sp.triu(full)).toarray()).max() < 1e-13 and sp.tril(up, -1).nnz == 0
    keep = cols >= rows
    ref = coo_to_csr(40, rows[keep], cols[keep], M.ravel()[keep])
    assert np.array_equal(up.indptr, ref.indptr) and np.array_equal(up.indices, ref.indices)
    assert np.array_equal(up.data, ref.data)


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


def test_concat_columns_is_the_sum_and_keeps_stored_zeros():
    from squirm.fem.sparse import concat_columns

    a = sp.csr_matrix((np.array([1.0, 0.0, 2.0]), np.array([0, 2, 1]), np.array([0, 2, 2, 3])), shape=(3, 6))
    b = sp.csr_matrix((np.array([3.0, 0.0, 4.0]), np.array([4, 3, 5]), np.array([0, 1, 3, 3])), shape=(3, 6))
    c = concat_columns(a, b)
    assert np.array_equal(c.toarray(), (a + b).toarray())
    assert c.nnz == 6 and c.has_sorted_indices  # the stored zeros stay in the pattern
