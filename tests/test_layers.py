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
    (
        "core",
        (
            "multiswipt.yaml_safe",
            "multiswipt.scenario_input",
            "multiswipt.schema",
            "multiswipt.evaluation_schema",
            "multiswipt.config",
            "multiswipt.streams",
            "multiswipt.layout",
            "multiswipt.clustering",
            "multiswipt.network",
            "multiswipt.outcome",
            "multiswipt.links",
            "multiswipt.world",
            "multiswipt.slot_kernel",
            "multiswipt.reward",
            "multiswipt.metrics",
            "multiswipt.heuristics",
            "multiswipt.planner",
        ),
    ),
    # the search plans over a core's planning views (FleetCore.view), as demonstrations play rules
    (
        "envs",
        ("multiswipt.envs", "multiswipt.inspect", "multiswipt.demonstrations", "multiswipt.search"),
    ),
    # the orchestrator's own layers: its bottom (errors, the stop flag, jobs, a folder's files as
    # data, the storage of checkpoints, the backends' map),
    # a run, and the experiments over many runs
    (
        "orchestration",
        (
            "multiswipt.orchestration",
            "multiswipt.orchestration.errors",
            "multiswipt.orchestration.stop",
            "multiswipt.orchestration.jobs",
            "multiswipt.orchestration.files",
            "multiswipt.orchestration.storage",
            "multiswipt.orchestration.backends",
        ),
    ),
    ("run", ("multiswipt.orchestration.run",)),
    ("experiments", ("multiswipt.orchestration.experiments",)),
    # the entry points, and the integrations with other libraries (BenchMARL), which nothing imports
    (
        "entry",
        ("multiswipt.cli", "multiswipt.cli_guard", "multiswipt.api", "multiswipt.integrations"),
    ),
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


def _nodes(tree: ast.AST, runtime: bool):
    """Every node of ``tree``; with ``runtime``, not those under ``if TYPE_CHECKING:`` (imports
    for annotations only, which never run)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if (
                runtime
                and isinstance(child, ast.If)
                and getattr(child.test, "id", None) == "TYPE_CHECKING"
            ):
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _imports(path: Path, runtime: bool = False) -> set[str]:
    """The project modules ``path`` imports, anywhere in it (``runtime``: those that can run)."""
    found = set()
    for node in _nodes(ast.parse(path.read_text(encoding="utf-8")), runtime):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:  # ``from pkg import module`` imports the module
                sub = f"{node.module}.{a.name}"
                found.add(sub if sub in MODULES else node.module)
    return {m for m in found if m.split(".")[0] in ("multiswipt", "agents")}


def _layer(module: str) -> int:
    """The layer of ``module``: that of its longest entry (a package holds its submodules)."""
    best, rank_of = -1, None
    for rank, (_, names) in enumerate(LAYERS):
        for n in names:
            if (module == n or (n != "multiswipt" and module.startswith(n + "."))) and len(
                n
            ) > best:
                best, rank_of = len(n), rank
    if rank_of is not None:
        return rank_of
    raise AssertionError(
        f"{module}: in no layer of tests/test_layers.py (place it, and in docs/ARCHITECTURE.md)"
    )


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
    orchestration = _layer("multiswipt.orchestration.errors")
    for module, path in MODULES.items():
        if not module.startswith("multiswipt"):
            continue
        rank = _layer(module)
        for imported in _imports(path):
            if imported.startswith("agents"):
                assert rank >= orchestration or imported in REGISTRY_ONLY, (
                    f"{module} imports {imported}: only the orchestrator builds learners"
                )
                continue
            assert _layer(imported) <= rank, (
                f"{module} ({LAYERS[rank][0]}) imports {imported} "
                f"({LAYERS[_layer(imported)][0]}), a layer above it"
            )


def _graph() -> dict[str, set[str]]:
    """Each project module and the project modules it imports when it runs (lazy imports too;
    not those for annotations only)."""
    return {
        m: {i for i in _imports(p, runtime=True) if i in MODULES and i != m}
        for m, p in MODULES.items()
    }


def _a_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as the path that closes it, or None (a depth-first search)."""
    state: dict[str, int] = {}  # 1: on the current path, 2: finished
    path: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        path.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return path[path.index(n) :] + [n]
            if n not in state and (found := visit(n)):
                return found
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_no_import_cycle() -> None:
    cycle = _a_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle or [])


def test_the_cycle_check_finds_a_planted_cycle() -> None:
    graph = _graph()
    graph["multiswipt.physics"].add("multiswipt.orchestration.run.runner")  # run reaches physics
    cycle = _a_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1]
    assert {"multiswipt.physics", "multiswipt.orchestration.run.runner"} <= set(cycle)


#: The longest function and the largest file the code allows (the numba slot is the exception:
#: its docstring says why).
MAX_FUNCTION_LINES = 80
MAX_FILE_LINES = 600
LONG_ON_PURPOSE = {("multiswipt.slot_kernel", "slot")}


def test_no_function_over_80_lines_and_no_file_over_600() -> None:
    too_long = []
    for module, path in MODULES.items():
        text = path.read_text()
        if len(text.splitlines()) > MAX_FILE_LINES:
            too_long.append(f"{module}: {len(text.splitlines())} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > MAX_FUNCTION_LINES and (module, node.name) not in LONG_ON_PURPOSE:
                    too_long.append(f"{module}.{node.name}: {lines} lines")
    assert not too_long, too_long
