"""Dependencies that run one way: every module's imports (those in functions' bodies too, read
with ast) point down the layers, no two modules import each other through any chain, and no
module takes another's private name."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src" / "htc_plan"

# Lowest first: a module may import its own layer's modules and those below, never above.
LAYERS = (
    ("version", "model"),
    ("checks",),
    ("planners",),
    ("optimal",),
    ("output",),
    ("planning",),
    ("study", "serve", "follow"),
    ("arguments", "heap", "commands", "cli", "__init__"),
)


def module_name(path: Path) -> str:
    parts = path.relative_to(SRC.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {module_name(p): p for p in sorted(SRC.rglob("*.py"))}


def layer(module: str) -> int:
    """The layer of htc_plan.<part>...: its first part's."""
    part = module.split(".")[1] if "." in module else "__init__"
    for i, names in enumerate(LAYERS):
        if part in names:
            return i
    raise AssertionError(f"{module}: its part {part!r} has no layer in LAYERS")


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    package = module.split(".") if MODULES[module].name == "__init__.py" else module.split(".")[:-1]
    base = package[: len(package) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def imports(module: str) -> list[tuple[str, str, int]]:
    """(imported module, name taken from it or "", line) of every import in module, anywhere."""
    tree = ast.parse(MODULES[module].read_text(encoding="utf-8"))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(a.name, "", node.lineno) for a in node.names if a.name.split(".")[0] == "htc_plan"]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            if target.split(".")[0] != "htc_plan":
                continue
            for a in node.names:
                sub = f"{target}.{a.name}"
                found.append((sub, "", node.lineno) if sub in MODULES else (target, a.name, node.lineno))
    return found


def graph() -> dict[str, set[str]]:
    return {m: {t for t, _, _ in imports(m) if t in MODULES and t != m} for m in MODULES}


def test_every_module_has_a_layer():
    for m in MODULES:
        layer(m)


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_down_the_layers(module):
    up = [f"line {line}: {target} (layer {layer(target)})" for target, _, line in imports(module)
          if target in MODULES and layer(target) > layer(module)]
    assert not up, f"{module} (layer {layer(module)}) imports above itself: {'; '.join(up)}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_module_takes_another_modules_private_name(module):
    taken = [f"line {line}: {name} from {target}" for target, name, line in imports(module)
             if name.startswith("_") and not name.startswith("__") and target != module]
    assert not taken, f"{module}: {'; '.join(taken)}"


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "htc_plan"))
def test_nothing_below_the_top_imports_the_package_top(module):
    """The package top (htc_plan/__init__.py) is the Python API's face, made of the layers below:
    they never import it (no `import htc_plan`, no `from .. import x` of the top)."""
    tops = [line for target, _, line in imports(module) if target == "htc_plan"]
    assert layer(module) == layer("htc_plan") or not tops, f"{module} imports the package top at lines {tops}"


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """A chain of imports that comes back to its start (depth-first), or None."""
    state: dict[str, int] = {}  # 1 on the path, 2 done
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(edges.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n):] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        state[m] = 2
        path.pop()
        return None

    for m in sorted(edges):
        if m not in state and (cycle := visit(m)):
            return cycle
    return None


def test_no_import_cycle():
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_walk_finds_what_it_must():
    """The walk itself: a lazy import in a function's body is seen, a relative import is resolved,
    and a cycle made up here is found (so the tests above can fail)."""
    found = {t for t, _, _ in imports("htc_plan.planning")}
    assert "htc_plan.optimal.planner" in found  # imported lazily, inside solve()
    assert "htc_plan.checks.diagnose" in found  # `from .checks.diagnose import ...`
    assert layer("htc_plan.cli") > layer("htc_plan.planning") > layer("htc_plan.output.report")
    assert layer("htc_plan.model.kinematics") == layer("htc_plan.version") == 0
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": {"c"}, "d": {"a", "c"}}) is None
