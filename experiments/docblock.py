"""Generated blocks in Markdown files: the reports rewrite what lies between
``<!-- NAME:start -->`` and ``<!-- NAME:end -->`` and leave the hand-written text around it."""
from pathlib import Path

from sgunet.atomic import atomic_write


def replace_block(path: str | Path, name: str, lines: list[str]) -> None:
    """Put ``lines`` between the ``NAME`` markers of ``path`` (the file appears whole or not at all)."""
    path = Path(path)
    start, end = f"<!-- {name}:start -->", f"<!-- {name}:end -->"
    text = path.read_text()
    if text.count(start) != 1 or text.count(end) != 1 or text.index(start) > text.index(end):
        raise ValueError(f"{path}: needs one '{start}' followed by one '{end}'")
    head, rest = text.split(start)
    _, tail = rest.split(end)
    body = head + start + "\n" + "\n".join(lines) + "\n" + end + tail
    atomic_write(path, lambda tmp: tmp.write_text(body))
