"""Checkpoint -> ONNX: the deployed function (normalise, clip, actor, Beta mean, PWM) as one graph.

The graph takes `obs` float32[N, 18] (N dynamic) and returns `pwm` float32[N, 4]. Metadata
properties record the observation layout and its hash, the reward, seed, training steps, the
checkpoint's SHA-256 and the project version. The file is built in memory and written
atomically, weights embedded (no external data), so a failed export leaves nothing behind.
"""

from __future__ import annotations

import json
import logging
import tempfile
import warnings
from pathlib import Path

import onnx
import torch

from quadpilot.sim.contract import contract_hash, contract_table
from quadpilot.base.artifacts import atomic_write_bytes, file_sha256, package_version
from quadpilot.export.onnx_options import (DEFAULT_OPSET, EXPORTERS, INPUT_NAME, OUTPUT_NAME,
                                          check_opset)
from quadpilot.train.checkpoint import check_parameters, deployed_policy, load_checkpoint


def _torch_export(policy: torch.nn.Module, obs_dim: int, exporter: str, opset: int,
                  folder: Path) -> onnx.ModelProto:
    """Run torch.onnx.export into a scratch folder and read the model back (with its data)."""
    path = folder / "policy.onnx"
    example = (torch.zeros(2, obs_dim),)
    common = dict(input_names=[INPUT_NAME], output_names=[OUTPUT_NAME], opset_version=opset)
    # torch's exporter logs a warning per missing optional op library (torchvision...): not ours.
    torch_onnx_log = logging.getLogger("torch.onnx")
    level = torch_onnx_log.level
    torch_onnx_log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if exporter == "dynamo":
                torch.onnx.export(policy, example, str(path), dynamo=True, verbose=False,
                                  dynamic_shapes={"obs": {0: torch.export.Dim("batch")}}, **common)
            else:
                torch.onnx.export(
                    policy, example, str(path), dynamo=False,
                    dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}}, **common
                )
    finally:
        torch_onnx_log.setLevel(level)
    return onnx.load(str(path), load_external_data=True)


def export_metadata(ckpt: dict, checkpoint_path) -> dict[str, str]:
    from quadpilot.train.checkpoint import checkpoint_airframe
    layout = ckpt.get("observation", "base")
    airframe = checkpoint_airframe(ckpt)
    return {
        "observation": layout,
        "observation_layout": json.dumps(contract_table(layout, airframe=airframe),
                                         sort_keys=True),
        "contract_hash": contract_hash(layout, airframe=airframe),
        "airframe": airframe.name,
        "airframe_digest": airframe.digest(),
        "reward": str(ckpt.get("reward", "unknown")),
        "seed": str(ckpt.get("seed", "unknown")),
        "training_steps": str(ckpt.get("env_steps", "unknown")),
        "checkpoint_sha256": file_sha256(checkpoint_path), "quadpilot_version": package_version(),
        "obs_clip": repr(float(ckpt["obs_norm"]["clip"]))
    }


def build_onnx(checkpoint_path, *, exporter: str = "dynamo", opset: int = DEFAULT_OPSET,
               external_data: bool = False) -> dict[str, bytes]:
    """{file name: bytes} of the exported model: policy.onnx, plus policy.onnx.data when
    external_data is asked for (the layout the dynamo exporter writes for big models)."""
    ckpt = load_checkpoint(checkpoint_path)
    check_parameters(ckpt, checkpoint_path)
    return module_to_onnx(deployed_policy(ckpt), export_metadata(ckpt, checkpoint_path),
                          exporter=exporter, opset=opset, external_data=external_data)


def module_to_onnx(module: torch.nn.Module, metadata: dict[str, str], *, exporter: str,
                   opset: int, external_data: bool = False) -> dict[str, bytes]:
    """Any obs -> pwm module as ONNX bytes with the given metadata (see build_onnx)."""
    if exporter not in EXPORTERS:
        raise ValueError(f"exporter must be one of {EXPORTERS}, not {exporter!r}")
    check_opset(opset)
    with tempfile.TemporaryDirectory(prefix="qp-onnx-") as tmp:
        obs_dim = sum(f["size"] for f in json.loads(metadata["observation_layout"])["observation"])
        model = _torch_export(module.eval(), obs_dim, exporter, opset, Path(tmp))
        for key, value in metadata.items():
            model.metadata_props.add(key=key, value=value)
        onnx.checker.check_model(model)
        if not external_data:
            return {"": model.SerializeToString()}
        onnx.save(model, str(Path(tmp) / "m.onnx"), save_as_external_data=True,
                  all_tensors_to_one_file=True, location="DATA", size_threshold=0)
        return {"": (Path(tmp) / "m.onnx").read_bytes(), "DATA": (Path(tmp) / "DATA").read_bytes()}


def write_onnx_files(files: dict[str, bytes], out_path) -> list[Path]:
    """Write build_onnx/module_to_onnx output atomically; the data file is OUT.data."""
    out_path = Path(out_path)
    data_name = out_path.name + ".data"
    written = []
    if "DATA" in files:
        model = onnx.load_from_string(files[""])
        for t in model.graph.initializer:
            for entry in t.external_data:
                if entry.key == "location":
                    entry.value = data_name
        atomic_write_bytes(out_path.with_name(data_name), files["DATA"])
        written.append(out_path.with_name(data_name))
        files = {"": model.SerializeToString()}
    atomic_write_bytes(out_path, files[""])
    return [out_path] + written


def export_onnx(checkpoint_path, out_path, *, exporter: str = "dynamo", opset: int = DEFAULT_OPSET,
                external_data: bool = False) -> list[Path]:
    """Write the ONNX file (and its external data file, if asked); returns the paths."""
    files = build_onnx(checkpoint_path, exporter=exporter, opset=opset, external_data=external_data)
    return write_onnx_files(files, out_path)
