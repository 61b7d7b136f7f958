"""Dependencies flow one way: host_memory · mesh/parallel/config/atomic · fem · data · graph · models · transfer ·
simulate · train · viz · apps (demo, experiment) · cli. Checked by walking every import of every module
(also the imports inside functions), plus: fem knows no torch, models touch no files or solver,
transfer knows only models; every module stays short enough to read (350 lines, functions 60),
and training and the models read config values from typed records, not dictionaries."""
import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "sgunet"
LAYERS = [("host_memory",), ("mesh", "parallel", "config", "atomic"), ("fem",), ("data",), ("graph",), ("models",),
          ("transfer",), ("simulate",), ("train",), ("viz",), ("apps",), ("cli",), ("__main__",)]
LEVEL = {name: i for i, names in enumerate(LAYERS) for name in names}
EXTRA = {"transfer": {"models"}}  # transfer knows only models (and the base layer)


def _top(module: Path) -> str:
    rel = module.relative_to(SRC)
    return rel.parts[0].removesuffix(".py")


def _imports(module: Path):
    """(top-level sgunet part, external root) of every import in ``module``."""
    tree = ast.parse(module.read_text())
    pkg = module.relative_to(SRC).parent.parts
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg[: len(pkg) - node.level + 1] if node.level > 1 else pkg
                parts = list(base) + (node.module.split(".") if node.module else [])
                if not parts:  # "from . import x" at the package root
                    parts = [a.name for a in node.names]
                yield parts[0], None
            elif node.module and node.module.split(".")[0] == "sgunet":
                yield node.module.split(".")[1], None
            elif node.module:
                yield None, node.module.split(".")[0]
        elif isinstance(node, ast.Import):
            for a in node.names:
                yield None, a.name.split(".")[0]


MODULES = sorted(p for p in SRC.rglob("*.py") if _top(p) in LEVEL)


@pytest.mark.parametrize("module", MODULES, ids=[str(m.relative_to(SRC)) for m in MODULES])
def test_imports_flow_one_way(module):
    own = _top(module)
    for part, external in _imports(module):
        if part is not None and part != own and part in LEVEL:
            assert LEVEL[part] < LEVEL[own], f"{module.relative_to(SRC)} imports sgunet.{part} (a higher layer)"
            if own in EXTRA:
                assert LEVEL[part] <= LEVEL["mesh"] or part in EXTRA[own], f"{module.relative_to(SRC)} imports sgunet.{part}"
        if own == "fem":
            assert external != "torch", f"{module.relative_to(SRC)} imports torch"
        if own == "models":
            assert external not in ("h5py", "meshio", "json", "pickle", "scipy"), \
                f"{module.relative_to(SRC)} imports {external}"


def test_every_module_is_in_a_layer():
    assert all(_top(p) in LEVEL or p.name == "__init__.py" for p in SRC.rglob("*.py")), \
        [str(p) for p in SRC.rglob("*.py") if _top(p) not in LEVEL]


def test_every_public_definition_has_a_docstring_and_annotations():
    """Public classes and functions of ``src/sgunet`` say what they do and what they take and give."""
    import ast

    missing = []
    for path in sorted(SRC.rglob("*.py")):
        def visit(node, prefix=""):
            for n in ast.iter_child_nodes(node):
                if not isinstance(n, (ast.ClassDef, ast.FunctionDef)) or n.name.startswith("_"):
                    continue
                where = f"{path.relative_to(SRC)}:{n.lineno} {prefix}{n.name}"
                if not ast.get_docstring(n):
                    missing.append(f"{where}: no docstring")
                if isinstance(n, ast.ClassDef):
                    visit(n, f"{prefix}{n.name}.")
                    continue
                args = [a for a in n.args.args + n.args.kwonlyargs if a.arg not in ("self", "cls")]
                if any(a.annotation is None for a in args) or n.returns is None:
                    missing.append(f"{where}: incomplete annotations")
        visit(ast.parse(path.read_text()))
    assert not missing, "\n".join(missing)


def test_modules_and_functions_stay_short():
    too_long = []
    for path in sorted(SRC.rglob("*.py")):
        text = path.read_text()
        if text.count("\n") > 350:
            too_long.append(f"{path.relative_to(SRC)}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                too_long.append(f"{path.relative_to(SRC)}:{node.lineno} {node.name}: {node.end_lineno - node.lineno + 1} lines")
    assert not too_long, "\n".join(too_long)


def test_training_and_models_read_typed_config_records():
    """No ``cfg["train"]["lr"]`` or ``tc.get("lr")`` in ``train/`` and ``models/``: a config key
    appears there only as an attribute of a ``config`` record."""
    from sgunet.config import SCHEMA

    keys = {k for section in SCHEMA.values() if isinstance(section, dict) for k in section} | set(SCHEMA)

    def config_like(node):  # cfg, model_cfg, tc, dc, config, cfg["train"], ...
        while isinstance(node, ast.Subscript):
            node = node.value
        return isinstance(node, ast.Name) and (node.id in ("tc", "dc", "mc", "config") or "cfg" in node.id)

    found = []
    for path in sorted([*(SRC / "train").rglob("*.py"), *(SRC / "models").rglob("*.py")]):
        for node in ast.walk(ast.parse(path.read_text())):
            key = None
            if isinstance(node, ast.Subscript) and isinstance(node.slice, ast.Constant) and config_like(node.value):
                key = node.slice.value
            elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
                  and node.args and isinstance(node.args[0], ast.Constant) and config_like(node.func.value)):
                key = node.args[0].value
            if key in keys:
                found.append(f"{path.relative_to(SRC)}:{node.lineno} reads {key!r} from a dictionary")
    assert not found, "\n".join(found)


def test_config_reference_lists_every_key_with_its_default():
    """``docs/configs.md`` has one row per config key, showing the default that ``config.py`` sets."""
    import dataclasses
    import re

    from sgunet import config

    doc = (SRC.parents[1] / "docs" / "configs.md").read_text()
    rows = {}
    for section in re.split(r"^## ", doc, flags=re.M)[1:]:
        rows[section.split("`")[1]] = dict(re.findall(r"^\| `(\w+)` \| `([^`]*)` \|", section, flags=re.M))
    records = {"data": config.DataConfig, "model": config.ModelConfig, "train": config.TrainConfig,
               "transfer": config.TransferConfig, "paper": config.PaperConfig}
    assert set(records) == {s for s, keys in config.SCHEMA.items() if isinstance(keys, dict)}
    for section, record in records.items():
        defaults = dataclasses.asdict(record())
        assert set(rows.get(section, {})) == set(config.SCHEMA[section]) == set(defaults), section
        for key, shown in rows[section].items():
            value = defaults[key]
            if isinstance(value, bool) or value is None or isinstance(value, str):
                assert shown == {None: "null", True: "true", False: "false", "": '""'}.get(value, value), (section, key)
            elif isinstance(value, tuple):
                assert shown == str(list(value)), (section, key)
            else:
                assert float(shown) == value, (section, key)
