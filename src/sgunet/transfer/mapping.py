"""Parameter sharing between a pre-trained and a fine-tuned model (section 3.4, appendix B.2).

Index maps (0-based): ``uniform_map(n_pt, n_ft)[i]`` lists the pre-trained indices whose mean
initialises fine-tuned index i; ``first_n_map(n_pt, n_ft)[i]`` is i or None (random init).
Applied hierarchically: GUnet stages first (g2), then within each mapped stage the Graph-Net
blocks of its Processors (g1); encoder Processors and the bottom Processor with g1 alone.
"""
from __future__ import annotations

import math

import torch

from ..config import ModelConfig, model_config
from ..models.mgn import MeshGraphNet
from ..models.sgunet import SguNet


class TransferError(ValueError):
    """Two models whose weights cannot be mapped onto each other (the message says which tensor)."""


def uniform_map(n_pt: int, n_ft: int) -> list[list[int]]:
    """The Uniform rule: repeat (n_pt < n_ft), average consecutive groups (n_pt > n_ft), or copy."""
    if n_pt < 1 or n_ft < 1:
        raise ValueError(f"uniform_map needs n_pt, n_ft >= 1, got {n_pt}, {n_ft}")
    if n_pt == n_ft:
        return [[i] for i in range(n_ft)]
    if n_pt < n_ft:
        up = math.ceil(n_ft / n_pt)
        return [[i // up] for i in range(n_ft)]
    down, r = n_pt // n_ft, n_pt % n_ft
    out = []
    for i in range(n_ft):
        start = (down + 1) * i if i < r else down * i + r
        length = down + 1 if i < r else down
        out.append(list(range(start, start + length)))
    return out


def first_n_map(n_pt: int, n_ft: int) -> list[int | None]:
    """The First-N rule: the first min(n_pt, n_ft) indices are copied, the rest stay random."""
    if n_pt < 1 or n_ft < 1:
        raise ValueError(f"first_n_map needs n_pt, n_ft >= 1, got {n_pt}, {n_ft}")
    return [i if i < n_pt else None for i in range(n_ft)]


MAPPINGS = {"uniform": lambda a, b: uniform_map(a, b),
            "first-n": lambda a, b: [None if j is None else [j] for j in first_n_map(a, b)]}


def _index_map(mapping: str, n_pt: int, n_ft: int) -> list[list[int] | None]:
    if mapping not in MAPPINGS:
        raise TransferError(f"unknown mapping '{mapping}' (choose {' or '.join(MAPPINGS)})")
    return MAPPINGS[mapping](n_pt, n_ft)


def _num_blocks(state: dict, prefix: str) -> int:
    idx = {int(k[len(prefix):].split(".")[0]) for k in state if k.startswith(prefix)}
    return max(idx) + 1 if idx else 0


def _block_sources(mapping, pt_state, pt_prefix_groups: list[str], ft_blocks: int):
    """For each fine-tuned block: list of pre-trained block prefixes whose mean it gets, or None.

    ``pt_prefix_groups``: processors (``'...blocks.'`` prefixes) already chosen by the stage map;
    the result is the mean over those processors of their g1-aligned blocks."""
    sources = [[] for _ in range(ft_blocks)]
    for prefix in pt_prefix_groups:
        g1 = _index_map(mapping, _num_blocks(pt_state, prefix), ft_blocks)
        for j, src in enumerate(g1):
            if src is None:
                sources[j] = None
            elif sources[j] is not None:
                sources[j].append([f"{prefix}{b}." for b in src])
    return sources


def _model_type(model) -> str:
    if isinstance(model, SguNet):
        return "sgunet"
    if isinstance(model, MeshGraphNet):
        return "mgn"
    raise TransferError(f"cannot transfer into a {type(model).__name__}: only SguNet and MeshGraphNet")


def _check_transferable(pt_cfg: ModelConfig, model: torch.nn.Module, mapping: str, keep_io: bool) -> str:
    """The fine-tuned model's type, after checking that ``pt_cfg``'s model can be mapped onto it."""
    _index_map(mapping, 1, 1)
    ft_type = _model_type(model)
    if pt_cfg.type != ft_type:
        raise TransferError(f"cannot map a pre-trained {pt_cfg.type} onto a {ft_type}: their processors differ "
                            f"(transfer SguNet->SguNet or MGN->MGN)")
    if pt_cfg.latent != model.latent:
        raise TransferError(f"latent sizes differ: pre-trained {pt_cfg.latent}, fine-tuned {model.latent}; "
                            f"Graph-Net block weights cannot be mapped")
    if pt_cfg.dim != model.dim and keep_io:
        raise TransferError(f"keep_io needs the same dimension (pre-trained {pt_cfg.dim}D, now {model.dim}D)")
    return ft_type


def _block_plan(pt_state: dict, model: torch.nn.Module, ft_type: str, mapping: str) -> dict:
    """{fine-tuned block prefix: per stage, the pre-trained block prefixes it averages (None: random)}."""
    ft_state = model.state_dict()
    plan = {}

    def plan_processor(ft_prefix, pt_prefixes):
        for j, src in enumerate(_block_sources(mapping, pt_state, pt_prefixes, _num_blocks(ft_state, ft_prefix))):
            plan[f"{ft_prefix}{j}."] = src

    for name in ("mesh_processor", "elem_processor", "mesh_to_elem"):
        plan_processor(f"encoder.{name}.blocks.", [f"encoder.{name}.blocks."])
    if ft_type == "mgn":
        plan_processor("processor.blocks.", ["processor.blocks."])
        return plan
    plan_processor("gunet.bottom.blocks.", ["gunet.bottom.blocks."])
    l_pt = _num_blocks(pt_state, "gunet.down_processors.")
    for i, stages in enumerate(_index_map(mapping, l_pt, len(model.gunet.ratios))):
        for side in ("down_processors", "up_processors"):
            ft_prefix = f"gunet.{side}.{i}.blocks."
            if stages is None:
                plan.update({f"{ft_prefix}{j}.": None for j in range(_num_blocks(ft_state, ft_prefix))})
            else:
                plan_processor(ft_prefix, [f"gunet.{side}.{s}.blocks." for s in stages])
    return plan


def _mapped_tensor(pt_state: dict, name: str, tensor: torch.Tensor, block: str, stages: list) -> tuple[torch.Tensor, list]:
    """Fine-tuned tensor ``name`` of ``block`` as the mean over ``stages`` of the means of their
    pre-trained blocks' same tensors, and the names it was made from."""
    suffix = name[len(block):]
    per_stage, names = [], []
    for blocks in stages:
        srcs = [f"{b}{suffix}" for b in blocks]
        for s in srcs:
            if s not in pt_state or pt_state[s].shape != tensor.shape:
                raise TransferError(f"pre-trained tensor {s} is missing or has another shape than {name}")
        per_stage.append(torch.stack([pt_state[s] for s in srcs]).mean(0))
        names += srcs
    return torch.stack(per_stage).mean(0), names


def transfer_weights(pt_state: dict, pt_cfg: ModelConfig | dict, model: torch.nn.Module, mapping: str = "uniform",
                     keep_io: bool = False) -> dict:
    """Initialise ``model`` from the pre-trained model state ``pt_state`` (model parameters only)
    of a model ``pt_cfg``.

    Returns the transfer report: for every fine-tuned tensor, ``{"init": "mean"|"copy"|"random",
    "sources": [pre-trained tensor names]}``.
    """
    try:
        pt_cfg = model_config(pt_cfg)
    except ValueError as exc:
        raise TransferError(f"the pre-trained checkpoint is not a SguNet/MGN ({exc})") from exc
    plan = _block_plan(pt_state, model, _check_transferable(pt_cfg, model, mapping, keep_io), mapping)
    ft_state = model.state_dict()
    report, new_state = {}, {}
    for name, tensor in ft_state.items():
        block = next((p for p in plan if name.startswith(p)), None)
        if block is None and keep_io and name in pt_state and pt_state[name].shape == tensor.shape:
            new_state[name] = pt_state[name].clone()  # encoder input MLPs and decoder, kept
            report[name] = {"init": "copy", "sources": [name]}
        elif block is None or plan[block] is None:
            report[name] = {"init": "random", "sources": []}
        else:
            new_state[name], names = _mapped_tensor(pt_state, name, tensor, block, plan[block])
            report[name] = {"init": "copy" if len(names) == 1 else "mean", "sources": names}
    model.load_state_dict({**ft_state, **new_state})
    return report


def format_report(report: dict) -> str:
    """The per-tensor transfer report as aligned text lines (source shape -> target shape, how mapped)."""
    lines = []
    for name, r in report.items():
        src = ", ".join(r["sources"]) if r["sources"] else "-"
        lines.append(f"{name:60s} {r['init']:6s} <- {src}")
    counts = {k: sum(1 for r in report.values() if r["init"] == k) for k in ("copy", "mean", "random")}
    lines.append(f"tensors: {counts['copy']} copied, {counts['mean']} averaged, {counts['random']} random")
    return "\n".join(lines)
