"""The import rules of docs/ARCHITECTURE.md, read from the sources (every import, lazy ones too)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The layers of multiswipt, lowest first (docs/ARCHITECTURE.md); a module imports only modules
#: of its own layer or below. An entry names a module or a package (and everything in it).
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    # the package root holds the version and imports nothing until asked (the API, lazily)
    ("root", ("multiswipt",)),
    ("physics", ("multiswipt.physics", "multiswipt.actions")),
    # the heuristics sit here, below the envs they read through duck typing, because the schema
    # reads their registry; outcome and links are the slot's layout and the link chain
    ("core", ("multiswipt.yaml_safe", "multiswipt.config", "multiswipt.streams", "multiswipt.layout",
              "multiswipt.clustering", "multiswipt.network", "multiswipt.outcome", "multiswipt.links",
              "multiswipt.world", "multiswipt.slot_kernel", "multiswipt.reward", "multiswipt.metrics",
              "multiswipt.heuristics", "multiswipt.planner")),
    ("envs", ("multiswipt.envs", "multiswipt.inspect")),
    ("orchestration", ("multiswipt.orchestration",)),
    ("entry", ("multiswipt.cli", "multiswipt.api", "multiswipt.__main__")),
]
#: What a module below orchestration may import of ``agents``: the registry's names (no torch).
REGISTRY_ONLY = {"agents.config"}


def _modules(package: str) -> dict[str, Path]:
    out = {}
    for path in sorted((ROOT / package).rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


MODULES = {**_modules("multiswipt"), **_modules("agents")}


def _imports(path: Path) -> set[str]:
    """The project modules ``path`` imports, anywhere in it."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:  # ``from pkg import module`` imports the module
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in MODULES else node.module)
    return {m for m in found if m.split(".")[0] in ("multiswipt", "agents")}


def _layer(module: str) -> int:
    for rank, (_, names) in enumerate(LAYERS):
        if any(module == n or (n != "multiswipt" and module.startswith(n + ".")) for n in names):
            return rank
    raise AssertionError(f"{module}: in no layer of tests/test_layers.py (place it, and in "
                         "docs/ARCHITECTURE.md)")


def test_every_module_has_a_layer() -> None:
    for module in MODULES:
        if module.startswith("multiswipt"):
            _layer(module)


def test_agents_never_imports_multiswipt() -> None:
    for module, path in MODULES.items():
        if module.startswith("agents"):
            bad = sorted(m for m in _imports(path) if m.startswith("multiswipt"))
            assert not bad, f"{module} imports {bad}"


def test_physics_imports_nothing_of_the_project() -> None:
    assert _imports(MODULES["multiswipt.physics"]) == set()


def test_no_module_imports_a_layer_above_it() -> None:
    orchestration = _layer("multiswipt.orchestration")
    for module, path in MODULES.items():
        if not module.startswith("multiswipt"):
            continue
        rank = _layer(module)
        for imported in _imports(path):
            if imported.startswith("agents"):
                assert rank >= orchestration or imported in REGISTRY_ONLY, \
                    f"{module} imports {imported}: only the orchestrator builds learners"
                continue
            assert _layer(imported) <= rank, (
                f"{module} ({LAYERS[rank][0]}) imports {imported} "
                f"({LAYERS[_layer(imported)][0]}), a layer above it")
