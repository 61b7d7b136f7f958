"""Checkpoints: written atomically, loadable with ``torch.load(weights_only=True)``, checked against
the architecture they are loaded into."""
from __future__ import annotations

import json
from pathlib import Path

import torch

from ..atomic import atomic_write
from ..config import ModelConfig, known_keys, model_config


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: the message names the file and the problem."""


def save_checkpoint(path: str | Path, state: dict) -> None:
    """``state``: tensors, state dicts and JSON-able values (the config is stored as JSON text)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = dict(state)
    if "config" in state:
        state["config"] = json.dumps(state["config"])
    atomic_write(path, lambda tmp: torch.save(state, tmp))


def load_checkpoint(path: str | Path) -> dict:
    """A checkpoint on the CPU, loaded with ``weights_only=True`` (config parsed back from JSON)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - torch raises many kinds for a bad file
        raise CheckpointError(f"{path}: not a readable checkpoint ({exc})") from exc
    if not isinstance(state, dict) or "model" not in state or "config" not in state:
        raise CheckpointError(f"{path}: not an sgunet checkpoint (needs 'model' and 'config' entries)")
    state["config"] = json.loads(state["config"])
    return state


def check_same_model(checkpoint: dict, model_cfg: ModelConfig, source: str, purpose: str) -> None:
    """Raise naming the ``model.*`` keys in which ``checkpoint``'s config differs from ``model_cfg``
    (a resume or a warm start needs the very model; ``purpose`` ends the message). Keys a
    checkpoint did not record count with their defaults."""
    own = model_config(known_keys(checkpoint["config"])["model"]).architecture()
    here = model_config(model_cfg).architecture()
    differ = sorted(k for k in set(here) | set(own) if here.get(k) != own.get(k))
    if differ:
        detail = ", ".join(f"model.{k} {own.get(k)!r} in the checkpoint, {here.get(k)!r} here" for k in differ)
        raise CheckpointError(f"{source}: trained with another model config ({detail}); {purpose}")


def check_compatible(module: torch.nn.Module, state_dict: dict, source: str) -> None:
    """Raise naming every missing, unexpected or differently shaped tensor."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state_dict))
    unexpected = sorted(set(state_dict) - set(own))
    shapes = sorted(k for k in set(own) & set(state_dict) if tuple(own[k].shape) != tuple(state_dict[k].shape))
    if missing or unexpected or shapes:
        lines = [f"{source}: checkpoint does not match this architecture"]
        if missing:
            lines.append(f"  missing tensors ({len(missing)}): {', '.join(missing[:8])}{' ...' if len(missing) > 8 else ''}")
        if unexpected:
            lines.append(f"  unexpected tensors ({len(unexpected)}): {', '.join(unexpected[:8])}"
                         f"{' ...' if len(unexpected) > 8 else ''}")
        for k in shapes[:8]:
            lines.append(f"  {k}: checkpoint {tuple(state_dict[k].shape)} vs model {tuple(own[k].shape)}")
        raise CheckpointError("\n".join(lines))
