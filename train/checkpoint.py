"""Self-contained checkpoints: weights, normaliser, config, seed, contract hash, provenance.

Written atomically (temp file in the same folder, fsync, rename). Loading validates the format
and the observation contract and raises `CheckpointError` with one readable line.
"""

from __future__ import annotations

import io
import math
import pickle
import re
import zipfile
from pathlib import Path

import numpy as np
import torch
from torch.torch_version import TorchVersion

from quadpilot.base.artifacts import atomic_write_bytes, provenance
from quadpilot.base.budget import BudgetError, check_bytes
from quadpilot.base.schema import Doc, SchemaError, describe
from quadpilot.sim.airframe import Airframe, AirframeError, as_airframe, default_airframe
from quadpilot.sim.constants import CONTROL_HZ
from quadpilot.sim.contract import (
    ACT_DIM, ContractMismatch, check_contract, contract_hash, contract_table, obs_dim
)
from quadpilot.train.policy import ACTIVATIONS, BetaActor, DeployedPolicy, RunningNorm

FORMAT = "quadpilot-checkpoint/1"


class CheckpointError(ValueError):
    """A checkpoint cannot be used (missing, corrupt, truncated, or for another layout)."""


def save_checkpoint(path, *, actor: BetaActor, norm: RunningNorm, extra: dict,
                    layout: str = "base") -> None:
    """Write `extra` (config, seed, optimiser state, counters...) with the policy, stamped with
    the contract of its layout at the control rate of its task."""
    control_hz = (extra.get("task") or {}).get("control_hz", CONTROL_HZ)
    airframe = checkpoint_airframe(extra)
    if actor.body[0].in_features != obs_dim(layout):
        raise ValueError(
            f"actor takes {actor.body[0].in_features} inputs, "
            f"layout {layout!r} has {obs_dim(layout)}"
        )
    payload = {
        "format": FORMAT,
        "observation": layout,
        "contract_hash": contract_hash(layout, control_hz, airframe),
        "contract": contract_table(layout, control_hz, airframe),
        "actor_arch": {
            "obs_dim": obs_dim(layout), "act_dim": ACT_DIM, "hidden": list(actor_hidden(actor)),
            "activation": actor_activation(actor)
        },
        "actor": actor.state_dict(),
        "obs_norm": norm.state_dict(),
        "provenance": provenance(),
        **extra,
    }
    buf = io.BytesIO()
    torch.save(payload, buf)
    atomic_write_bytes(path, buf.getvalue())


def checkpoint_airframe(ckpt: dict) -> Airframe:
    """The airframe a checkpoint's task was trained on (checkpoints made before airframes were
    data hold none: ardrone2)."""
    recorded = ((ckpt.get("task") or {}).get("vehicle") or {}).get("airframe")
    return default_airframe() if recorded is None else as_airframe(recorded)


def actor_hidden(actor: BetaActor) -> tuple[int, ...]:
    return tuple(m.out_features for m in actor.body if isinstance(m, torch.nn.Linear))


def actor_activation(actor: BetaActor) -> str:
    return "relu" if any(isinstance(m, torch.nn.ReLU) for m in actor.body) else "tanh"


def _check_zip(path: Path) -> None:
    """A checkpoint is a zip archive (torch.save's format); its members' declared sizes are
    counted against the memory budget before any is inflated (torch allocates what a member
    declares)."""
    try:
        with zipfile.ZipFile(path) as archive:
            declared = sum(info.file_size for info in archive.infolist())
    except (zipfile.BadZipFile, OSError, ValueError, EOFError):
        raise CheckpointError(f"checkpoint {str(path)!r} is corrupt or truncated (not a zip "
                              "archive)") from None
    try:
        check_bytes(f"checkpoint {str(path)!r} (its zip members, inflated)", declared)
    except BudgetError as exc:
        raise CheckpointError(str(exc)) from None


def load_checkpoint(path, *, resumable: bool = False) -> dict:
    """The checkpoint's dict, its structure checked (and, with `resumable`, what `train
    --resume` restores); CheckpointError with one line naming the key otherwise."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {str(path)!r} does not exist")
    _check_zip(path)
    try:
        # Data only: the restricted unpickler builds tensors and plain containers and refuses
        # every other global, so a hostile file cannot run code. TorchVersion (a str) is allowed
        # because checkpoints before 0.2 recorded torch.__version__ as one.
        with torch.serialization.safe_globals([TorchVersion]):
            ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        found = re.search(r"GLOBAL ([\w.]+)", str(exc))
        what = f"it references {found.group(1)}" if found else "it is not plain data"
        raise CheckpointError(
            f"checkpoint {str(path)!r} refused without running it: {what}, and "
            f"a checkpoint holds only tensors and plain values"
        ) from None
    except Exception as exc:  # torch raises many types for truncated/corrupt zips
        raise CheckpointError(
            f"checkpoint {str(path)!r} is corrupt or truncated ({type(exc).__name__})"
        ) from None
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{str(path)!r} is not a {FORMAT} file")
    doc = Doc(ckpt, f"checkpoint {str(path)!r}")
    try:
        ckpt["observation"] = check_contract(doc["contract_hash"].text(), doc.file,
                                             airframe=checkpoint_airframe(ckpt))
        _check_policy(doc)
        if resumable:
            _check_resumable(doc)
    except (ContractMismatch, AirframeError) as exc:
        raise CheckpointError(str(exc)) from None
    except (SchemaError, BudgetError) as exc:
        raise CheckpointError(str(exc)) from None
    return ckpt


def _check_policy(doc: Doc) -> None:
    """The keys the deployed policy is built from, and the actor's size within the budget
    (checked before torch allocates it)."""
    arch = doc["actor_arch"]
    n_in = arch["obs_dim"].integer(minimum=1)
    n_out = arch["act_dim"].integer(minimum=1)
    hidden = [h.integer(minimum=1) for h in arch["hidden"].elements()]
    if not hidden:
        raise arch["hidden"].fail("must list at least one layer width")
    arch["activation"].choice(tuple(ACTIVATIONS))
    widths = [n_in, *hidden]
    heads = 2 * (hidden[-1] + 1) * n_out   # the alpha and beta heads
    parameters = sum((a + 1) * b for a, b in zip(widths, widths[1:])) + heads
    check_bytes(f"{doc.file}: the actor of actor_arch.hidden {hidden} ({parameters} parameters)",
                4 * parameters)
    for _, tensor in doc["actor"].items():
        if not isinstance(tensor.value, torch.Tensor):
            raise tensor.fail(f"must be a tensor, not {describe(tensor.value)}")
    norm = doc["obs_norm"]
    for key in ("mean", "var"):
        for value in norm[key].elements(n_in):
            value.number(finite=False)
    norm["count"].number(finite=False)
    norm["clip"].number(finite=False)


RESUMED = {"config": "table", "task": "table", "critic": "table", "actor_opt": "table",
           "critic_opt": "table", "metrics": "list", "recent_returns": "list",
           "recent_lengths": "list", "seed": "integer", "env_steps": "integer",
           "updates": "integer", "wall_s": "number"}
"""What `train --resume` restores, besides the policy, and the kind of each."""


def _check_resumable(doc: Doc) -> None:
    for key, kind in RESUMED.items():
        entry = doc[key]
        {"table": entry.table, "list": entry.array, "integer": entry.integer,
         "number": entry.number}[kind]()
    for row in doc["metrics"].elements():
        row.table()
    doc["task"]["vehicle"].table()
    if not isinstance(doc["torch_rng"].value, torch.Tensor):
        raise doc["torch_rng"].fail(f"must be a tensor, not {describe(doc['torch_rng'].value)}")


def check_parameters(ckpt: dict, path) -> None:
    """Refuse a policy whose parameters are not finite or impossible (a negative normaliser
    variance), with one line: what `export c` refuses in the ONNX file, refused here first."""
    where = f"checkpoint {str(path)!r}"
    for name, tensor in ckpt["actor"].items():
        if not bool(torch.isfinite(tensor).all()):
            raise CheckpointError(f"{where}: actor weight {name!r} holds non-finite values")
    norm = ckpt["obs_norm"]
    for key in ("mean", "var"):
        if not np.all(np.isfinite(np.asarray(norm[key], np.float64))):
            raise CheckpointError(f"{where}: obs_norm.{key} holds non-finite values")
    if np.any(np.asarray(norm["var"], np.float64) < 0):
        raise CheckpointError(f"{where}: obs_norm.var holds negative variances")
    if not (math.isfinite(norm["clip"]) and norm["clip"] > 0):
        raise CheckpointError(f"{where}: obs_norm.clip {norm['clip']!r} is not a number > 0")


def actor_from_checkpoint(ckpt: dict) -> BetaActor:
    arch = ckpt["actor_arch"]
    actor = BetaActor(arch["obs_dim"], arch["act_dim"], tuple(arch["hidden"]), arch["activation"])
    actor.load_state_dict(ckpt["actor"])
    actor.eval()
    return actor


def deployed_policy(ckpt: dict) -> DeployedPolicy:
    """The deterministic PWM policy of a loaded checkpoint, in float32."""
    return DeployedPolicy(
        actor_from_checkpoint(ckpt), RunningNorm.from_state(ckpt["obs_norm"])
    ).eval()


def random_checkpoint(path, *, seed: int = 0, hidden=(64, 64), activation: str = "tanh",
                      layout: str = "base") -> None:
    """A checkpoint with random weights and a plausible normaliser (for export tests)."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    dim = obs_dim(layout)
    actor = BetaActor(dim, ACT_DIM, hidden, activation)
    norm = RunningNorm(dim)
    norm.mean = rng.normal(0, 0.3, dim)
    norm.var = rng.uniform(0.05, 2.0, dim)
    norm.count = 1e5
    save_checkpoint(path, actor=actor, norm=norm, layout=layout,
                    extra={"seed": seed, "reward": "rp", "env_steps": 0, "random_weights": True})
