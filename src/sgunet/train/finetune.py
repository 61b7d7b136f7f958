"""Fine-tuning: initialise from a pre-trained checkpoint by a transfer mapping, add L2-SP."""
from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from ..config import resolve_named
from ..transfer.mapping import transfer_weights
from ..transfer.regularization import L2SP
from .checkpoint import load_checkpoint

PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"


def resolve_pretrained(name_or_path: str) -> Path:
    """A checkpoint path, or the name of a checkpoint shipped in ``sgunet/pretrained``."""
    return resolve_named(name_or_path, PRETRAINED_DIR, ".pt", "pre-trained checkpoint")


def model_state(checkpoint: dict) -> dict:
    """The network's own tensors (without normalisers) of a simulator checkpoint."""
    return {k[len("model."):]: v for k, v in checkpoint["model"].items() if k.startswith("model.")}


def make_prepare(pretrained: str, mapping: str, l2sp: float = 0.0, keep_io: bool = False) -> Callable:
    """``prepare`` hook for :func:`sgunet.train.loop.train`."""
    path = resolve_pretrained(pretrained)
    ckpt = load_checkpoint(path)

    def prepare(simulator):
        report = transfer_weights(model_state(ckpt), ckpt["config"]["model"], simulator.model, mapping, keep_io)
        transferred = [n for n, r in report.items() if r["init"] != "random"]
        regularizer = L2SP(simulator.model, transferred, l2sp) if l2sp > 0 else None
        return regularizer, {"pretrained": str(path), "mapping": mapping, "l2sp": l2sp, "tensors": report}

    return prepare
