"""docs/architecture.md's package table is the truth: every import in ``pedsimkit/`` obeys it.

The checker reads the table (``## Packages``) and walks every module's syntax tree, module-level,
``TYPE_CHECKING`` and function-local imports alike. A failure names ``file:line``, the import and
the rule it breaks:

- **package**: ``pedsimkit.X`` imported from package P needs ``X`` (or a dotted prefix such as
  ``policies.network``) in P's "may import" cell, or in the row ``(every package)``;
- **private**: another package's underscore module (``pedsimkit.behaviors._common``) is never
  imported; the shared top-level helpers (``pedsimkit._atomic``, ...) are listed in the table;
- **third-party**: a module outside the standard library needs its top-level name or a dotted
  prefix (``rsl_rl.env``) in P's "third-party" cell;
- **cycle**: no import cycle between modules of different packages;
- **stale**: every entry of a row is needed by some import (the table says no more than the code);
- **lazy**: a function-local import carries a comment (in its block of imports or on the line above) saying why
  it is not at the top (heavy optional dependency, start-up time, an import cycle).
"""

from __future__ import annotations

import ast
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PACKAGE = REPO / "pedsimkit"
ARCHITECTURE = REPO / "docs" / "architecture.md"
EVERY_PACKAGE = "(every package)"
_TOOL_COMMENT = re.compile(r"(noqa(: [A-Z0-9, ]+)?|type: ignore(\[[^\]]*\])?|pragma: [\w -]+)")
"""Comments for tools, which say nothing about why an import is where it is."""


@dataclass(frozen=True)
class Rule:
    """One row of the table: what a package may import."""

    internal: tuple[str, ...]  # dotted names below pedsimkit: "core", "policies.network", "_atomic"
    third_party: tuple[str, ...]  # dotted prefixes: "numpy", "rsl_rl.env"; "*" = anything


@dataclass(frozen=True)
class Import:
    path: Path
    line: int
    module: str  # absolute dotted name
    local: bool  # inside a function
    commented: bool  # a comment on its line or the line above


def _cell_names(cell: str) -> tuple[str, ...]:
    """The backticked names of a cell, leaving out those in parenthesised explanations."""
    if "everything" in cell:
        return ("*",)
    return tuple(re.findall(r"`([^`]+)`", re.sub(r"\([^()]*\)", "", cell)))


def read_table(text: str) -> dict[str, Rule]:
    """``{package: Rule}`` from the ``## Packages`` table (package names without ``pedsimkit.``)."""
    section = text.split("## Packages", 1)[1].split("\n## ", 1)[0]
    rules: dict[str, Rule] = {}
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if len(cells) != 4 or not cells[0] or set(cells[0]) <= {"-"} or cells[0] == "package":
            continue
        name = cells[0].strip("`")
        name = name.removeprefix("pedsimkit.") if name != "pedsimkit" else ""
        internal = tuple(n.removeprefix("pedsimkit.") for n in _cell_names(cells[2]))
        rules[name] = Rule(internal, _cell_names(cells[3]))
    return rules


def package_of(path: Path) -> str:
    """``pedsimkit/eval/runner.py`` -> ``eval``; top-level modules belong to ``""`` (pedsimkit)."""
    parts = path.relative_to(PACKAGE).parts
    return parts[0] if len(parts) > 1 else ""


def module_name(path: Path) -> str:
    parts = ("pedsimkit", *path.relative_to(PACKAGE).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _resolve(path: Path, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module_name(path).split(".")
    if path.name != "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join([*base, *([node.module] if node.module else [])])


def imports_of(path: Path) -> list[Import]:
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    tree = ast.parse(source)
    local = {
        id(sub)
        for node in ast.walk(tree)
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        for sub in ast.walk(node)
    }

    import_lines = {
        line
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for line in range(node.lineno, (node.end_lineno or node.lineno) + 1)
    }

    def says_why(line: int) -> bool:
        comment = lines[line - 1].partition("#")[2] if 0 < line <= len(lines) else ""
        return bool(_TOOL_COMMENT.sub("", comment).strip(" #"))

    def commented(node: ast.Import | ast.ImportFrom) -> bool:
        """A comment in the block of imports ``node`` belongs to, or on the line just above it."""
        first = node.lineno
        while first - 1 in import_lines or (first - 1 > 0 and not lines[first - 2].strip()):
            first -= 1  # consecutive imports (blank lines between them) share one comment
        last = node.end_lineno or node.lineno
        while last + 1 in import_lines:
            last += 1
        return any(says_why(line) for line in range(first - 1, last + 1))

    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _resolve(path, node)
            # ``from pedsimkit.viz import dataset`` may name a submodule: keep the finest name.
            names = [
                f"{module}.{alias.name}"
                if (PACKAGE.parent / f"{module}.{alias.name}".replace(".", "/")).exists()
                or (PACKAGE.parent / (f"{module}.{alias.name}".replace(".", "/") + ".py")).exists()
                else module
                for alias in node.names
            ]
        else:
            continue
        for name in dict.fromkeys(names):
            found.append(Import(path, node.lineno, name, id(node) in local, commented(node)))
    return found


def _allowed(name: str, allowed: tuple[str, ...]) -> bool:
    return "*" in allowed or any(name == a or name.startswith(a + ".") for a in allowed)


def violations(rules: dict[str, Rule]) -> list[str]:
    """Every import that breaks the table, as ``file:line: import X: rule``."""
    shared = rules.get(EVERY_PACKAGE, Rule((), ()))
    problems = []
    for path in sorted(PACKAGE.rglob("*.py")):
        package = package_of(path)
        where = path.relative_to(REPO)
        rule = rules.get(package)
        if rule is None:
            problems.append(f"{where}:1: package {package or 'pedsimkit'!r} has no row in docs/architecture.md")
            continue
        for imp in imports_of(path):
            head = f"{where}:{imp.line}: import {imp.module}"
            if imp.local and not imp.commented:
                problems.append(f"{head}: lazy: a function-local import needs a comment saying why")
            top = imp.module.split(".")[0]
            if top == "pedsimkit":
                inner = imp.module.removeprefix("pedsimkit").removeprefix(".")
                target = inner.split(".")[0]
                if target == package and package:
                    continue
                if any(part.startswith("_") for part in inner.split(".")[1:]):
                    problems.append(f"{head}: private: another package's underscore module")
                elif not _allowed(inner, rule.internal + shared.internal):
                    problems.append(f"{head}: package: {package or 'pedsimkit'} may not import {target}")
            elif top not in sys.stdlib_module_names and not _allowed(imp.module, rule.third_party + shared.third_party):
                problems.append(f"{head}: third-party: {top} is not in {package or 'pedsimkit'}'s row")
    return problems


def unused_permissions(rules: dict[str, Rule]) -> list[str]:
    """Table entries no import needs (a stale row says more than the code does)."""
    used: dict[str, set[str]] = {name: set() for name in rules}
    shared = rules.get(EVERY_PACKAGE, Rule((), ()))
    for path in PACKAGE.rglob("*.py"):
        package = package_of(path)
        rule = rules.get(package, Rule((), ()))
        for imp in imports_of(path):
            inner = imp.module.removeprefix("pedsimkit").removeprefix(".")
            internal = imp.module.split(".")[0] == "pedsimkit"
            allowed = (rule.internal + shared.internal) if internal else (rule.third_party + shared.third_party)
            target = inner if internal else imp.module
            used[package] |= {a for a in allowed if target == a or target.startswith(a + ".")}
    return [
        f"docs/architecture.md: {name or 'pedsimkit'} may import {entry}, but nothing does"
        for name, rule in rules.items()
        for entry in rule.internal + rule.third_party
        if name != EVERY_PACKAGE and entry != "*" and entry not in used[name]
    ]


def cross_package_cycles() -> list[str]:
    """Import cycles (any import, lazy ones too) whose modules lie in more than one package."""
    graph: dict[str, set[str]] = {}
    for path in PACKAGE.rglob("*.py"):
        graph[module_name(path)] = set()
    for path in PACKAGE.rglob("*.py"):
        source = module_name(path)
        for imp in imports_of(path):
            target = imp.module
            while target and target not in graph:
                target = target.rpartition(".")[0]
            if target and target != source:
                graph[source].add(target)
    # Tarjan's strongly connected components, iteratively.
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(component)

    def package(module: str) -> str:
        parts = module.split(".")
        return parts[1] if len(parts) > 2 or (len(parts) == 2 and (PACKAGE / parts[1]).is_dir()) else ""

    return ["cycle: " + " <-> ".join(sorted(c)) for c in components if len(c) > 1 and len({package(m) for m in c}) > 1]


def test_the_table_names_every_package() -> None:
    rules = read_table(ARCHITECTURE.read_text(encoding="utf-8"))
    packages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert packages <= set(rules), f"packages without a row: {sorted(packages - set(rules))}"
    assert EVERY_PACKAGE in rules and "" in rules


def test_every_import_obeys_the_architecture_table() -> None:
    problems = violations(read_table(ARCHITECTURE.read_text(encoding="utf-8")))
    assert not problems, "docs/architecture.md's table is broken by:\n" + "\n".join(problems)


def test_the_table_allows_nothing_unused() -> None:
    stale = unused_permissions(read_table(ARCHITECTURE.read_text(encoding="utf-8")))
    assert not stale, "remove these from the table (or say why they stay):\n" + "\n".join(stale)


def test_no_import_cycle_crosses_packages() -> None:
    cycles = cross_package_cycles()
    assert not cycles, "\n".join(cycles)


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("from pedsimkit.behaviors._common import preferred_velocity\n", "private"),
        ("from pedsimkit.eval.runner import evaluate\n", "package: policies may not import eval"),
        ("import cv2\n", "third-party: cv2"),
        ("def f():\n    import torch\n", "lazy"),
    ],
)
def test_the_checker_catches(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, source: str, expected: str) -> None:
    """The checker fails on each kind of break (a package copy with one bad module added)."""
    fake = tmp_path / "pedsimkit"
    (fake / "policies").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "policies" / "__init__.py").write_text("")
    (fake / "policies" / "bad.py").write_text(source)
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    monkeypatch.setattr(sys.modules[__name__], "REPO", tmp_path)
    problems = violations(read_table(ARCHITECTURE.read_text(encoding="utf-8")))
    assert len(problems) == 1 and "pedsimkit/policies/bad.py:" in problems[0] and expected in problems[0], problems


def test_the_checker_finds_a_cross_package_cycle(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    fake = tmp_path / "pedsimkit"
    for package, body in (("eval", "def f():\n    from pedsimkit.policies import a  # x\n"), ("policies", "")):
        (fake / package).mkdir(parents=True)
        (fake / package / "__init__.py").write_text("")
        (fake / package / "a.py").write_text(body)
    (fake / "__init__.py").write_text("")
    (fake / "policies" / "a.py").write_text("from pedsimkit.eval import a\n")
    monkeypatch.setattr(sys.modules[__name__], "PACKAGE", fake)
    assert cross_package_cycles() == ["cycle: pedsimkit.eval.a <-> pedsimkit.policies.a"]
