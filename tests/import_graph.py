"""The package's import graph read from its source (ast): which module imports which, at the top of the file or
inside a function, and which modules bring in a heavy or optional library."""

from __future__ import annotations

import ast
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

HEAVY = frozenset({"sapien", "mani_skill", "torch", "torchvision", "datasets", "ray", "pyarrow", "cv2", "scipy",
                   "numpy", "pycocotools", "mcap", "matplotlib", "huggingface_hub", "jsonschema", "tqdm",
                   "gymnasium", "PIL", "pandas"})
"""Libraries whose import costs start-up time or needs an extra: reasons for an import inside a function."""


@dataclass
class Graph:
    top: dict[str, set[str]] = field(default_factory=dict)  # module -> what its top level imports
    lazy: list[tuple[str, int, list[str]]] = field(default_factory=list)  # (module, line, imported) in functions

    def heavy(self, name: str) -> bool:
        return _heavy(self, name, frozenset())

    def cycles(self, with_lazy: bool) -> list[list[str]]:
        edges = {m: {d for d in deps if d in self.top and d != m} for m, deps in self.top.items()}
        if with_lazy:
            for m, _, targets in self.lazy:
                edges[m] |= {t for t in targets if t in self.top and t != m}
        return _strongly_connected(edges)


def _heavy(g: Graph, name: str, seen: frozenset) -> bool:
    if name.split(".")[0] in HEAVY:
        return True
    if name not in g.top or name in seen:
        return False
    parents = [".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)]
    return any(_heavy(g, d, seen | {name}) for d in (*g.top[name], *parents) if d != name)


def _module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _targets(mods: dict[str, Path], current: str, node: ast.Import | ast.ImportFrom) -> list[str]:
    if isinstance(node, ast.Import):
        return [a.name for a in node.names]
    if node.level:
        base = current.split(".") if mods[current].name == "__init__.py" else current.split(".")[:-1]
        base = base[:len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    return [target, *(f"{target}.{a.name}" for a in node.names if f"{target}.{a.name}" in mods)]


@lru_cache(maxsize=None)
def read_graph(root: Path) -> Graph:
    mods = {_module_name(root, p): p for p in root.rglob("*.py")}
    g = Graph()
    for name, path in mods.items():
        tree = ast.parse(path.read_text())
        g.top[name] = set()
        for node in tree.body:
            blocks = [node] if isinstance(node, (ast.Import, ast.ImportFrom, ast.If, ast.Try)) else []
            for sub in (n for b in blocks for n in ast.walk(b) if isinstance(n, (ast.Import, ast.ImportFrom))):
                g.top[name] |= set(_targets(mods, name, sub))
        for fn in (n for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))):
            for sub in (n for n in ast.walk(fn) if isinstance(n, (ast.Import, ast.ImportFrom))):
                g.lazy.append((name, sub.lineno, _targets(mods, name, sub)))
    return g


def _strongly_connected(edges: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative: the components of more than one module."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    for start in edges:
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out
