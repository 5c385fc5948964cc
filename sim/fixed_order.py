"""Small linear algebra in a fixed order of float64 operations: the same bits on every CPU.

numpy's `@`, `np.dot`, `np.linalg.norm` of a vector and `np.linalg.inv` call BLAS and LAPACK.
OpenBLAS picks its kernel when it loads, from the CPU it finds (Haswell, Zen, SkylakeX...),
and the kernels round differently: FMA or not, other accumulation orders. A flight through
them is the same run only on the same kind of CPU. Nothing here calls BLAS: products are numpy
multiplications and sums are numpy additions, left to right over the shared index, and numpy
rounds each of those once (IEEE-754) whatever SIMD it runs on. The simulator and the classical
baseline do their linear algebra here, so a seed flies the same flight on any machine.
"""

from __future__ import annotations

import numpy as np


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a (..., n, k) times b (..., k, m) -> (..., n, m), leading axes broadcast; element (i, j)
    is ((a_i0 b_0j + a_i1 b_1j) + a_i2 b_2j) + ..."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if a.shape[-1] != b.shape[-2]:
        raise ValueError(f"matmul: shapes {a.shape} and {b.shape} do not chain")
    out = a[..., :, 0, None] * b[..., 0, None, :]
    for k in range(1, a.shape[-1]):
        out = out + a[..., :, k, None] * b[..., k, None, :]
    return out


def matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """m (n, k) times the vector v (k,) -> (n,), in matmul's order."""
    return matmul(m, np.asarray(v, dtype=np.float64)[:, None])[:, 0]


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Sum over the last axis of a * b, left to right (a scalar for two vectors)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    out = a[..., 0] * b[..., 0]
    for k in range(1, a.shape[-1]):
        out = out + a[..., k] * b[..., k]
    return out


def norm(v: np.ndarray) -> np.ndarray:
    """Euclidean length over the last axis: sqrt(dot(v, v)) (sqrt is correctly rounded)."""
    return np.sqrt(dot(v, v))


def inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of a small square matrix: Gauss-Jordan elimination with partial pivoting, in
    Python floats (IEEE-754 double, one rounding per operation). ValueError when singular."""
    n = len(m)
    rows = [[float(x) for x in row] + [1.0 if i == j else 0.0 for j in range(n)]
            for i, row in enumerate(np.asarray(m, dtype=np.float64))]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(rows[r][col]))
        if rows[pivot][col] == 0.0:
            raise ValueError("inverse: the matrix is singular")
        rows[col], rows[pivot] = rows[pivot], rows[col]
        lead = rows[col][col]
        rows[col] = [x / lead for x in rows[col]]
        for r in range(n):
            if r != col and rows[r][col] != 0.0:
                f = rows[r][col]
                rows[r] = [x - f * y for x, y in zip(rows[r], rows[col])]
    return np.array([row[n:] for row in rows])
