"""Checkpoint -> ONNX: one graph, checker-clean, metadata, dynamic batch, ORT == PyTorch."""

import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import torch

from quadpilot.export.flight_states import recorded_observations
from quadpilot.export.onnx_export import export_onnx
from quadpilot.sim.contract import INTEGRAL_LIMIT_M_S, contract_hash, obs_dim
from quadpilot.base.resources import shipped_policy
from quadpilot.base.artifacts import file_sha256
from quadpilot.train.checkpoint import deployed_policy, load_checkpoint, random_checkpoint

# float32 noise floor: PyTorch and onnxruntime are each ~9e-6 from the float64 value of the
# same graph (different summation orders and activation kernels), so they differ by up to
# ~3 ULP of full-scale PWM (1.5e-5 on random weights, 2.3e-5 on the shipped policy). The
# issue's 1e-5 is 1.3 ULP at 100: below that floor. Bound: 4 ULP of 100.
ORT_TORCH_TOL = 4 * float(np.spacing(np.float32(100.0)))


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    path = tmp_path_factory.mktemp("ckpt") / "policy.pt"
    random_checkpoint(path, seed=3)
    return path


@pytest.fixture(scope="module")
def observations():
    rng = np.random.default_rng(0)
    return np.concatenate([rng.uniform(-4, 4, (5000, 18)).astype(np.float32),
                           recorded_observations(5000, 0)])


@pytest.mark.parametrize("exporter,opset", [("dynamo", 18), ("torchscript", 17), ("dynamo", 20)])
def test_onnx_matches_torch_and_metadata(ckpt, observations, tmp_path, exporter, opset):
    out = tmp_path / "policy.onnx"
    assert export_onnx(ckpt, out, exporter=exporter, opset=opset) == [out]
    model = onnx.load(out)
    onnx.checker.check_model(model, full_check=True)
    meta = {p.key: p.value for p in model.metadata_props}
    assert meta["contract_hash"] == contract_hash()
    assert json.loads(meta["observation_layout"])["observation"][0]["name"] == "pos_error"
    assert meta["checkpoint_sha256"] == file_sha256(ckpt)
    assert meta["reward"] == "rp" and meta["seed"] == "3" and meta["training_steps"] == "0"
    assert meta["quadpilot_version"]
    (inp,), (outp,) = model.graph.input, model.graph.output
    assert inp.name == "obs" and outp.name == "pwm"
    assert inp.type.tensor_type.shape.dim[0].dim_param  # dynamic batch
    assert [d.dim_value for d in inp.type.tensor_type.shape.dim][1:] == [18]
    session = ort.InferenceSession(str(out))
    got = session.run(None, {"obs": observations})[0]
    with torch.no_grad():
        want = deployed_policy(load_checkpoint(ckpt))(torch.from_numpy(observations)).numpy()
    assert got.shape == (len(observations), 4) and got.dtype == np.float32
    assert np.abs(got - want).max() <= ORT_TORCH_TOL
    assert got.min() >= 0.0 and got.max() <= 100.0
    assert session.run(None, {"obs": observations[:1]})[0].shape == (1, 4)


def test_external_data_export_is_loadable(ckpt, tmp_path):
    paths = export_onnx(ckpt, tmp_path / "p.onnx", external_data=True)
    assert [p.name for p in paths] == ["p.onnx", "p.onnx.data"]
    weights = onnx.load(paths[0], load_external_data=False).graph.initializer
    assert all(t.data_location == onnx.TensorProto.EXTERNAL for t in weights)
    assert paths[1].stat().st_size >= 4 * (18 * 64 + 64 * 64 + 2 * 64 * 4)
    x = np.zeros((3, 18), np.float32)
    assert ort.InferenceSession(str(paths[0])).run(None, {"obs": x})[0].shape == (3, 4)


def test_bad_checkpoint_writes_nothing(tmp_path):
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError):
        export_onnx(bad, tmp_path / "p.onnx")
    assert not (tmp_path / "p.onnx").exists()


def test_shipped_policy_onnx_matches_torch(observations, tmp_path):
    shipped = shipped_policy()
    if not shipped.is_file():
        pytest.skip(f"no shipped policy at {shipped}")
    ck = load_checkpoint(shipped)
    extra = obs_dim(ck["observation"]) - observations.shape[1]  # the integral, within its clamp
    rng = np.random.default_rng(1)
    x = np.concatenate(
        [
            observations,
            rng.uniform(-INTEGRAL_LIMIT_M_S, INTEGRAL_LIMIT_M_S, (len(observations), extra)).astype(
                np.float32
            ),
        ],
        axis=1,
    )
    out = export_onnx(shipped, tmp_path / "policy.onnx")[0]
    got = ort.InferenceSession(str(out)).run(None, {"obs": x})[0]
    with torch.no_grad():
        want = deployed_policy(ck)(torch.from_numpy(x)).numpy()
    assert np.abs(got - want).max() <= ORT_TORCH_TOL


def test_recorded_flight_states_are_real_flights():
    """Both recording controllers fly every chapter-5 scenario for its whole length (a PWM /
    action mix-up once made each "recorded flight" a 15-step full-throttle climb)."""
    from quadpilot.export.flight_states import chapter5_flights
    flights = chapter5_flights()
    assert len(flights) == 18
    for key, trace in flights.items():
        assert trace.steps == 250 and not trace.terminated, key
        assert 20.0 < float(np.median(trace.pwm)) < 80.0, key  # flying, not saturated
    rec = recorded_observations(5000, 0)
    assert rec.shape == (5000, 18) and np.abs(rec[:, 0:3]).max() < 3.2
