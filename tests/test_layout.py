"""The package's layout is the pipeline: every stage imports only from the stages below it, and no
module imports itself back through others (imports inside functions and for type checking
count)."""

from __future__ import annotations

import ast
from pathlib import Path

import networkx as nx

ROOT = Path(__file__).resolve().parents[1]
# Where each part of the installed package lives in the repository.
SOURCES = {"sharp_mj": "sharp_mj", "sharp_mj.tasks": "tasks", "sharp_mj.replay": "replay"}
SOURCES["sharp_mj.robots_xml"] = "robots_xml"
# The stages, lowest first; a module may import from its own stage and those before it.
LAYERS = (
    "core",
    "robots_xml",
    "environments",
    "motion",
    "tasks",
    "replay",
    "abstraction",
    "options",
    "learning",
    "planning",
    "baselines",
    "bench",
    "cli",
)
# The package itself: the public API over every stage (it loads them lazily).
FACADE = ("sharp_mj", "sharp_mj._gl", "sharp_mj.__main__")


def _modules() -> dict[str, Path]:
    found = {}
    for package, folder in SOURCES.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            if package == "sharp_mj" and parts[0] in ("tasks", "replay", "robots_xml"):
                continue
            name = ".".join((package, *parts)).removesuffix(".__init__")
            found[name] = path
    return found


def _imports(path: Path, name: str, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``path`` imports (anywhere in the file)."""
    targets = set()
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1])
                base = f"{base}.{node.module}" if node.module else base
            for alias in node.names:
                full = f"{base}.{alias.name}"
                targets.add(full if full in modules else base)
        elif isinstance(node, ast.Import):
            targets.update(alias.name for alias in node.names)
    return {t for t in targets if t in modules and t != name}


def _graph() -> nx.DiGraph:
    modules = _modules()
    graph = nx.DiGraph()
    for name, path in modules.items():
        graph.add_node(name)
        for target in _imports(path, name, modules):
            graph.add_edge(name, target)
    return graph


def _layer(module: str) -> int | None:
    parts = module.split(".")
    return LAYERS.index(parts[1]) if len(parts) > 1 and parts[1] in LAYERS else None


def test_every_module_belongs_to_a_stage() -> None:
    loose = [m for m in _graph() if _layer(m) is None and m not in FACADE]
    assert not loose, f"modules outside the stage packages: {loose}"


def test_no_module_imports_itself_back() -> None:
    cycles = list(nx.simple_cycles(_graph()))
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c + c[:1]) for c in cycles)


def test_stages_import_only_from_the_stages_below() -> None:
    upward = []
    for source, target in _graph().edges:
        if source in FACADE:
            continue
        if target in FACADE:
            upward.append(f"{source} -> {target} (the package's facade)")
            continue
        low, high = _layer(target), _layer(source)
        if low is not None and high is not None and low > high:
            upward.append(f"{source} ({LAYERS[high]}) -> {target} ({LAYERS[low]})")
    assert not upward, "imports from a higher stage:\n" + "\n".join(sorted(upward))


# Libraries whose numerical kernels the portable profile pins (sharp_mj.core.numerics), and the
# libraries that load them.
NUMERICAL = {"numpy", "torch", "scipy", "mujoco", "stable_baselines3", "matplotlib", "mink"}


def _first_library(path: Path) -> str | None:
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names = [node.module]
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if top in NUMERICAL or top in ("sharp_mj", "tasks", "replay", "robots_xml"):
                return top
    return None


def test_every_tool_imports_sharp_mj_before_the_numerical_libraries() -> None:
    """The portable numerics apply only to libraries loaded after ``sharp_mj``."""
    late = [p.name for p in sorted((ROOT / "tools").glob("*.py")) if _first_library(p) in NUMERICAL]
    assert late == []
