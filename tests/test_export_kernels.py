"""The float32 kernels: numpy reference == C runtime bit for bit, and accurate to <= 2 ULP."""

import numpy as np
import pytest

from quadpilot.export.mirror import kernels as K
from quadpilot.c_runtime.ctypes_policy import CRuntime

F32 = np.float32
ULP_BUDGET = 2.0
TRUTH = {
    "exp": (K.expf, np.exp, -104.0, 88.7),
    "tanh": (K.tanhf, np.tanh, -10.0, 10.0),
    "sigmoid": (K.sigmoidf, lambda x: 1.0 / (1.0 + np.exp(-x)), -104.0, 30.0),
    "softplus": (K.softplusf, lambda x: np.logaddexp(0.0, x), -104.0, 40.0),
    "log1p": (K.log1pf, np.log1p, 0.0, 1.0),
}


def ulp_error(y: np.ndarray, truth: np.ndarray) -> np.ndarray:
    spacing = np.maximum(np.spacing(np.abs(truth.astype(F32))).astype(np.float64), 2.0**-149)
    return np.abs(y.astype(np.float64) - truth) / spacing


@pytest.fixture(scope="module")
def runtime():
    return CRuntime()


@pytest.fixture(scope="module")
def sweep():
    rng = np.random.default_rng(0)
    bits = rng.integers(0, 2**32, 1_000_000, dtype=np.uint64).astype(np.uint32).view(F32)
    edges = np.array([0.0, -0.0, 1e-45, -1e-45, 3.4e38, -3.4e38, 20.0, 20.000002, 9.5, 0.625],
                     dtype=F32)
    return np.concatenate([bits[np.isfinite(bits)], edges,
                           np.linspace(-110, 110, 400_001, dtype=F32)])


@pytest.mark.parametrize("name", ["tanh", "sigmoid", "exp", "relu", "softplus"])
def test_c_kernel_equals_reference_bits(runtime, sweep, name):
    fn = {"tanh": K.tanhf, "sigmoid": K.sigmoidf, "exp": K.expf, "relu": K.relu,
          "softplus": K.softplusf}[name]
    with np.errstate(all="ignore"):
        expected = fn(sweep)
    got = runtime.unary(name, sweep)
    assert np.array_equal(got.view(np.uint32), expected.view(np.uint32))


def test_softplus_threshold_and_clip_bits(runtime, sweep):
    with np.errstate(all="ignore"):
        expected = K.softplusf(sweep, F32(20.0))
    assert np.array_equal(runtime.unary("softplus", sweep, 20.0).view(np.uint32),
                          expected.view(np.uint32))
    assert np.array_equal(runtime.clip(sweep, -10.0, 10.0).view(np.uint32),
                          K.clip(sweep, F32(-10.0), F32(10.0)).view(np.uint32))


def test_dense_bits_and_order(runtime):
    rng = np.random.default_rng(1)
    for k, m in [(18, 64), (64, 64), (64, 4), (37, 70)]:
        x = rng.normal(0, 1, k).astype(F32)
        w_t = rng.normal(0, 1, (k, m)).astype(F32)
        b = rng.normal(0, 1, m).astype(F32)
        assert np.array_equal(runtime.dense(x, w_t, b).view(np.uint32),
                              K.dense(x[None], w_t, b)[0].view(np.uint32))
    # ((0 + 1e8) + 1) - 1e8 is 0 in float32 only in the reference order.
    assert K.dense(np.array([[1e8, 1.0, -1e8]], F32), np.ones((3, 1), F32))[0, 0] == 0.0


def test_sqrt_matches_ieee(runtime, sweep):
    x = np.abs(sweep[:50_000])
    got = np.array([runtime.sqrt(float(v)) for v in x], dtype=F32)
    assert np.array_equal(got.view(np.uint32), np.sqrt(x).view(np.uint32))


@pytest.mark.parametrize("name", sorted(TRUTH))
def test_activation_accuracy_within_budget(name):
    fn, truth, lo, hi = TRUTH[name]
    x = np.linspace(lo, hi, 2_000_001).astype(F32)
    with np.errstate(all="ignore"):
        err = ulp_error(fn(x), truth(x.astype(np.float64)))
    assert err.max() <= ULP_BUDGET, f"{name}: {err.max():.3f} ULP at x={x[err.argmax()]}"


def test_special_values():
    assert K.tanhf(np.array([-0.0], F32)).view(np.uint32)[0] == 0x80000000
    assert K.expf(np.array([0.0, -200.0], F32)).tolist() == [1.0, 0.0]
    assert np.isinf(K.expf(np.array([100.0], F32))[0])
    assert K.sigmoidf(np.array([0.0], F32))[0] == F32(0.5)
    assert K.softplusf(np.array([30.0], F32))[0] == F32(30.0)


def test_dense_small_and_large_batch_paths_agree():
    rng = np.random.default_rng(7)
    w_t = rng.normal(0, 1, (64, 64)).astype(F32)
    x = rng.normal(0, 1, (K.DENSE_SMALL_BATCH + 9, 64)).astype(F32)
    x[0, 0], w_t[0, :] = -0.0, 1.0  # first product -0: the sum starts from +0
    x[0, 1:] = 0.0
    big = K.dense(x, w_t)
    small = np.concatenate([K.dense(x[i:i + 1], w_t) for i in range(len(x))])
    assert np.array_equal(big.view(np.uint32), small.view(np.uint32))
    assert big[0].view(np.uint32).max() == 0  # +0, not -0


# -- kernels of foreign actors ---------------------------------------------------------------

SELU = (F32(1.67326319217681884765625), F32(1.05070102214813232421875))
NEW_UNARY = {  # name: (reference, C parameters, float64 truth, sweep range)
    "leaky_relu": (lambda x: K.leaky_relu(x, F32(0.01)), (0.01,),
                   lambda x: np.where(x < 0, np.float64(F32(0.01)) * x, x), -50.0, 50.0),
    "elu": (lambda x: K.elu(x, F32(1.0)), (1.0,), lambda x: np.where(x > 0, x, np.expm1(x)),
            -40.0, 10.0),
    "selu": (lambda x: K.selu(x, *SELU), SELU,
             lambda x: np.float64(SELU[1]) * np.where(x > 0, x, np.float64(SELU[0]) * np.expm1(x)),
             -40.0, 10.0),
    "hard_sigmoid": (lambda x: K.hard_sigmoid(x, F32(0.2), F32(0.5)), (0.2, 0.5),
                     lambda x: np.clip(np.float64(F32(0.2)) * x + 0.5, 0.0, 1.0), -4.0, 4.0),
    "hard_swish": (K.hard_swish, (), lambda x: x * np.clip(
        np.float64(K.HARD_SWISH_ALPHA) * x + 0.5, 0.0, 1.0), -5.0, 5.0),
    "neg": (K.neg, (), lambda x: -x, -10.0, 10.0),
    "abs": (K.abs_, (), np.abs, -10.0, 10.0),
}


@pytest.mark.parametrize("name", sorted(NEW_UNARY))
def test_new_kernels_c_equals_reference_bits(runtime, sweep, name):
    fn, params, *_ = NEW_UNARY[name]
    with np.errstate(all="ignore"):
        expected = fn(sweep)
    got = runtime.unary(name, sweep, params=params)
    assert np.array_equal(got.view(np.uint32), expected.view(np.uint32))


def dense_grid(lo: float, hi: float) -> np.ndarray:
    """2,000,001 evenly spaced points plus the float32 neighbourhood of the kernels' knees."""
    x = np.linspace(lo, hi, 2_000_001).astype(F32)
    knees = np.array([0.0, -2.5, 2.5, -3.0, 3.0, -0.3465736], F32)
    near = (knees.view(np.int32)[:, None] + np.arange(-2000, 2001)[None, :]).astype(np.int32)
    near = near.reshape(-1).view(F32)
    near = near[np.isfinite(near)]
    return np.concatenate([x, near, -near])


@pytest.mark.parametrize("name", sorted(NEW_UNARY))
def test_new_activations_within_2_ulp(name):
    fn, _, truth, lo, hi = NEW_UNARY[name]
    x = dense_grid(lo, hi)
    x = x[(x >= lo) & (x <= hi)]
    with np.errstate(all="ignore"):
        err = ulp_error(fn(x), truth(x.astype(np.float64)))
    assert err.max() <= ULP_BUDGET, f"{name}: {err.max():.3f} ULP at x={x[err.argmax()]}"


def test_expm1_within_2_ulp():
    x = dense_grid(-40.0, 2.0)
    err = ulp_error(K.expm1f(x), np.expm1(x.astype(np.float64)))
    assert err.max() <= ULP_BUDGET, f"{err.max():.3f} ULP at x={x[err.argmax()]}"


def layer_norm_truth(x, gamma, beta, eps):
    x = x.astype(np.float64)
    m = x.mean(axis=1, keepdims=True)
    v = ((x - m) ** 2).mean(axis=1, keepdims=True)
    return (x - m) / np.sqrt(v + np.float64(eps)) * gamma + (0.0 if beta is None else beta)


def layer_norm_rows(n: int, rows: int, seed: int) -> np.ndarray:
    """Rows of n values at scales 1e-3..1e3 around offsets up to 100x the scale (the mean
    cancels), including constant rows and rows with one outlier."""
    rng = np.random.default_rng(seed)
    scale = 10.0 ** rng.uniform(-3, 3, (rows, 1))
    offset = scale * rng.uniform(-100, 100, (rows, 1))
    x = (offset + scale * rng.normal(0, 1, (rows, n))).astype(F32)
    x[: rows // 50] = x[: rows // 50, :1]
    x[rows // 50: rows // 25, 0] *= F32(1000.0)
    return x


@pytest.mark.parametrize("n", [4, 24, 64])
def test_layer_norm_bits_and_accuracy(runtime, n):
    rng = np.random.default_rng(n)
    x = layer_norm_rows(n, 20_000, n)
    gamma = rng.uniform(0.5, 2.0, n).astype(F32)
    beta = rng.normal(0, 1, n).astype(F32)
    eps = F32(1e-5)
    for b in (None, beta):
        want = K.layer_norm(x, gamma, b, eps)
        assert np.array_equal(runtime.layer_norm(x, gamma, b, eps).view(np.uint32),
                              want.view(np.uint32))
    for b in (None, beta):
        err = ulp_error(K.layer_norm(x, gamma, b, eps), layer_norm_truth(x, gamma, b, eps))
        assert err.max() <= ULP_BUDGET, f"n={n}, beta {b is not None}: {err.max():.3f} ULP"


def test_mul_add_is_rounded_once_near_cancellation():
    x = np.linspace(-2.6, -2.4, 400_001).astype(F32)
    a, b = F32(0.2), F32(0.5)
    err = ulp_error(K.mul_add(a, x, b), np.float64(a) * x.astype(np.float64) + np.float64(b))
    naive = ulp_error(a * x + b, np.float64(a) * x.astype(np.float64) + np.float64(b))
    assert err.max() <= 1.0 and naive.max() > 1000.0  # the plain form fails this test
