"""The house's layers contract: velgain's own imports, deferred ones included, point down.

The floors below list the package's parts bottom-up (DESIGN.md §1, docs/layout.md). A module
may import modules of lower floors and, within its own floor, only modules of its own part
(a part is a top-level module or package of ``velgain_cli``); the import graph has no circle.
Read from the code's own ``import`` statements wherever they stand (inside functions too).
"""

from __future__ import annotations

import ast
import functools
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "velgain_cli"

#: bottom-up; the parts on one floor are independent of each other
FLOORS: list[tuple[str, ...]] = [
    ("errors", "status", "names", "version"),
    ("arguments",),
    ("values", "runtime", "mapping"),
    ("gainmath",),
    ("model",),
    ("spec", "signs"),
    ("dynamics",),
    ("problem",),
    ("mappings",),
    ("bind",),
    ("evaluate",),
    ("configurations", "parameters"),
    ("grid",),
    ("verify", "check"),
    ("outputs",),
    ("api_grid",),
    ("api",),
    ("design",),
    ("balance", "stance"),
    ("hyq",),
    ("plots",),
    ("view",),
    ("cli",),
    ("__main__", "__init__"),
]


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path, root: Path, modules: set[str]) -> set[str]:
    """velgain modules that ``path`` imports anywhere in its text (absolute or relative)."""
    me = module_name(path, root)
    pkg = me if path.name == "__init__.py" else me.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == root.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            if mod.split(".")[0] != root.name:
                continue
            for a in node.names:
                out.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in modules else mod)
    out.discard(me)
    return out


@functools.lru_cache(maxsize=8)
def graph(root: Path = PACKAGE) -> dict[str, set[str]]:
    files = {module_name(p, root): p for p in root.rglob("*.py")}
    return {m: imports_of(p, root, set(files)) for m, p in files.items()}


def part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def floor_of(module: str) -> int:
    name = part(module)
    for k, floor in enumerate(FLOORS):
        if name in floor:
            return k
    raise KeyError(f"{module}: its part {name!r} is on no floor of the contract")


def violations(g: dict[str, set[str]]) -> list[str]:
    """Upward imports and imports across independent parts of one floor."""
    out = []
    for m, deps in sorted(g.items()):
        for d in sorted(deps):
            if part(m) == "__init__" and d.count(".") == 1 and m == "velgain_cli":
                continue
            fm, fd = floor_of(m), floor_of(d)
            if fd > fm or (fd == fm and part(d) != part(m)):
                out.append(f"{m} (floor {fm}) imports {d} (floor {fd})")
    return out


def circles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g.get(v, ()):
            if w not in g:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return found


def test_every_part_is_on_a_floor():
    for m in graph():
        floor_of(m)


def test_no_upward_import():
    assert violations(graph()) == []


def test_no_import_circle():
    assert circles(graph()) == []


def test_no_module_over_500_lines():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text(encoding="utf-8").splitlines())) > 500}
    assert long == {}


def _tree(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "velgain_cli"
    for rel, text in files.items():
        p = root / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return root


def test_the_contract_catches_an_upward_import_even_deferred(tmp_path):
    root = _tree(tmp_path, {
        "__init__.py": "",
        "errors.py": "",
        "model/__init__.py": "from velgain_cli.errors import X\n",
        "model/load.py": "def f():\n    from velgain_cli.api import gains\n",
        "api.py": "from velgain_cli.model import load\n",
    })
    g = graph(root)
    assert g["velgain_cli.model.load"] == {"velgain_cli.api"}
    assert violations(g) == ["velgain_cli.model.load (floor 4) imports velgain_cli.api (floor 16)"]


def test_the_contract_catches_a_circle_and_a_sideways_import(tmp_path):
    root = _tree(tmp_path, {
        "__init__.py": "",
        "verify.py": "from velgain_cli import check\n",
        "check.py": "def f():\n    from . import verify\n",
    })
    g = graph(root)
    assert circles(g) == [["velgain_cli.check", "velgain_cli.verify"]]
    assert len(violations(g)) == 2


def test_the_contract_refuses_a_part_on_no_floor(tmp_path):
    root = _tree(tmp_path, {"__init__.py": "", "newthing.py": ""})
    with pytest.raises(KeyError, match="newthing"):
        floor_of(next(m for m in graph(root) if m.endswith("newthing")))


def test_the_layout_page_names_every_part_and_floor():
    """docs/layout.md (the house for a reader) names every part of the package, in floor order."""
    page = (PACKAGE.parent / "docs" / "layout.md").read_text(encoding="utf-8")
    tree = page[page.index("```"):page.index("```", page.index("```") + 3)]
    parts = sorted({part(m) for m in graph()} - {"__init__", "__main__"})
    missing = [p for p in parts
               if f"{p}/" not in tree and f"{p}.py" not in tree]
    assert missing == []
    # bottom-up: the first mention of each floor's first part comes after the floor below's
    def first(p: str) -> int:
        hits = [i for i in (tree.find(f"  {p}/"), tree.find(f"  {p}.py"), tree.find(f" {p}.py"))
                if i >= 0]
        return min(hits)
    order = [first(f[0]) for f in FLOORS if f[0] in parts]
    assert order == sorted(order)
