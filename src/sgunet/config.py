"""Configs: one YAML file of parameters per run, with ``section.key=value`` overrides, checked
against :data:`SCHEMA` and read into typed records (:class:`RunConfig` and its sections) that hold
every default in one place."""
from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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
             "smooth_noise_hops": INT, "history_noise_std": NUMBER, "clamped_edges": FLAG,
             "noise_correction": NUMBER},
    "model": {"type": ("sgunet", "mgn"), "dim": (2, 3), "latent": INT, "hidden_layers": INT, "encoder_steps": INT,
              "gunet_steps": INT, "ratios": INTS, "processor_steps": INT, "node_displacement": FLAG, "history": FLAG,
              "edge_strain": FLAG, "edge_lookahead": FLAG, "target": ("delta", "displacement", "step_change"),
              "output_smoothing": INT},
    "train": {"batch_size": INT, "steps": INT, "lr": NUMBER, "lr_final": NUMBER, "lr_warmup": INT,
              "lr_schedule": ("exponential", "cosine"), "grad_clip": NUMBER, "loss_on_elements": FLAG, "edge_loss": NUMBER, "edge_loss_per_length": FLAG,
              "contact_weight": NUMBER,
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
    model = cfg.get("model", {})
    if model.get("target") == "step_change" and not model.get("history"):
        raise ValueError(f"{source}: config key 'model.target' step_change needs model.history: true "
                         "(the change is taken from the last step's motion)")
    correction = cfg.get("data", {}).get("noise_correction", 1.0)
    if not 0.0 <= correction <= 1.0:
        raise ValueError(f"{source}: config key 'data.noise_correction' must lie in [0, 1], got {correction!r}")


def load_config(name_or_path: str, overrides: Sequence[str] = ()) -> RunConfig:
    """The config file (a path or a shipped name) with ``section.key=value`` overrides, checked
    and read into a :class:`RunConfig`."""
    path = resolve_config_path(name_or_path)
    try:
        cfg = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from exc
    if not isinstance(cfg, dict):
        raise ValueError(f"{path}: a config must be a mapping of sections")
    return RunConfig.from_dict(apply_overrides(cfg, overrides), str(path) + (" with overrides" if overrides else ""))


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


# ------------------------------------------------------------------ typed records
# Each section's fields are SCHEMA's keys; the defaults below are the only ones in the code.
@dataclass(frozen=True)
class DataConfig:
    """``data``: how trajectories become training samples (``simulate.dataset.TrajectoryDataset``)."""

    scenario: str = ""
    contact_radius: float = 0.0  # element-node contact radius (absolute length)
    contact_radius_h: float | None = None  # or: in mean rest edge lengths of each mesh
    noise_std: float = 0.0
    noise_draw: str = "fixed"
    time_noise: int = 0
    allow_discontinuous: bool = False
    cache_mb: float = 4096.0
    smooth_noise_std: float = 0.0
    smooth_noise_hops: int = 16
    history_noise_std: float = 0.0
    noise_correction: float = 1.0
    clamped_edges: bool = True  # False: no edges among clamped nodes (graph.hetero.build_topology)


@dataclass(frozen=True)
class ModelConfig:
    """``model``: the network (``models.build_model``) and the inputs it is given."""

    type: str = "sgunet"
    dim: int = 2
    latent: int = 64
    hidden_layers: int = 2
    encoder_steps: int = 1
    gunet_steps: int = 1  # SguNet only
    ratios: tuple[int, ...] = ()  # SguNet only: pooling ratio per GUnet stage
    processor_steps: int = 1  # MGN only
    node_displacement: bool = True
    history: bool = False
    edge_strain: bool = False
    edge_lookahead: bool = False
    target: str = "delta"
    output_smoothing: int = 0  # passes of neighbour smoothing over the decoded mesh-node field

    @property
    def pooling_ratios(self) -> list[int]:
        """Pooling ratio per GUnet stage ([] for MGN, which does not pool)."""
        return list(self.ratios) if self.type == "sgunet" else []

    def architecture(self) -> dict:
        """The keys that define this model's type (all but the other type's): what a resume or a
        warm start must match, and what a checkpoint records."""
        other = {"sgunet": ("processor_steps",), "mgn": ("gunet_steps", "ratios")}[self.type]
        return {k: v for k, v in _plain(self).items() if k not in other}


@dataclass(frozen=True)
class TrainConfig:
    """``train``: the optimisation recipe (``train.loop.train``)."""

    batch_size: int = 8
    steps: int = 1000
    lr: float = 1e-4
    lr_final: float | None = None  # None: constant lr
    lr_warmup: int = 0
    lr_schedule: str = "exponential"
    grad_clip: float = 1.0
    loss_on_elements: bool = True
    edge_loss: float = 0.0  # weight of the loss on relative motion along mesh edges (LearnedSimulator)
    edge_loss_per_length: bool = False  # that loss per unit of rest length: the error of the displacement gradient
    contact_weight: float = 0.0  # extra node-loss weight where a contact edge ends (LearnedSimulator)
    valid_every: int = 1000
    valid_trajectories: int = 10
    valid_steps: int | None = None
    log_every: int = 50
    checkpoint_every: int = 500
    seed: int = 0
    fraction: int = 1
    precision: str = "fp32"
    device: str = "auto"
    pushforward: int = 0
    pushforward_after: int = 0
    unroll: int = 1
    unroll_after: int = 0
    compile: bool = False
    ema_decay: float = 0.0
    minutes: float | None = None
    loader_workers: int = 0
    valid_batch: int = 1

    @property
    def final_lr(self) -> float:
        """The learning rate at the end of the schedule."""
        return self.lr if self.lr_final is None else self.lr_final


@dataclass(frozen=True)
class TransferConfig:
    """``transfer``: how ``sgunet finetune`` maps a pre-trained model (``transfer.mapping``)."""

    mapping: str = "uniform"
    l2sp: float = 0.0
    keep_io: bool = False


@dataclass(frozen=True)
class PaperConfig:
    """``paper``: the Table 1 row a config reproduces (reported by ``sgunet info``)."""

    table1_parameters: int | None = None
    table1_receptive_field: int | None = None


SECTIONS = {"data": DataConfig, "model": ModelConfig, "train": TrainConfig, "transfer": TransferConfig,
            "paper": PaperConfig}
REQUIRED = {"data": ("scenario", "contact_radius"), "model": ("type", "dim", "latent", "hidden_layers", "encoder_steps"),
            "train": ("batch_size", "steps", "lr")}
REQUIRED_BY_TYPE = {"sgunet": ("gunet_steps", "ratios"), "mgn": ("processor_steps",)}


def _plain(record) -> dict:
    """A record's fields as JSON-able values (tuples as lists; unset optional values left out)."""
    return {k: list(v) if isinstance(v, tuple) else v for k, v in dataclasses.asdict(record).items() if v is not None}


def _section(cls, values: dict):
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


@dataclass(frozen=True)
class RunConfig:
    """A whole config: its name and one typed record per section."""

    name: str = ""
    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    transfer: TransferConfig = field(default_factory=TransferConfig)
    paper: PaperConfig = field(default_factory=PaperConfig)

    @classmethod
    def from_dict(cls, cfg: dict, source: str = "config") -> "RunConfig":
        """Check ``cfg`` (a config file's dictionary, or one a checkpoint recorded) and read it;
        missing keys take the records' defaults, except the ones every model needs."""
        check_config(cfg, source)
        for section, keys in REQUIRED.items():
            values = cfg.get(section, {})
            needed = keys + (REQUIRED_BY_TYPE.get(values.get("type"), ()) if section == "model" else ())
            missing = [k for k in needed if k not in values]
            if missing:
                raise ValueError(f"{source}: config lacks {', '.join(f'{section}.{k}' for k in missing)}")
        return cls(name=cfg.get("name", ""), **{s: _section(c, cfg.get(s, {})) for s, c in SECTIONS.items()})

    def to_dict(self) -> dict:
        """The config as a dictionary (what checkpoints and summaries record): every key, defaults
        filled in; the model section holds only its own type's keys."""
        out: dict[str, Any] = {"name": self.name}
        out.update({s: _plain(getattr(self, s)) for s in SECTIONS})
        out["model"] = self.model.architecture()
        return out

    def with_train(self, **values) -> "RunConfig":
        """A copy with some ``train`` values replaced (``steps``, ``seed``, ...)."""
        return dataclasses.replace(self, train=dataclasses.replace(self.train, **values))


def known_keys(cfg: dict) -> dict:
    """A config that a checkpoint or a record holds, without the keys this version no longer has
    (an earlier version's options): what it was trained with, as far as this version can read it."""
    out = {}
    for section, value in cfg.items():
        spec = SCHEMA.get(section)
        if spec is not None:
            out[section] = {k: v for k, v in value.items() if k in spec} if isinstance(spec, dict) else value
    return out


def model_config(cfg: "ModelConfig | dict") -> ModelConfig:
    """A model section as a record (a dictionary such as a checkpoint or a test holds is checked and read)."""
    if isinstance(cfg, ModelConfig):
        return cfg
    check_config({"model": cfg}, "model config")
    missing = [k for k in REQUIRED["model"] + REQUIRED_BY_TYPE.get(cfg.get("type"), ()) if k not in cfg]
    if missing:
        raise ValueError(f"model config lacks {sorted(missing)} for type '{cfg.get('type')}'")
    return _section(ModelConfig, cfg)
