"""The library's layering: each package imports only from those below it (no cycles).

Runtime imports, at module level or inside functions, as ``tests/test_dvc_deps.py``
follows them (``TYPE_CHECKING`` blocks excepted). A new package must be given its floor.
"""

from __future__ import annotations

from pathlib import Path

from tests.test_dvc_deps import _imported_modules, _module_file

REPO = Path(__file__).resolve().parents[1]

FLOORS = [
    (
        "params",
        "io",
        "inputs",
        "figures",
        "layout",
        "kinematics",
        "curves",
        "executor",
        "storage",
        "malloc",
        "provenance",
        "profiles",
    ),
    ("skills",),  # paper III-A
    ("vae",),  # III-B
    ("envs",),
    ("recording",),
    ("methods",),  # III-C
    ("grid", "plan"),  # every run of every cell at once, and the plan before it
    ("report",),
]
"""Bottom to top; a package may import its own floor's and lower floors' packages."""


def _package(path: Path) -> str:
    rel = path.relative_to(REPO / "taec")
    return rel.parts[0] if len(rel.parts) > 1 else rel.stem


def _edges() -> set[tuple[str, str]]:
    out = set()
    for f in (REPO / "taec").rglob("*.py"):
        for m in _imported_modules(f):
            g = _module_file(m)
            if g is not None and g != f and (REPO / "taec") in g.parents:
                if _package(f) != _package(g):
                    out.add((_package(f), _package(g)))
    return out


def test_every_package_has_a_floor() -> None:
    known = {p for floor in FLOORS for p in floor}
    packages = {_package(f) for f in (REPO / "taec").rglob("*.py")} - {"__init__"}
    assert packages <= known, f"give these a floor in FLOORS: {sorted(packages - known)}"


def test_no_package_imports_from_a_higher_floor() -> None:
    floor = {p: i for i, group in enumerate(FLOORS) for p in group}
    upward = sorted((a, b) for a, b in _edges() if floor[a] < floor[b])
    assert not upward, f"imports from a higher floor: {upward}"
