"""The import rules of docs/architecture.md, checked on the source.

Every module of dxnn_db is parsed with `ast` and every import counts: at module level, inside a
function, under `if TYPE_CHECKING:` (a lazy or type-only import still ties two modules together).
The rules are the data below; a violation is reported as file:line. Entry points written as strings
("module:Class" in the scape registry, the lazy names of dxnn_db/__init__.py) are data, not imports.
"""

from __future__ import annotations

import ast
import functools
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "dxnn_db"

# The floors, bottom to top. A module may import its own floor and the floors below it, never a
# floor above. A name covers that module and every module under it; the longest name covering a
# module decides its floor. "dxnn_db" (the package's face: __init__.py, its version and lazy names)
# covers only dxnn_db/__init__.py.
FLOORS: list[tuple[str, tuple[str, ...]]] = [
    # plain data and helpers that know nothing of the database, the runs or the scapes
    ("leaves", (
        "dxnn_db", "dxnn_db.errors", "dxnn_db.rng", "dxnn_db.catalog", "dxnn_db.jit",
        "dxnn_db.genotype", "dxnn_db.portable", "dxnn_db.records", "dxnn_db.events",
        "dxnn_db.optional", "dxnn_db.leasing", "dxnn_db.store_names",
        "dxnn_db.sims.ports",
        "dxnn_db.analysis.modularity",  # numpy only: the retina scape stores its champion's Q
    )),
    # the hot loop: below the store, so it cannot know the database (DESIGN.md)
    ("runtime", ("dxnn_db.runtime",)),
    ("sims", ("dxnn_db.sims",)),
    ("config", ("dxnn_db.config",)),  # validates the scape options: reads the scape registry
    ("store", ("dxnn_db.store", "dxnn_db.sql_reader")),
    ("models", ("dxnn_db.models",)),
    ("mutators", ("dxnn_db.mutators",)),
    ("evolution", ("dxnn_db.evolution",)),
    ("analysis", ("dxnn_db.analysis",)),
    ("api", ("dxnn_db.api", "dxnn_db.onnx_file")),
    ("cli", ("dxnn_db.cli", "dxnn_db.__main__")),
]  # fmt: skip
# Names of the floor table that need not exist yet (the issue-24 redesign adds them as leaves).
PLANNED: set[str] = set()

# SQL lives behind the door: the store, the tables and their storage objects, the read-only
# queries of the analysis, the mutation operators (SQL edits of one core, DESIGN.md) and the job
# queue's plumbing. The migrations (outside the package) use it too.
SQL_LIBRARY = "sqlalchemy"
SQL_ALLOWED = (
    "dxnn_db.store",
    "dxnn_db.sql_reader",
    "dxnn_db.models",
    "dxnn_db.analysis",
    "dxnn_db.mutators",
    "dxnn_db.evolution.queue",
)

# The lead removes these in the issue-24 redesign. The list can only shrink: a violation not in it
# fails, and so does an entry that no longer occurs.
KNOWN: set[str] = set()


@dataclass(frozen=True)
class Import:
    importer: str  # module name
    target: str  # a module of the package, or the top-level name of an outside library
    where: str  # file:line


def _module_name(root: Path, path: Path) -> str:
    parts = path.relative_to(root.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def sources(root: Path) -> dict[str, Path]:
    # (an installed package may hold a copy of the migrations: scripts, not modules)
    return {
        _module_name(root, p): p
        for p in sorted(root.rglob("*.py"))
        if "migrations" not in p.relative_to(root).parts
    }


@functools.cache
def imports(root: Path) -> list[Import]:
    """Every import of every module: `from X import y` is an import of module X.y when there is
    one, else of X; an outside library is named by its top-level package."""
    modules = sources(root)
    found = []
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join([*parts[: len(parts) - node.level + 1], *filter(None, [base])])
                submodules = [f"{base}.{a.name}" for a in node.names]
                targets = [t for t in submodules if t in modules]
                if len(targets) < len(submodules):
                    targets.append(base)
            else:
                continue
            where = f"{path.relative_to(root.parent)}:{node.lineno}"
            for target in targets:
                if target.split(".")[0] == root.name:
                    while target not in modules and "." in target:
                        target = target.rpartition(".")[0]
                else:
                    target = target.split(".")[0]
                if target != name:
                    found.append(Import(name, target, where))
    return found


def _covering(name: str, names) -> str | None:
    """The longest of `names` that covers module `name` (the root package covers only itself)."""
    covering = [n for n in names if name == n or ("." in n and name.startswith(n + "."))]
    return max(covering, key=len, default=None)


def floor_of(name: str, floors=FLOORS) -> int | None:
    names = {n: level for level, (_, covered) in enumerate(floors) for n in covered}
    best = _covering(name, names)
    return None if best is None else names[best]


Violations = dict[str, list[str]]  # key (as in KNOWN) -> "file:line: what is wrong"


def unplaced_modules(root: Path, floors=FLOORS, planned=PLANNED) -> Violations:
    found: Violations = defaultdict(list)
    modules = sources(root)
    for name, path in modules.items():
        if floor_of(name, floors) is None:
            found[f"{name} has no floor"].append(
                f"{path.relative_to(root.parent)}: {name} has no floor: give it one in FLOORS"
            )
    for _, covered in floors:
        for n in sorted(set(covered) - set(planned)):
            if not any(m == n or m.startswith(n + ".") for m in modules):
                found[f"{n} is no module"].append(f"FLOORS names {n}, which does not exist")
    return found


def floor_climbs(root: Path, floors=FLOORS) -> Violations:
    found: Violations = defaultdict(list)
    for i in imports(root):
        low, high = floor_of(i.importer, floors), floor_of(i.target, floors)
        if low is not None and high is not None and high > low:
            found[f"{i.importer} -> {i.target}"].append(
                f"{i.where}: {i.importer} (floor {floors[low][0]}) imports {i.target}, "
                f"a higher floor ({floors[high][0]})"
            )
    return found


def sql_outside_the_door(root: Path, allowed=SQL_ALLOWED) -> Violations:
    found: Violations = defaultdict(list)
    for i in imports(root):
        if i.target == SQL_LIBRARY and _covering(i.importer, allowed) is None:
            found[f"{i.importer} -> {SQL_LIBRARY}"].append(
                f"{i.where}: {i.importer} imports {SQL_LIBRARY}, which only "
                f"{', '.join(allowed)} may import"
            )
    return found


def cycles(root: Path) -> Violations:
    """Every strongly connected component of more than one module (Tarjan), with the imports
    that close it. A package's __init__ importing its own submodules is how packages work."""
    graph: dict[str, dict[str, str]] = defaultdict(dict)
    for i in imports(root):
        if i.target.split(".")[0] == root.name and not i.target.startswith(i.importer + "."):
            graph[i.importer].setdefault(i.target, i.where)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: Violations = {}

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = [stack.pop()]
            while component[-1] != v:
                component.append(stack.pop())
            if len(component) > 1:
                members = sorted(component)
                found[f"cycle {', '.join(members)}"] = [
                    f"{where}: {a} imports {b}: a cycle of {', '.join(members)}"
                    for a in members
                    for b, where in graph[a].items()
                    if b in members
                ]

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _report(violations: Violations, known: set[str] = KNOWN) -> list[str]:
    return [line for key, lines in sorted(violations.items()) if key not in known for line in lines]


def _assert_none(problems: list[str]) -> None:
    assert not problems, "\n" + "\n".join(problems)  # every one, file:line first


def test_every_module_has_a_floor():
    _assert_none(_report(unplaced_modules(PACKAGE)))


def test_no_import_climbs_a_floor():
    _assert_none(_report(floor_climbs(PACKAGE)))


def test_sql_only_behind_the_door():
    _assert_none(_report(sql_outside_the_door(PACKAGE)))


def test_no_import_cycle_type_only_ones_included():
    _assert_none(_report(cycles(PACKAGE)))


def test_every_known_violation_still_occurs():
    """Remove an entry from KNOWN once its violation is gone."""
    seen = {**floor_climbs(PACKAGE), **sql_outside_the_door(PACKAGE), **cycles(PACKAGE)}
    gone = sorted(KNOWN - set(seen))
    _assert_none([f"KNOWN lists {key!r}, which no longer occurs: remove it" for key in gone])


def _documented_floors() -> list[tuple[str, set[str]]]:
    """The floor table of docs/architecture.md: (floor, module names), in its order."""
    import re

    text = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    table = text[text.index("| floor | modules |") :].split("\n\n", 1)[0].splitlines()[2:]
    floors = []
    for row in table:
        floor, modules = (cell.strip() for cell in row.strip("|").split("|")[:2])
        names = set()
        for name in re.findall(r"`([^`]+)`", modules):
            name = name.removesuffix("/").removesuffix(".py").replace("/", ".")
            names.add(name if name == "dxnn_db" else f"dxnn_db.{name}")
        floors.append((floor, names))
    return floors


def test_the_documented_floors_are_the_checked_ones():
    """docs/architecture.md's table and FLOORS name the same modules on the same floors."""
    checked = [(floor, set(names)) for floor, names in FLOORS]
    assert _documented_floors() == checked


# --- the checker itself, on a package made for it -----------------------------------------------


def _package(tmp_path: Path, files: dict[str, str]) -> Path:
    root = tmp_path / "pkg"
    for name, text in {"__init__.py": "", **files}.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


def test_the_checker_finds_every_kind_of_violation(tmp_path):
    root = _package(
        tmp_path,
        {
            "low.py": "import typing\nif typing.TYPE_CHECKING:\n    from . import high\n",
            "high.py": "def f():\n    from pkg.low import x\n    import sqlalchemy.orm\n",
            "door.py": "from sqlalchemy import select\n",
            "sub/__init__.py": "from .leaf import y\n",
            "sub/leaf.py": "from .. import low\n",
            "stray.py": "",
        },
    )
    floors = [
        ("bottom", ("pkg", "pkg.low", "pkg.sub")),
        ("top", ("pkg.high", "pkg.door", "pkg.gone")),
    ]
    assert dict(floor_climbs(root, floors)) == {
        "pkg.low -> pkg.high": [
            "pkg/low.py:3: pkg.low (floor bottom) imports pkg.high, a higher floor (top)"
        ]
    }
    assert dict(sql_outside_the_door(root, allowed=("pkg.door",))) == {
        "pkg.high -> sqlalchemy": [
            "pkg/high.py:3: pkg.high imports sqlalchemy, which only pkg.door may import"
        ]
    }
    assert cycles(root) == {
        "cycle pkg.high, pkg.low": [
            "pkg/high.py:2: pkg.high imports pkg.low: a cycle of pkg.high, pkg.low",
            "pkg/low.py:3: pkg.low imports pkg.high: a cycle of pkg.high, pkg.low",
        ]
    }
    assert sorted(unplaced_modules(root, floors, planned=set())) == [
        "pkg.gone is no module",
        "pkg.stray has no floor",
    ]
    assert _report(cycles(root), known={"cycle pkg.high, pkg.low"}) == []
