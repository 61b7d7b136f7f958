"""Configs: one YAML dictionary of parameters per run, with ``section.key=value`` overrides."""
from __future__ import annotations

import copy
from collections.abc import Sequence
from pathlib import Path

import yaml

CONFIG_DIR = Path(__file__).resolve().parent / "configs"  # package data: the same in a checkout and a wheel


def resolve_named(name_or_path: str, folder: Path, suffix: str, what: str) -> Path:
    """A path, or the name of a file shipped in ``folder`` (with or without ``suffix``)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    for candidate in (folder / name_or_path, folder / f"{name_or_path}{suffix}"):
        if candidate.exists():
            return candidate
    raise FileNotFoundError(f"{what} '{name_or_path}' is neither a file nor shipped in {folder}")


def resolve_config_path(name_or_path: str) -> Path:
    """A path, or the name of a shipped config (``sgunet_deformable_plate``)."""
    return resolve_named(name_or_path, CONFIG_DIR, ".yaml", "config")


# every key a config may hold; a typo is an error that names it instead of a silently ignored setting
KNOWN_KEYS = {
    "name": None, "paper": {"table1_parameters", "table1_receptive_field"},
    "data": {"scenario", "contact_radius", "contact_radius_h", "noise_std", "time_noise", "allow_discontinuous",
             "cache_mb", "smooth_noise_std", "smooth_noise_hops"},
    "model": {"type", "dim", "latent", "hidden_layers", "encoder_steps", "gunet_steps", "ratios", "processor_steps",
              "node_displacement"},
    "train": {"batch_size", "steps", "lr", "lr_final", "lr_warmup", "lr_schedule", "grad_clip", "loss_on_elements",
              "valid_every", "valid_trajectories", "valid_steps", "log_every", "checkpoint_every", "seed", "fraction",
              "precision", "device", "pushforward", "pushforward_after", "compile"},
    "transfer": {"mapping", "l2sp", "keep_io"},
}


def check_keys(cfg: dict, source: str) -> None:
    """Raise naming the first unknown section or key of ``cfg``."""
    for section, value in cfg.items():
        if section not in KNOWN_KEYS:
            raise ValueError(f"{source}: unknown config section '{section}' (known: {', '.join(KNOWN_KEYS)})")
        keys = KNOWN_KEYS[section]
        if keys is not None:
            if not isinstance(value, dict):
                raise ValueError(f"{source}: config section '{section}' must be a mapping")
            unknown = sorted(set(value) - keys)
            if unknown:
                raise ValueError(f"{source}: unknown config key '{section}.{unknown[0]}' "
                                 f"(known in '{section}': {', '.join(sorted(keys))})")


def load_config(name_or_path: str, overrides: Sequence[str] = ()) -> dict:
    """The config file (a path or a shipped name) with ``section.key=value`` overrides, checked."""
    path = resolve_config_path(name_or_path)
    cfg = yaml.safe_load(path.read_text())
    for section in ("data", "model", "train"):
        if section not in cfg:
            raise ValueError(f"{path}: missing section '{section}'")
    cfg = apply_overrides(cfg, overrides)
    check_keys(cfg, str(path) + (" with overrides" if overrides else ""))
    return cfg


def apply_overrides(cfg: dict, overrides: Sequence[str]) -> dict:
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
