"""Fine-tuning: initialise from a pre-trained checkpoint by a transfer mapping, add L2-SP."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..config import ModelConfig, known_keys, model_config
from ..simulate.checkpoint import check_compatible, check_same_model, load_checkpoint
from ..simulate.shipped import resolve_checkpoint
from ..transfer.mapping import transfer_weights
from ..transfer.regularization import L2SP


def model_state(checkpoint: dict) -> dict:
    """The network's own tensors (without normalisers) of a simulator checkpoint."""
    return {k[len("model."):]: v for k, v in checkpoint["model"].items() if k.startswith("model.")}


def make_prepare(pretrained: str | Path, mapping: str, l2sp: float = 0.0, keep_io: bool = False) -> Callable:
    """``prepare`` hook for :func:`sgunet.train.loop.train`: ``pretrained`` (a run folder's best
    checkpoint, a ``.pt`` file or a shipped name) mapped onto the new model, L2-SP towards it."""
    path = resolve_checkpoint(pretrained)
    ckpt = load_checkpoint(path)
    pretrained_model = model_config(known_keys(ckpt["config"])["model"])

    def prepare(simulator):
        report = transfer_weights(model_state(ckpt), pretrained_model, simulator.model, mapping, keep_io)
        transferred = [n for n, r in report.items() if r["init"] != "random"]
        regularizer = L2SP(simulator.model, transferred, l2sp) if l2sp > 0 else None
        # the source as given (a shipped name, a run folder), not where this machine keeps its file
        return regularizer, {"transfer": {"pretrained": str(pretrained), "mapping": mapping, "l2sp": l2sp,
                                          "tensors": report}}

    return prepare


def make_warm_start(path: str | Path, model_cfg: ModelConfig) -> Callable:
    """``prepare`` hook that starts a run from the weights and normalisers of a checkpoint of the
    same model (a new recipe continuing a trained model: new optimiser, LR schedule and step
    count; the normalisers keep accumulating from the checkpoint's statistics). Unlike fine-tuning
    nothing is re-initialised, so the first step already predicts as the checkpoint did."""
    path = resolve_checkpoint(path, "last")
    ckpt = load_checkpoint(path)
    check_same_model(ckpt, model_cfg, str(path), "a warm start needs the same model (transfer to another one with sgunet finetune)")

    def prepare(simulator):
        check_compatible(simulator, ckpt["model"], str(path))
        simulator.load_state_dict(ckpt["model"])
        return None, {"warm_start": {"checkpoint": str(path), "step": int(ckpt["step"])}}

    return prepare
