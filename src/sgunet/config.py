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


# every key a config may hold, with the type of its value; a typo or a wrong type is an error
# that names the key instead of a silently ignored setting. A tuple lists alternatives: types,
# None (the key may be null) or the allowed strings.
INT, NUMBER, FLAG, TEXT, INTS = int, float, bool, str, list
SCHEMA = {
    "name": TEXT,
    "paper": {"table1_parameters": INT, "table1_receptive_field": INT},
    "data": {"scenario": TEXT, "contact_radius": NUMBER, "contact_radius_h": (NUMBER, None), "noise_std": NUMBER,
             "noise_draw": ("fixed", "uniform"), "time_noise": INT, "allow_discontinuous": FLAG, "cache_mb": NUMBER, "smooth_noise_std": NUMBER,
             "smooth_noise_hops": INT, "history_noise_std": NUMBER},
    "model": {"type": ("sgunet", "mgn"), "dim": (2, 3), "latent": INT, "hidden_layers": INT, "encoder_steps": INT,
              "gunet_steps": INT, "ratios": INTS, "processor_steps": INT, "node_displacement": FLAG, "history": FLAG,
              "edge_strain": FLAG, "edge_lookahead": FLAG, "target": ("delta", "displacement")},
    "train": {"batch_size": INT, "steps": INT, "lr": NUMBER, "lr_final": NUMBER, "lr_warmup": INT,
              "lr_schedule": ("exponential", "cosine"), "grad_clip": NUMBER, "loss_on_elements": FLAG,
              "valid_every": INT, "valid_trajectories": INT, "valid_steps": (INT, None), "log_every": INT,
              "checkpoint_every": INT, "seed": INT, "fraction": INT, "precision": ("fp32", "bf16", "auto"), "device": TEXT,
              "pushforward": INT, "pushforward_after": INT, "unroll": INT, "unroll_after": INT, "compile": FLAG, "ema_decay": NUMBER, "minutes": NUMBER,
              "loader_workers": INT, "valid_batch": INT},
    "transfer": {"mapping": ("uniform", "first-n"), "l2sp": NUMBER, "keep_io": FLAG},
}


def _fits(value, spec) -> bool:
    if isinstance(spec, tuple):
        return any(value is None if s is None else (value == s if not isinstance(s, type) else _fits(value, s))
                   for s in spec)
    if spec is FLAG:
        return isinstance(value, bool)
    if spec is INT:
        return isinstance(value, int) and not isinstance(value, bool)
    if spec is NUMBER:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if spec is INTS:
        return isinstance(value, list) and all(_fits(v, INT) for v in value)
    return isinstance(value, spec)


def _describe(spec) -> str:
    names = {FLAG: "true or false", INT: "an integer", NUMBER: "a number", TEXT: "a string", INTS: "a list of integers"}
    if isinstance(spec, tuple):
        return " or ".join("null" if s is None else names[s] if isinstance(s, type) else repr(s) for s in spec)
    return names[spec]


def check_config(cfg: dict, source: str) -> None:
    """Raise naming the first unknown section or key of ``cfg``, or the first value of a wrong type."""
    for section, value in cfg.items():
        if section not in SCHEMA:
            raise ValueError(f"{source}: unknown config section '{section}' (known: {', '.join(SCHEMA)})")
        spec = SCHEMA[section]
        if not isinstance(spec, dict):
            if not _fits(value, spec):
                raise ValueError(f"{source}: config key '{section}' must be {_describe(spec)}, got {value!r}")
            continue
        if not isinstance(value, dict):
            raise ValueError(f"{source}: config section '{section}' must be a mapping")
        for key, item in value.items():
            if key not in spec:
                raise ValueError(f"{source}: unknown config key '{section}.{key}' "
                                 f"(known in '{section}': {', '.join(sorted(spec))})")
            if not _fits(item, spec[key]):
                raise ValueError(f"{source}: config key '{section}.{key}' must be {_describe(spec[key])}, got {item!r}")


def load_config(name_or_path: str, overrides: Sequence[str] = ()) -> dict:
    """The config file (a path or a shipped name) with ``section.key=value`` overrides, checked."""
    path = resolve_config_path(name_or_path)
    cfg = yaml.safe_load(path.read_text())
    for section in ("data", "model", "train"):
        if section not in cfg:
            raise ValueError(f"{path}: missing section '{section}'")
    cfg = apply_overrides(cfg, overrides)
    check_config(cfg, str(path) + (" with overrides" if overrides else ""))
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
