"""The house rules, checked on the source (ast and text only: no JAX, nothing compiled): no import circle
among vs_paper's modules, no function over 80 lines, at most 10 noqa and each says why, a README of at
most 160 lines, and docs/library.md naming every module."""
import ast
import io
import re
import tokenize
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "vs_paper"
PYTHON_DIRS = ("vs_paper", "tests", "scripts", "benchmarks", "examples", "notebooks")
MAX_LINES = 80
#: functions of the lead's files (issue 49 item 2) over MAX_LINES for now; the lead empties this list
OVER_LONG_FOR_NOW: set[str] = set()


def module_name(path: Path, pkg: Path = PKG) -> str:
    parts = path.relative_to(pkg.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules(pkg: Path) -> dict[str, Path]:
    return {module_name(p, pkg): p for p in sorted(pkg.rglob("*.py"))}


def _imported(node, here: str, is_pkg: bool, mods) -> set[str]:
    """The package modules ``node`` (an import statement in module ``here``) imports."""
    root = next(iter(mods)).split(".")[0]
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        if node.level:  # relative: from the module's package, one level up per dot beyond the first
            base = here.split(".") if is_pkg else here.split(".")[:-1]
            base = base[:len(base) - node.level + 1]
            module = ".".join(base + ([node.module] if node.module else []))
        else:
            module = node.module or ""
        names = [module] + [f"{module}.{a.name}" for a in node.names]  # from pkg import submodule
    out = set()
    for n in names:
        while n and n not in mods:  # a name inside a module: the module
            n = n.rpartition(".")[0]
        if n and n != root:  # the package __init__ runs for every submodule import: not an edge
            out.add(n)
    return out - {here}


def import_graphs(pkg: Path = PKG) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """``(module-level, function-level)`` import graphs of ``pkg``: ``{module: package modules it imports}``.
    Module level: what importing the module runs (class bodies and ``if``/``try`` blocks included;
    ``if TYPE_CHECKING:`` left out); function level: the imports inside functions (lazy ones)."""
    mods = _modules(pkg)
    top: dict[str, set[str]] = {}
    lazy: dict[str, set[str]] = {}
    for name, path in mods.items():
        top[name], lazy[name] = set(), set()
        is_pkg = path.name == "__init__.py"

        def walk(node, in_function, typing_only=False):
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.Import, ast.ImportFrom)) and not typing_only:
                    (lazy if in_function else top)[name] |= _imported(child, name, is_pkg, mods)
                elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
                    walk(child, True)
                elif isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                    walk(child, in_function, typing_only=True)
                else:
                    walk(child, in_function, typing_only)

        walk(ast.parse(path.read_text(), str(path)), False)
    return top, lazy


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of ``graph`` as ``[a, b, ..., a]``, or None."""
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


def long_functions(pkg: Path = PKG, limit: int = MAX_LINES) -> dict[str, int]:
    """``{module.function: lines}`` of every function (methods and nested ones too) longer than ``limit``
    lines, its decorators left out, its docstring counted."""
    out = {}
    for name, path in _modules(pkg).items():
        tree = ast.parse(path.read_text(), str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > limit:
                    out[f"{name}.{node.name}"] = n
    return out


def noqa_lines(root: Path = ROOT) -> list[tuple[str, int, str, str]]:
    """``(file, line number, the line, the line above)`` of every ``# noqa`` in the repo's Python."""
    out = []
    for d in PYTHON_DIRS:
        for path in sorted((root / d).rglob("*.py")):
            text = path.read_text()
            lines = text.splitlines()
            for tok in tokenize.generate_tokens(io.StringIO(text).readline):
                if tok.type == tokenize.COMMENT and re.search(r"#\s*noqa", tok.string, re.I):  # a comment, not a string
                    i = tok.start[0] - 1
                    out.append((str(path.relative_to(root)), i + 1, lines[i], lines[i - 1] if i else ""))
    return out


def _has_reason(line: str, above: str) -> bool:
    """A reason after the codes on the line (`# noqa: E731 - why`, `# noqa: F401  (why)`) or a comment above
    that names the code."""
    m = re.search(r"# noqa:\s*([A-Z]+\d+(?:,\s*[A-Z]+\d+)*)(.*)$", line)
    if not m:
        return False
    codes, rest = m.group(1).replace(" ", "").split(","), m.group(2).strip(" -—(")
    return bool(re.search(r"\w{3}", rest)) or (above.strip().startswith("#") and all(c in above for c in codes))


# ---- the checks' own tests: each finds what it is for ---------------------------------------------------
def _package(tmp_path, files: dict[str, str]) -> Path:
    pkg = tmp_path / "pkg"
    for rel, text in {"__init__.py": "", **files}.items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_text(text)
    return pkg


def test_the_graphs_tell_module_level_from_function_level_imports(tmp_path):
    pkg = _package(tmp_path, {
        "a.py": "from pkg import b\n", "b.py": "def f():\n    from pkg.sub.c import x\n",
        "sub/__init__.py": "", "sub/c.py": "from .. import a\nimport pkg.b\n",
        "d.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg import a\n"
                "try:\n    import pkg.sub\nexcept ImportError:\n    pass\n"})
    top, lazy = import_graphs(pkg)
    assert top == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": set(), "pkg.sub": set(), "pkg.sub.c": {"pkg.a", "pkg.b"},
                   "pkg.d": {"pkg.sub"}}
    assert lazy["pkg.b"] == {"pkg.sub.c"} and not any(lazy[m] for m in lazy if m != "pkg.b")
    assert find_cycle(top) is None
    both = {m: top[m] | lazy[m] for m in top}
    assert find_cycle(both) == ["pkg.a", "pkg.b", "pkg.sub.c", "pkg.a"]


def test_long_functions_counts_the_def_with_its_docstring(tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(77))
    pkg = _package(tmp_path, {"m.py": f'def ok():\n    """doc"""\n{body}\n\n\nclass C:\n    def long(self):\n'
                                      f'        """doc\n\n        more"""\n{body.replace("    ", "        ")}\n'})
    assert long_functions(pkg) == {"pkg.m.long": 81}  # ok: 79 lines


def test_a_noqa_reason_is_on_the_line_or_above():
    assert _has_reason("x = 1  # noqa: E731 - float32 prints long", "")
    assert _has_reason("import a  # noqa: F401  (its import prints)", "")
    assert _has_reason("eval(x)  # noqa: S307", "    # S307: our own annotation, no builtins")
    assert not _has_reason("x = 1  # noqa: E731", "")
    assert not _has_reason("x = 1  # noqa: E731", "# a comment about something else")
    assert not _has_reason("x = 1  # noqa", "")


# ---- the rules on this repository ------------------------------------------------------------------------
def test_no_import_circle_among_vs_paper_modules():
    top, lazy = import_graphs()
    assert {"vs_paper.training.trainer", "vs_paper.checkpoint", "vs_paper.jobs"} <= set(top)  # it read the package
    assert "vs_paper.checkpoint" in top["vs_paper.training.trainer"] and "vs_paper.experiments" in top["vs_paper.jobs"]
    cycle = find_cycle(top)
    assert cycle is None, f"import circle: {' -> '.join(cycle)}"


def test_no_function_in_vs_paper_over_80_lines():
    over = long_functions()
    assert set(over) <= OVER_LONG_FOR_NOW, {k: v for k, v in over.items() if k not in OVER_LONG_FOR_NOW}
    # a function that got short again leaves the allow-list
    assert set(over) == OVER_LONG_FOR_NOW, f"no longer over {MAX_LINES} lines: {OVER_LONG_FOR_NOW - set(over)}"


def test_at_most_ten_noqa_each_with_its_reason():
    found = noqa_lines()
    assert len(found) <= 10, "\n".join(f"{f}:{n}: {line.strip()}" for f, n, line, _ in found)
    silent = [f"{f}:{n}" for f, n, line, above in found if not _has_reason(line, above)]
    assert not silent, f"noqa without a reason: {silent}"


def test_readme_is_at_most_160_lines_and_links_the_contributing_guide():
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 160
    assert "(CONTRIBUTING.md)" in readme and (ROOT / "CONTRIBUTING.md").is_file()


def test_library_md_names_every_module():
    text = (ROOT / "docs" / "library.md").read_text()
    paths = [p.relative_to(PKG).as_posix() for p in sorted(PKG.rglob("*.py"))]
    missing = [p for p in paths if not re.search(rf"(?<![\w/]){re.escape(p)}\b", text)]
    assert len(paths) > 40 and not missing, f"docs/library.md does not name {missing}"
