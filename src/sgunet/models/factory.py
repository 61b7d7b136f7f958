"""Models from the ``model`` section of a config; parameter counts and receptive fields."""
from __future__ import annotations

import math

import torch

from .heterogeneous import feature_sizes
from .mgn import MeshGraphNet
from .sgunet import SguNet

MODEL_KEYS = {"sgunet": {"type", "dim", "latent", "hidden_layers", "encoder_steps", "gunet_steps", "ratios"},
              "mgn": {"type", "dim", "latent", "hidden_layers", "encoder_steps", "processor_steps"}}


def input_sizes(cfg: dict) -> dict:
    """Raw feature widths of a model config's inputs (:func:`~sgunet.models.heterogeneous.feature_sizes`):
    optional ``history`` (the last step's motion, see ``sgunet.graph.hetero``), ``edge_strain``
    (x_ij^t - x_ij^0, ``sgunet.graph.hetero.edge_strain``) and ``edge_lookahead`` (the edge after
    the prescribed step, ``sgunet.graph.builder.edge_lookahead``)."""
    return feature_sizes(int(cfg["dim"]), history=bool(cfg.get("history", False)),
                         edge_strain=bool(cfg.get("edge_strain", False)),
                         edge_lookahead=bool(cfg.get("edge_lookahead", False)))


def build_model(cfg: dict) -> SguNet | MeshGraphNet:
    """cfg: {type: sgunet|mgn, dim, latent, hidden_layers, encoder_steps, gunet_steps + ratios | processor_steps},
    and the optional inputs of :func:`input_sizes`."""
    kind = cfg.get("type")
    if kind not in MODEL_KEYS:
        raise ValueError(f"model.type must be 'sgunet' or 'mgn', got {kind!r}")
    missing = MODEL_KEYS[kind] - set(cfg)
    if missing:
        raise ValueError(f"model config lacks {sorted(missing)} for type '{kind}'")
    common = dict(dim=cfg["dim"], latent=cfg["latent"], encoder_steps=cfg["encoder_steps"],
                  hidden_layers=cfg["hidden_layers"], sizes=input_sizes(cfg))
    if kind == "sgunet":
        ratios = [int(r) for r in cfg["ratios"]]
        if any(r < 1 for r in ratios):
            raise ValueError(f"model.ratios must be >= 1, got {ratios}")
        return SguNet(gunet_steps=cfg["gunet_steps"], ratios=ratios, **common)
    return MeshGraphNet(processor_steps=cfg["processor_steps"], **common)


def receptive_field(cfg: dict) -> int:
    """Mesh receptive field (appendix B.3): MGN m_enc + m_proc; SguNet
    m_enc + (m_GU + 1)(prod p_i + 1) - 2."""
    if cfg["type"] == "mgn":
        return cfg["encoder_steps"] + cfg["processor_steps"]
    return cfg["encoder_steps"] + (cfg["gunet_steps"] + 1) * (math.prod(cfg["ratios"]) + 1) - 2


def parameter_count(model: torch.nn.Module) -> int:
    """Number of trainable numbers of a model."""
    return sum(p.numel() for p in model.parameters())


def message_passing_steps(cfg: dict) -> int:
    """Graph-Net blocks a signal passes through from encoder to decoder (Table 1's "MP steps")."""
    return cfg["encoder_steps"] + (cfg["processor_steps"] if cfg["type"] == "mgn"
                                   else cfg["gunet_steps"] * (2 * len(cfg["ratios"]) + 1))
