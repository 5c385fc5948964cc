"""sim/fixed_order.py: the linear algebra the simulator does without BLAS, in a stated order."""

import numpy as np
import pytest

from quadpilot.sim.fixed_order import dot, inverse, matmul, matvec, norm


def left_to_right(a_row, b_col) -> float:
    """The sum of products in Python floats, first index first: the order the module states."""
    total = float(a_row[0]) * float(b_col[0])
    for x, y in zip(a_row[1:], b_col[1:]):
        total = total + float(x) * float(y)
    return total


def test_matmul_is_the_left_to_right_sum_bit_for_bit_and_broadcasts():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(5, 2, 3)), rng.normal(size=(5, 3, 4))
    out = matmul(a, b)
    assert out.shape == (5, 2, 4)
    want = [[[left_to_right(a[n, i], b[n, :, j]) for j in range(4)] for i in range(2)]
            for n in range(5)]
    assert np.array_equal(out, np.array(want))
    assert np.allclose(out, a @ b, rtol=1e-13, atol=1e-15)
    shared = rng.normal(size=(4, 3))  # one matrix for a batch of rows, as the rotor wrench does
    assert matmul(rng.normal(size=(7, 4)), shared).shape == (7, 3)
    with pytest.raises(ValueError, match="do not chain"):
        matmul(a, a)


def test_vector_helpers_follow_the_same_order():
    rng = np.random.default_rng(1)
    m, v, w = rng.normal(size=(3, 3)), rng.normal(size=3), rng.normal(size=3)
    assert np.array_equal(matvec(m, v), [left_to_right(row, v) for row in m])
    assert dot(v, w) == left_to_right(v, w)
    assert norm(v) == np.sqrt(left_to_right(v, v))
    assert np.array_equal(norm(np.stack([v, w])), [norm(v), norm(w)])


def test_inverse_inverts_and_refuses_a_singular_matrix():
    rng = np.random.default_rng(2)
    m = rng.normal(size=(4, 4))
    assert np.allclose(matmul(inverse(m), m), np.eye(4), atol=1e-12)
    assert np.allclose(inverse(m), np.linalg.inv(m), rtol=1e-10)
    # A zero leading entry needs the pivot swap.
    swap = np.array([[0.0, 1.0], [2.0, 3.0]])
    assert np.allclose(matmul(inverse(swap), swap), np.eye(2))
    with pytest.raises(ValueError, match="singular"):
        inverse(np.array([[1.0, 2.0], [2.0, 4.0]]))
