"""Every module a stage can run is among that stage's DVC deps.

DVC reruns a stage only when one of its listed deps changes; a module it imports but
does not list can change the stage's outputs without DVC noticing. The lists in
dvc.yaml are hand-written and had drifted (issue 16). This test follows each stage's
imports statically, through every ``taec`` module it reaches (imports inside functions
included, ``if TYPE_CHECKING:`` blocks not: they never run), and requires each module
file to be a dep or to lie under a dep folder.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]

DOC_ONLY_INITS = (REPO / "taec/__init__.py", REPO / "taec/vae/__init__.py")
EXEMPT = {*DOC_ONLY_INITS, REPO / "taec/params.py"}
"""Not deps, on purpose. ``taec/__init__.py`` and ``taec/vae/__init__.py`` hold a
docstring (and ``__version__``) only (checked below). ``taec/params.py`` is the schema:
stages track the params they read instead, so that a new key elsewhere does not rerun a
day of training (dvc.yaml's header)."""


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _module_file(module: str) -> Path | None:
    """The file of ``taec.a.b`` (a module or a package's ``__init__``), if it exists."""
    base = REPO.joinpath(*module.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def _imported_modules(path: Path) -> set[str]:
    """Every ``taec`` module named by an import in ``path`` that can run."""
    out: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _is_type_checking(node.test):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name.split(".")[0] == "taec")
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] == "taec":
                out.add(node.module)
                for alias in node.names:  # `from taec import diversity` names a module
                    if _module_file(f"{node.module}.{alias.name}") is not None:
                        out.add(f"{node.module}.{alias.name}")
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(ast.parse(path.read_text(), filename=str(path)))
    return out


def reachable_files(script: Path) -> set[Path]:
    """The ``taec`` files that running ``script`` can execute (packages' ``__init__`` too)."""
    seen: set[Path] = set()
    todo = [script]
    while todo:
        path = todo.pop()
        for module in _imported_modules(path):
            parts = module.split(".")
            for k in range(1, len(parts) + 1):  # importing a.b.c runs a and a.b first
                f = _module_file(".".join(parts[:k]))
                if f is not None and f not in seen:
                    seen.add(f)
                    todo.append(f)
    return seen


def _stages() -> list[tuple[str, Path, list[str]]]:
    """``(name, script, deps)`` of every dvc.yaml stage (a foreach stage once)."""
    spec = yaml.safe_load((REPO / "dvc.yaml").read_text())
    out = []
    for name, stage in spec["stages"].items():
        body = stage.get("do", stage)
        script = re.search(r"python (stages/\w+\.py)", body["cmd"])
        assert script, f"{name}: no `python stages/<name>.py` in its cmd"
        deps = [d if isinstance(d, str) else next(iter(d)) for d in body.get("deps", [])]
        out.append((name, REPO / script.group(1), deps))
    return out


@pytest.mark.parametrize("name, script, deps", _stages(), ids=[s[0] for s in _stages()])
def test_every_module_a_stage_runs_is_a_dep(name: str, script: Path, deps: list[str]) -> None:
    dep_paths = [REPO / d for d in deps if "${" not in d]
    assert script in dep_paths, f"{name}: its own script {script.name} is not a dep"

    def covered(p: Path) -> bool:
        return any(p == d or d in p.parents for d in dep_paths)

    missing = sorted(
        str(p.relative_to(REPO)) for p in reachable_files(script) - EXEMPT if not covered(p)
    )
    assert not missing, f"dvc.yaml stage {name!r} runs these but does not list them: {missing}"


def test_the_follower_sees_imports_inside_functions_and_skips_type_checking() -> None:
    # taec.skills.diversity imports the VAE only for type checking, torch inside a function;
    # the vae stage imports taec.vae.train, which imports taec.vae.model at the top.
    assert REPO / "taec/vae/model.py" not in reachable_files(REPO / "taec/skills/diversity.py")
    assert REPO / "taec/vae/model.py" in reachable_files(REPO / "stages/vae.py")
    assert REPO / "taec/io.py" in reachable_files(REPO / "stages/generate.py")


@pytest.mark.parametrize("init", DOC_ONLY_INITS, ids=lambda p: str(p.relative_to(REPO)))
def test_exempt_init_holds_no_code(init: Path) -> None:
    tree = ast.parse(init.read_text())
    body = tree.body
    assert isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
    rest = body[1:]
    assert all(
        isinstance(s, ast.Assign) and [t.id for t in s.targets] == ["__version__"]  # type: ignore[attr-defined]
        for s in rest
    ), f"{init} now runs code: make it a dep of every stage that imports it, not exempt"
