"""DataLayout (taec.layout) and dvc.yaml name the same paths, and every stage takes --data."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
import yaml

from taec.layout import DataLayout

REPO = Path(__file__).resolve().parents[1]
DATA = DataLayout(Path("data"))
ITEM = {"horizon": 7, "latent": 3, "name": "roundabout", "scenario": "highway", "method": "sac"}
"""Values substituted for dvc.yaml's ``${item.*}``: distinct, so a swapped one shows."""

# Each stage's outputs must lie in these layout directories (with the ITEM values).
EXPECTED: dict[str, list[Path]] = {
    "generate": [DATA.raw],
    "library": [DATA.library(7)],
    "vae": [DATA.vae(7, 3)],
    "scenario": [DATA.scenario("roundabout")],
    "grid": [DATA.grid],
    "train": [DATA.runs("highway", "sac"), DATA.train_summary("highway", "sac")],
    "ablation": [DATA.ablation(7, 3), DATA.ablation_summary(7, 3)],
    "aggregate": [DATA.report],
}


def _outputs(body: dict) -> list[Path]:
    out = []
    for key in ("outs", "metrics", "plots"):
        for entry in body.get(key, []):
            path = entry if isinstance(entry, str) else next(iter(entry))
            for k, v in ITEM.items():
                path = path.replace(f"${{item.{k}}}", str(v))
            out.append(Path(path))
    return out


def _stages() -> dict[str, dict]:
    return yaml.safe_load((REPO / "dvc.yaml").read_text())["stages"]


def test_every_stage_is_in_the_layout_table() -> None:
    assert set(_stages()) == set(EXPECTED)


@pytest.mark.parametrize("stage", sorted(EXPECTED))
def test_dvc_outputs_lie_where_the_layout_puts_them(stage: str) -> None:
    outs = _outputs(_stages()[stage])
    assert outs, f"{stage}: no outputs in dvc.yaml"
    homes = EXPECTED[stage]
    stray = [str(p) for p in outs if not any(p == h or h in p.parents for h in homes)]
    assert not stray, f"{stage}: dvc.yaml writes {stray}, outside DataLayout's {homes}"


def test_the_vae_and_library_deps_are_the_layout_paths() -> None:
    lib = [d for d in _stages()["library"]["deps"] if d.startswith("data/")]
    assert lib == [str(DATA.raw_trajectories)]
    vae = [d.replace("${item.horizon}", "7") for d in _stages()["vae"]["deps"]]
    assert str(DATA.library(7) / "skills.parquet") in vae
    manifest, train = _stages()["train"]["deps"][:2]
    assert train == "data/vae/T${vae.main_horizon}_z${vae.main_latent_dim}/model.pt"
    # every cell depends on its grid manifest, where DataLayout puts it
    assert manifest == "data/grid/train@${item.scenario}-${item.method}.json"
    assert DATA.grid_manifest("train@highway-sac") == Path(
        manifest.replace("${item.scenario}", "highway").replace("${item.method}", "sac")
    )
    ablation = _stages()["ablation"]["deps"][0].replace("${item.horizon}", "7")
    assert Path(ablation.replace("${item.latent}", "3")) == DATA.grid_manifest("ablation@7-3")
    assert DATA.vae_model(10, 5) == Path("data/vae/T10_z5/model.pt")


@pytest.mark.parametrize("script", sorted((REPO / "stages").glob("*.py")), ids=lambda p: p.stem)
def test_every_stage_takes_the_shared_options(script: Path) -> None:
    """Each stage builds its parser with stage_parser (--params, --data) and adds no path
    option of its own (aggregate's --out, a report elsewhere, is the one exception)."""
    tree = ast.parse(script.read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    assert any(getattr(c.func, "id", None) == "stage_parser" for c in calls), script.name
    options = [
        c.args[0].value
        for c in calls
        if getattr(c.func, "attr", None) == "add_argument" and isinstance(c.args[0], ast.Constant)
    ]
    allowed = {"--horizon", "--latent", "--name", "--scenario", "--method"}
    if script.stem == "aggregate":
        allowed.add("--out")
    assert set(options) <= allowed, f"{script.name}: {sorted(set(options) - allowed)}"
