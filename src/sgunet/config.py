"""Configs: one YAML dictionary of parameters per run, with ``section.key=value`` overrides."""
from __future__ import annotations

import copy
from pathlib import Path

import yaml

CONFIG_DIR = Path(__file__).resolve().parent / "configs"  # package data: the same in a checkout and a wheel


def resolve_config_path(name_or_path: str) -> Path:
    """A path, or the name of a shipped config (``sgunet_deformable_plate``)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    for candidate in (CONFIG_DIR / name_or_path, CONFIG_DIR / f"{name_or_path}.yaml"):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"config '{name_or_path}' not found (neither a file nor one of {CONFIG_DIR})")


def load_config(name_or_path: str, overrides=()) -> dict:
    path = resolve_config_path(name_or_path)
    cfg = yaml.safe_load(path.read_text())
    for section in ("data", "model", "train"):
        if section not in cfg:
            raise ValueError(f"{path}: missing section '{section}'")
    return apply_overrides(cfg, overrides)


def apply_overrides(cfg: dict, overrides) -> dict:
    """``["train.steps=100", "model.ratios=[2,2]"]`` -> a new dict with those values (YAML-parsed)."""
    cfg = copy.deepcopy(cfg)
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override '{item}' must look like section.key=value")
        key, value = item.split("=", 1)
        node = cfg
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = _parse_value(value)
    return cfg


def _parse_value(text: str):
    value = yaml.safe_load(text)
    if isinstance(value, str):  # YAML 1.1 reads "3e-4" as a string
        try:
            return float(value)
        except ValueError:
            pass
    return value
