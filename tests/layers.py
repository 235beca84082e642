"""The daemon's layers, read from its imports: ``python -m tests.layers`` prints them.

:data:`LAYERS` lists, from the bottom up, which modules form each layer. A module may
import its own layer and the ones below, never one above (a lazy import inside a
function counts as much as one at the top: it is the same dependency, only later).
:func:`import_graph` parses every module of ``daemon/packscan`` (``ast``, nothing is
imported) and :func:`upward_imports` / :func:`import_cycles` report what breaks the
rule. ``tests/daemon/test_layers.py`` asserts both are empty and that the README's
picture is the one :func:`picture` prints.
"""
from __future__ import annotations

import ast
import sys
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "daemon" / "packscan"

#: (name, what it is, module prefixes), bottom first; a module belongs to the layer of
#: its longest matching prefix
LAYERS: list[tuple[str, str, tuple[str, ...]]] = [
    ("formats", "errors, the capture contract, the PLC's verdict codes, the config schema",
     ("packscan", "packscan.errors", "packscan.capture", "packscan.compliance.codes",
      "packscan.config.schema")),
    ("core", "pure functions on arrays and plain data: measurement and compliance",
     ("packscan.measure", "packscan.compliance")),
    ("parts", "calibration, devices, PLC server, results store, recipes file, fault plans, web settings",
     ("packscan.calibrate", "packscan.devices", "packscan.plc", "packscan.store",
      "packscan.config.recipes", "packscan.inject.plan", "packscan.web.settings")),
    ("simulator", "the simulated line: scenes, renderer, conveyor, its devices' wiring",
     ("packscan.sim",)),
    ("config", "the appliance/sim config file: every part's section",
     ("packscan.config.appliance", "packscan.config")),
    ("station", "the running station: cycle, acquisition, board, workers, self-check, service",
     ("packscan.station",)),
    ("web", "the station's web interface: its own process, fed by a bridge in the daemon",
     ("packscan.web",)),
    ("commands", "the command line, and fault injection into a running station",
     ("packscan.cli", "packscan.__main__", "packscan.commands", "packscan.inject")),
]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def layer_of(module: str) -> int:
    """Index into :data:`LAYERS` of ``module`` (its longest matching prefix)."""
    best, best_len = -1, -1
    for i, (_, _, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_len:
                best, best_len = i, len(prefix)
    if best < 0:
        raise KeyError(f"{module}: in no layer of tests/layers.py")
    return best


def import_graph() -> dict[str, set[str]]:
    """``{module: {packscan modules it imports}}`` for every module of the package
    (imports anywhere in the file; ``from pkg import name`` names the submodule where
    ``name`` is one)."""
    modules = {module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        targets: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names if a.name.split(".")[0] == "packscan")
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module or ""
                if source.split(".")[0] != "packscan":
                    continue
                subs = {f"{source}.{a.name}" for a in node.names} & modules.keys()
                targets.update(subs or {source})
                if subs and len(subs) < len(node.names):
                    targets.add(source)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """``"a (layer) -> b (layer)"`` for every import of a higher layer."""
    out = []
    for module, targets in sorted(graph.items()):
        for target in sorted(targets):
            if layer_of(target) > layer_of(module):
                out.append(f"{module} ({LAYERS[layer_of(module)][0]}) -> {target} "
                           f"({LAYERS[layer_of(target)][0]})")
    return out


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every set of modules that import each other in a circle (Tarjan's strongly
    connected components of more than one module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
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
            if len(component) > 1:
                cycles.append(sorted(component))

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10_000))
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def picture(graph: dict[str, set[str]] | None = None) -> str:
    """The layers, top first, each with its packages and modules (text, one screen). A
    package is shown (``pkg/``) in the layer of its ``__init__``; its modules in other
    layers are shown by name."""
    graph = graph if graph is not None else import_graph()
    members: dict[int, set[str]] = {i: set() for i in range(len(LAYERS))}
    for module in graph:
        parts = module.split(".")
        package = ".".join(parts[:2])
        if len(parts) > 1 and package in graph and _is_package(package.removeprefix("packscan.")) \
                and layer_of(package) == layer_of(module):
            shown = package.removeprefix("packscan.") + "/"
        else:
            shown = module.removeprefix("packscan.").replace(".", "/") if module != "packscan" else "packscan"
            if module != "packscan" and _is_package(module.removeprefix("packscan.")):
                shown += "/"
        members[layer_of(module)].add(shown)
    lines = []
    for i in reversed(range(len(LAYERS))):
        name, what, _ = LAYERS[i]
        lines.append(f"{name:<10} {what}")
        row = " " * 11
        for item in sorted(members[i]):
            if len(row) + len(item) + 2 > 88:
                lines.append(row.rstrip())
                row = " " * 11
            row += item + "  "
        lines.append(row.rstrip())
        if i:
            lines.append("    ↓")
    return "\n".join(lines)


def _is_package(item: str) -> bool:
    return (PACKAGE / item.replace(".", "/") / "__init__.py").exists()


if __name__ == "__main__":
    g = import_graph()
    print(picture(g))
    problems = upward_imports(g) + [" <-> ".join(c) for c in import_cycles(g)]
    for p in problems:
        print("layering:", p, file=sys.stderr)
    sys.exit(1 if problems else 0)
