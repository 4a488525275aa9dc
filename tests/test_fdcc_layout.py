"""The dependency direction inside fdcc_batched: the plant never imports the controller (nor the reverse); only
``closed_loop`` and the experiments couple them."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "fdcc_batched"


def _imported_modules(path: Path) -> set[str]:
    """Absolute module names (``fdcc_batched.x.y``) imported by the module at ``path``."""
    package = ".".join(path.relative_to(PKG.parent).with_suffix("").parts[:-1])
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
            module = ".".join([*base, *([node.module] if node.module else [])])
            names.add(module)
            names.update(f"{module}.{a.name}" for a in node.names)
    return names


@pytest.mark.parametrize("lower, upper", [("plant", "control"), ("control", "plant")])
def test_subpackage_does_not_import_the_other(lower, upper):
    for path in sorted((PKG / lower).glob("*.py")):
        bad = {m for m in _imported_modules(path) if m == f"fdcc_batched.{upper}" or m.startswith(f"fdcc_batched.{upper}.")}
        assert not bad, f"{path.relative_to(PKG.parent)} imports {sorted(bad)}"
