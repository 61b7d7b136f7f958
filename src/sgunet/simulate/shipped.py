"""Shipped pre-trained checkpoints (``sgunet/pretrained/NAME.pt`` with its model card ``NAME.md``),
found by name, and the one rule that turns a name, a ``.pt`` file or a run folder into a checkpoint."""
from __future__ import annotations

from pathlib import Path

from .checkpoint import CheckpointError

PRETRAINED_DIR = Path(__file__).resolve().parents[1] / "pretrained"


def shipped_models() -> list[dict]:
    """Every shipped checkpoint: {name, path, card, summary (the card's first line of text), size_mb}."""
    models = []
    for path in sorted(PRETRAINED_DIR.glob("*.pt")):
        card = path.with_suffix(".md")
        lines = [ln.strip() for ln in card.read_text().splitlines()] if card.exists() else []
        summary = next((ln for ln in lines if ln and not ln.startswith("#")), "(no model card)")
        models.append({"name": path.stem, "path": str(path), "card": str(card) if card.exists() else None,
                       "summary": summary, "size_mb": round(path.stat().st_size / 2 ** 20, 1)})
    return models


def resolve_checkpoint(source: str | Path, which: str = "best") -> Path:
    """The checkpoint file of ``source``: a run folder (its ``best.pt`` or ``last.pt``), a ``.pt``
    file, or the name of a shipped model (``abcd-mini``). Raises one line naming what is missing."""
    path = Path(source)
    if path.is_dir():
        chosen = path / f"{which}.pt"
        if not chosen.exists():
            raise CheckpointError(f"{path}: run folder without {which}.pt (has it been trained?)")
        return chosen
    if path.is_file():
        return path
    named = PRETRAINED_DIR / f"{path.name.removesuffix('.pt')}.pt"
    if not path.suffix and named.exists() and path.parent == Path("."):
        return named
    names = ", ".join(m["name"] for m in shipped_models()) or "none"
    raise CheckpointError(f"{source}: neither a run folder, a .pt file nor a shipped model (shipped: {names})")
