"""The Python package's layers: every module is placed in :data:`LAYERS`, imports only from its own
layer or below (counting imports inside functions, and the packages an import runs the
``__init__`` of on the way), and no import cycle runs between bekker's modules; a module uses no
other module's private names.

The root package, ``bekker/__init__.py``, is the public façade at the top layer: it runs before
any other module of the package, so the imports through it are not counted (an import *of* it
from below is). An optional heavy dependency (Ray, SB3, torch, pygame, imageio) may be imported
lazily: it is not a bekker module.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "bindings" / "python"

#: Each module's layer. A module may import from its own layer and those below, never above.
LAYERS: dict[str, int] = {
    # 0: the native core and the exceptions
    "bekker._native": 0,
    "bekker.errors": 0,
    # 1: what the modules above share
    "bekker._common": 1,
    "bekker.state": 1,
    # 2: the environments, the wheel–soil model, numpy policies, the renderer
    "bekker.envs": 2,
    "bekker.terramechanics": 2,
    "bekker.policies": 2,
    "bekker.pretrained": 2,
    "bekker.render": 2,
    # 3: built on the environments
    "bekker.baselines": 3,
    "bekker.config": 3,
    "bekker.video": 3,
    # 4: the benchmark, the SB3 adapter, the paper's experiments, the planner (a benchmark policy)
    "bekker.benchmark": 4,
    "bekker.benchmark.suite": 4,
    "bekker.benchmark.policies": 4,
    "bekker.benchmark.results": 4,
    "bekker.benchmark.run": 4,
    "bekker.benchmark.leaderboard": 4,
    "bekker.benchmark.generalisation": 4,
    "bekker.sb3": 4,
    "bekker.reproduce": 4,
    "bekker.planner": 4,
    # 5: the trainers, the speed benchmark, the Ray cluster
    "bekker.train": 5,
    "bekker.bench": 5,
    "bekker.distributed": 5,
    "bekker.distributed._cluster": 5,
    "bekker.distributed._evaluate": 5,
    "bekker.distributed._tune": 5,
    "bekker.distributed._vec": 5,
    # 6: the command line and the public façades
    "bekker.cli": 6,
    "bekker.cli.bench": 6,
    "bekker.cli.config": 6,
    "bekker.cli.evaluate": 6,
    "bekker.cli.train": 6,
    "bekker.cli.tune": 6,
    "bekker.cli.video": 6,
    "bekker.cli.wheel_table": 6,
    "bekker.__main__": 6,
    "bekker": 6,
}


@dataclass(frozen=True)
class Module:
    """One module's source: its dotted name, its file (relative to the repository) and text."""

    name: str
    path: str
    text: str


@dataclass(frozen=True)
class Import:
    """One import of a bekker module: where it is, what it imports, as written."""

    module: Module
    line: int
    target: str
    statement: str

    def where(self) -> str:
        return f"{self.module.path}:{self.line}: `{self.statement}`"


def package_modules() -> dict[str, Module]:
    """Every module of the package: its ``.py`` files, and ``.pyi`` stubs of native modules."""
    found: dict[str, Module] = {}
    for path in sorted((SOURCE / "bekker").rglob("*.py*")):
        if path.suffix not in (".py", ".pyi") or "__pycache__" in path.parts:
            continue
        if path.suffix == ".pyi" and path.with_suffix(".py").exists():
            continue
        parts = list(path.relative_to(SOURCE).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        name = ".".join(parts)
        found[name] = Module(name, str(path.relative_to(ROOT)), path.read_text(encoding="utf-8"))
    return found


def _is_bekker(name: str) -> bool:
    return name == "bekker" or name.startswith("bekker.")


def _from_base(module: Module, node: ast.ImportFrom) -> str:
    """The module a ``from ... import`` statement imports from (relative imports resolved)."""
    base = node.module or ""
    if node.level:
        parts = module.name.split(".")
        is_package = module.path.endswith(("__init__.py", "__init__.pyi"))
        keep = len(parts) - node.level + (1 if is_package else 0)
        base = ".".join([*parts[:keep], *([base] if base else [])])
    return base


def bekker_imports(module: Module, known: Mapping[str, object]) -> Iterator[Import]:
    """The module's imports of bekker modules, wherever they are (inside functions too).
    ``from package import name`` imports the submodule when ``package.name`` is one of ``known``,
    else the package itself."""
    for node in ast.walk(ast.parse(module.text, module.path)):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if _is_bekker(alias.name):
                    yield Import(module, node.lineno, alias.name, ast.unparse(node))
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(module, node)
            if not _is_bekker(base):
                continue
            for alias in node.names:
                candidate = f"{base}.{alias.name}"
                target = candidate if candidate in known else base
                yield Import(module, node.lineno, target, ast.unparse(node))


def layer_problems(modules: Mapping[str, Module], layers: Mapping[str, int]) -> list[str]:
    """Modules missing from ``layers`` (or listed but absent), imports of modules the table does
    not know, and imports from a higher layer."""
    problems = [
        f"{m.path}: {name} is not in the layer table: place it in LAYERS"
        for name, m in modules.items()
        if name not in layers
    ]
    problems += [
        f"LAYERS names {name}, which is not a module of the package"
        for name in layers
        if name not in modules
    ]
    for name, m in modules.items():
        for imp in bekker_imports(m, modules):
            if imp.target not in layers:
                problems.append(f"{imp.where()} imports {imp.target}, which LAYERS does not place")
                continue
            # Importing bekker.a.b runs bekker/a/__init__.py first: that package counts too.
            parts = imp.target.split(".")
            for target in [".".join(parts[:k]) for k in range(2, len(parts))] + [imp.target]:
                if name in layers and target in layers and layers[target] > layers[name]:
                    problems.append(
                        f"{imp.where()}: {name} (layer {layers[name]}) imports {target} "
                        f"(layer {layers[target]}), a higher layer"
                    )
    return problems


def import_cycles(modules: Mapping[str, Module]) -> list[list[str]]:
    """The import cycles among bekker's modules: each strongly connected component of the import
    graph with more than one module (or a module importing itself), sorted."""
    graph: dict[str, set[str]] = {name: set() for name in modules}
    for name, m in modules.items():
        for imp in bekker_imports(m, modules):
            graph[name].add(imp.target)
    # Tarjan's algorithm.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                cycles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(cycles)


def private_problems(modules: Mapping[str, Module]) -> list[str]:
    """Uses of another module's private names: ``from bekker.x import _name`` (a name, not a
    module) and ``module._name`` on a bekker module bound by an import."""
    problems = []
    for m in modules.values():
        tree = ast.parse(m.text, m.path)
        bound: dict[str, str] = {}  # a local name → the bekker module it is bound to
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if _is_bekker(alias.name):
                        top = alias.name.split(".")[0]
                        bound[alias.asname or top] = alias.name if alias.asname else top
            elif isinstance(node, ast.ImportFrom):
                base = _from_base(m, node)
                if not _is_bekker(base):
                    continue
                for alias in node.names:
                    if f"{base}.{alias.name}" in modules:
                        bound[alias.asname or alias.name] = f"{base}.{alias.name}"
                    elif alias.name.startswith("_") and not alias.name.startswith("__"):
                        problems.append(
                            f"{m.path}:{node.lineno}: `{ast.unparse(node)}` imports the private "
                            f"{alias.name} of {base}"
                        )
        for node in ast.walk(tree):
            if not (
                isinstance(node, ast.Attribute)
                and node.attr.startswith("_")
                and not node.attr.startswith("__")
            ):
                continue
            # The module the attribute is read from: a bound name, or a dotted chain under one
            # (`bekker.baselines._x` after `import bekker.baselines`).
            chain: list[str] = []
            value: ast.expr = node.value
            while isinstance(value, ast.Attribute):
                chain.insert(0, value.attr)
                value = value.value
            if not (isinstance(value, ast.Name) and value.id in bound):
                continue
            owner = ".".join([bound[value.id], *chain])
            if (not chain or owner in modules) and f"{owner}.{node.attr}" not in modules:
                problems.append(
                    f"{m.path}:{node.lineno}: `{ast.unparse(node)}` uses a private name of {owner}"
                )
    return problems


def test_every_module_imports_only_its_own_layer_or_below() -> None:
    problems = layer_problems(package_modules(), LAYERS)
    assert not problems, "\n".join(problems)


def test_no_import_cycle_runs_between_bekkers_modules() -> None:
    cycles = import_cycles(package_modules())
    assert not cycles, "import cycles: " + "; ".join(" ↔ ".join(c) for c in cycles)


def test_no_module_uses_another_modules_private_names() -> None:
    problems = private_problems(package_modules())
    assert not problems, "\n".join(problems)


def _synthetic(**sources: str) -> dict[str, Module]:
    return {
        name.replace("__", "."): Module(
            name.replace("__", "."), f"bekker/{name.split('__', 1)[-1]}.py", text
        )
        for name, text in sources.items()
    }


def test_the_checks_report_an_upward_import_an_unplaced_module_and_a_cycle() -> None:
    # The checks can fail: on a made-up package whose env module imports the baselines inside a
    # function (a higher layer, and a cycle with the baselines importing it back), and that has a
    # module the table does not place.
    modules = _synthetic(
        bekker__errors="import json\n",
        bekker__envs=(
            "from bekker.errors import InputError\n"
            "\n"
            "def policy():\n"
            "    from bekker.baselines import smc\n"
            "    return smc\n"
        ),
        bekker__baselines="from bekker import envs\nfrom bekker.errors import _hidden\n",
        bekker__extra="from bekker import envs\n",
    )
    layers = {"bekker.errors": 0, "bekker.envs": 2, "bekker.baselines": 3}
    assert layer_problems(modules, layers) == [
        "bekker/extra.py: bekker.extra is not in the layer table: place it in LAYERS",
        "bekker/envs.py:4: `from bekker.baselines import smc`: bekker.envs (layer 2) imports "
        "bekker.baselines (layer 3), a higher layer",
    ]
    assert import_cycles(modules) == [["bekker.baselines", "bekker.envs"]]
    assert private_problems(modules) == [
        "bekker/baselines.py:2: `from bekker.errors import _hidden` imports the private _hidden "
        "of bekker.errors"
    ]
    modules = _synthetic(
        bekker__errors="",
        bekker__baselines="import bekker.errors\n\nbekker.errors._hidden(1)\n",
    )
    assert private_problems(modules) == [
        "bekker/baselines.py:3: `bekker.errors._hidden` uses a private name of bekker.errors"
    ]
    # An import of a package's submodule runs the package's __init__: a package above counts.
    modules = _synthetic(
        bekker__bench="",
        bekker__bench__suite="",
        bekker__sb3="from bekker.bench.suite import Task\n",
    )
    modules["bekker.bench"] = Module("bekker.bench", "bekker/bench/__init__.py", "")
    assert layer_problems(
        modules, {"bekker.bench": 6, "bekker.bench.suite": 4, "bekker.sb3": 4}
    ) == [
        "bekker/sb3.py:1: `from bekker.bench.suite import Task`: bekker.sb3 (layer 4) imports "
        "bekker.bench (layer 6), a higher layer"
    ]
    modules = _synthetic(bekker__envs="import bekker\n\nbekker._merge({}, {})\n")
    assert private_problems(modules) == [
        "bekker/envs.py:3: `bekker._merge` uses a private name of bekker"
    ]
    assert layer_problems(modules, {"bekker.envs": 2, "bekker.state": 1}) == [
        "LAYERS names bekker.state, which is not a module of the package",
        "bekker/envs.py:1: `import bekker` imports bekker, which LAYERS does not place",
    ]


def test_the_real_table_places_the_package_above_what_it_imports() -> None:
    # `import bekker` from a low layer goes through the package's __init__ (the top layer).
    modules = package_modules()
    envs = modules["bekker.envs"]
    upward = Module(envs.name, envs.path, envs.text + "\n\ndef f():\n    import bekker\n")
    problems = layer_problems({**modules, "bekker.envs": upward}, LAYERS)
    assert len(problems) == 1
    assert problems[0].endswith(
        "`import bekker`: bekker.envs (layer 2) imports bekker (layer 6), a higher layer"
    )
