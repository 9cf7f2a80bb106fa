"""The package's shape: its modules import each other without a circle."""
import ast
from pathlib import Path

PKG = Path(__file__).resolve().parent.parent / "vs_paper"


def import_graph(pkg: Path = PKG) -> dict[str, set[str]]:
    """``{module: vs_paper modules it imports}`` from the AST of ``pkg/*.py``, imports inside functions
    (lazy ones) included. The package ``__init__`` is left out: every submodule import runs it."""
    mods = {p.stem for p in pkg.glob("*.py")} - {"__init__"}
    graph = {}
    for path in sorted(pkg.glob("*.py")):
        if path.stem == "__init__":
            continue
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.ImportFrom):
                # a relative import (``from . import x``, ``from .x import y``) is one inside vs_paper
                base = "vs_paper" + (f".{node.module}" if node.module else "") if node.level else node.module or ""
                if base == "vs_paper":  # from vs_paper import checkpoint, paper
                    deps |= {a.name for a in node.names if a.name in mods}
                elif base.startswith("vs_paper."):
                    deps.add(base.split(".")[1])
            elif isinstance(node, ast.Import):
                deps |= {a.name.split(".")[1] for a in node.names if a.name.startswith("vs_paper.")}
        graph[path.stem] = deps - {path.stem}
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` as ``[a, b, ..., a]``, or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(m):
        state[m] = 1
        path.append(m)
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                return path[path.index(d):] + [d]
            if d not in state and (c := visit(d)):
                return c
        path.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (c := visit(m)):
            return c
    return None


def test_find_cycle_finds_a_circle_through_a_lazy_import(tmp_path):
    (tmp_path / "a.py").write_text("from vs_paper import b\n")
    (tmp_path / "b.py").write_text("def f():\n    from vs_paper.c import x\n")
    (tmp_path / "c.py").write_text("import vs_paper.a\n")
    (tmp_path / "d.py").write_text("from vs_paper import paper\n")
    g = import_graph(tmp_path)
    assert g == {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}
    assert find_cycle(g) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_vs_paper_import_graph_has_no_cycle():
    g = import_graph()
    assert {"train", "checkpoint", "report", "pipeline", "config"} <= set(g)  # it read the real package
    assert "checkpoint" in g["train"] and "config" in g["checkpoint"]
    assert find_cycle(g) is None, f"import circle: {' -> '.join(find_cycle(g))}"
