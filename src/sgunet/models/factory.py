"""Models from the ``model`` section of a config; parameter counts and receptive fields."""
from __future__ import annotations

import math

import torch

from ..config import ModelConfig, RunConfig, model_config
from ..graph.features import feature_sizes
from .mgn import MeshGraphNet
from .sgunet import SguNet


def input_sizes(cfg: ModelConfig | dict) -> dict:
    """Raw feature widths of a model config's inputs (:func:`~sgunet.graph.features.feature_sizes`):
    optional ``history`` (the last step's motion), ``edge_strain`` (x_ij^t - x_ij^0) and
    ``edge_lookahead`` (the edge after the prescribed step)."""
    cfg = model_config(cfg)
    return feature_sizes(cfg.dim, history=cfg.history, edge_strain=cfg.edge_strain, edge_lookahead=cfg.edge_lookahead)


def build_model(cfg: ModelConfig | dict) -> SguNet | MeshGraphNet:
    """cfg: {type: sgunet|mgn, dim, latent, hidden_layers, encoder_steps, gunet_steps + ratios | processor_steps},
    the optional inputs of :func:`input_sizes` and ``output_smoothing`` (passes over the decoded field)."""
    cfg = model_config(cfg)
    if cfg.output_smoothing < 0:
        raise ValueError(f"model.output_smoothing must be >= 0 (passes), got {cfg.output_smoothing}")
    common = dict(dim=cfg.dim, latent=cfg.latent, encoder_steps=cfg.encoder_steps, hidden_layers=cfg.hidden_layers,
                  sizes=input_sizes(cfg), output_smoothing=cfg.output_smoothing)
    if cfg.type == "sgunet":
        if any(r < 1 for r in cfg.ratios):
            raise ValueError(f"model.ratios must be >= 1, got {list(cfg.ratios)}")
        return SguNet(gunet_steps=cfg.gunet_steps, ratios=list(cfg.ratios), **common)
    return MeshGraphNet(processor_steps=cfg.processor_steps, **common)


def receptive_field(cfg: ModelConfig | dict) -> int:
    """Mesh receptive field (appendix B.3): MGN m_enc + m_proc; SguNet
    m_enc + (m_GU + 1)(prod p_i + 1) - 2."""
    cfg = model_config(cfg)
    if cfg.type == "mgn":
        return cfg.encoder_steps + cfg.processor_steps
    return cfg.encoder_steps + (cfg.gunet_steps + 1) * (math.prod(cfg.ratios) + 1) - 2


def parameter_count(model: torch.nn.Module) -> int:
    """Number of trainable numbers of a model."""
    return sum(p.numel() for p in model.parameters())


def message_passing_steps(cfg: ModelConfig | dict) -> int:
    """Graph-Net blocks a signal passes through from encoder to decoder (Table 1's "MP steps")."""
    cfg = model_config(cfg)
    return cfg.encoder_steps + (cfg.processor_steps if cfg.type == "mgn" else cfg.gunet_steps * (2 * len(cfg.ratios) + 1))


def model_summary(cfg: RunConfig) -> dict:
    """What ``sgunet info`` prints: parameter count, receptive field and message-passing steps of a
    config's model, beside its Table 1 row's."""
    m = cfg.model
    return {"name": cfg.name, "model": m.type, "parameters": parameter_count(build_model(m)),
            "receptive_field": receptive_field(m), "message_passing_steps": message_passing_steps(m),
            "paper_parameters": cfg.paper.table1_parameters, "paper_receptive_field": cfg.paper.table1_receptive_field,
            "batch_size": cfg.train.batch_size}
