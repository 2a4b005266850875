"""The layers of docs/architecture.md, checked on the source: every import statement of every
module (module level or inside a function) is an arrow, and the arrows must form no cycle and
must respect the layer rules. Catches: a model function importing the planner that uses it,
a planner importing the command builder, a hidden function-level import that closes a cycle."""

import ast
from pathlib import Path

try:
    import pytest
except ImportError:     # `python3 tests/test_architecture.py` without an install: only the report runs
    pytest = None

#: the repository (not conftest's ROOT: conftest imports bat_opt, which a bare python3 may not have)
ROOT = Path(__file__).resolve().parents[1]

PACKAGES = ("bat_opt", "formulations")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules():
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out[_module_name(path)] = path
    return out


MODULES = _modules()


def _resolve(name: str) -> str | None:
    """The project module an imported name refers to (the longest known prefix), or None."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        candidate = ".".join(parts[:k])
        if candidate in MODULES:
            return candidate
    return None


def _imports(module: str) -> set[str]:
    """The project modules ``module`` imports: ``import a.b`` names a.b; ``from a import b`` names
    the submodule a.b if there is one, else a (b is a name defined in a)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(), filename=str(path))
    is_pkg = path.name == "__init__.py"
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = module.split(".") if is_pkg else module.split(".")[:-1]
                anchor = anchor[:len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base for a in node.names]
        else:
            continue
        for n in names:
            target = _resolve(n)
            if target and target != module:
                out.add(target)
    return out


GRAPH = {m: _imports(m) for m in MODULES}


def _layer(module: str) -> str:
    parts = module.split(".")
    if parts[0] == "formulations":
        return "formulations"
    if len(parts) == 1:
        return "bat_opt"
    return parts[1]


#: the layers every layer may import (the bottom: they import nothing of bat_opt)
EVERYWHERE = {"errors", "registry", "schema"}
#: layer -> the layers it may import (docs/architecture.md), besides EVERYWHERE
ALLOWED = {
    "errors": set(),
    "registry": set(),
    "schema": set(),
    "model": {"model"},
    "extras": set(),
    "parallel": {"extras"},
    "codegen": set(),
    "kernels": {"model", "codegen"},
    "problem": {"model"},
    "plan": {"model"},
    "verify": {"model", "problem", "plan"},
    "candidates": {"model", "problem", "plan", "kernels", "candidates"},
    "planners": {"model", "problem", "plan", "verify", "candidates", "planners"},
    "formulations": {"model", "problem", "plan", "verify", "candidates", "planners.base", "codegen", "formulations"},
    "trajectory": {"model", "problem", "plan", "verify", "trajectory", "extras"},
    "sim": {"model", "problem", "plan", "verify", "planners", "trajectory", "parallel", "kernels", "sim", "extras"},
    "analysis": {"model", "problem", "plan", "verify", "planners", "trajectory", "parallel", "sim", "analysis"},
    "plotting": {"model", "problem", "plan", "verify", "candidates", "planners", "trajectory", "sim", "plotting"},
    "cli": {"model", "problem", "plan", "verify", "candidates", "planners", "trajectory", "sim", "analysis",
            "plotting", "parallel", "cli", "bat_opt", "extras"},
    "bat_opt": {"model", "problem", "plan", "verify", "planners"},
    "__main__": {"cli"},
}


def _allowed(src: str, dst: str) -> bool:
    rule = ALLOWED[_layer(src)] | EVERYWHERE
    return _layer(dst) in rule or any(dst == f"bat_opt.{r}" or dst.startswith(f"bat_opt.{r}.") for r in rule)


def test_every_module_is_in_a_layer():
    assert set(map(_layer, MODULES)) <= set(ALLOWED)


@(pytest.mark.parametrize("module", sorted(MODULES)) if pytest else (lambda f: f))
def test_imports_follow_the_layers(module):
    bad = sorted(d for d in GRAPH[module] if not _allowed(module, d))
    assert not bad, f"{module} ({_layer(module)}) may not import {bad}"


def test_no_import_cycle():
    """Depth-first search for a back edge; the cycle is reported as a path."""
    state, stack = {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for d in sorted(GRAPH[m]):
            if state.get(d) == "open":
                cycle = stack[stack.index(d):] + [d]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if d not in state:
                visit(d)
        stack.pop()
        state[m] = "done"

    for m in sorted(MODULES):
        if m not in state:
            visit(m)


def test_the_checker_sees_a_violation(tmp_path):
    """The rules are not vacuous: the graph has arrows, and a forbidden arrow is one _allowed rejects."""
    assert sum(map(len, GRAPH.values())) > 50
    assert not _allowed("bat_opt.model.arm", "bat_opt.planners.discretised")
    assert not _allowed("bat_opt.planners.discretised", "bat_opt.trajectory.commands")
    assert not _allowed("formulations._nlp", "bat_opt.planners.discretised")
    assert _allowed("formulations._nlp", "bat_opt.model.arm")
    assert _allowed("bat_opt.model.arm", "bat_opt.errors")
    assert not _allowed("bat_opt.errors", "bat_opt.model.arm")


if __name__ == "__main__":
    # python tests/test_architecture.py: the measured arrows, layer by layer
    layers = {}
    for src, dsts in GRAPH.items():
        for dst in dsts:
            if _layer(dst) != _layer(src):
                layers.setdefault(_layer(src), set()).add(_layer(dst))
    for layer in sorted(ALLOWED, key=lambda l: len(ALLOWED[l])):
        print(f"{layer:<13} imports {', '.join(sorted(layers.get(layer, ()))) or 'nothing else of bat_opt'}")
