"""params.yaml is the protocol of the published results: it resolves to the params file
committed beside them (docs/measured/campaign-c4/params.yaml), key by key."""

from __future__ import annotations

from typing import Any

import yaml

from taec.params import Params, load_params
from tests.helpers import REPO, leaves

PUBLISHED = REPO / "docs/measured/campaign-c4/params.yaml"
"""The params every run of the published tables was made with (README, campaign-c4)."""

RECORDING_ONLY = ("recording.",)
"""Key prefixes that change only how much of a run is recorded, never a result: the test
skips them."""

ADDED_SINCE = {
    "methods.sac.lr_final": None,  # null: the constant lr of every campaign run
    "methods.sac.lr_decay_start": 5000,  # not read while lr_final is null
    "methods.sac.lr_decay_end": 10_000,
    "vae.latent_squash": "none",  # the decoder reads the latent itself, as every run did
    "train.workers": None,  # runs at once on one machine: where, not what, a run computes
    "scenarios.sim_core": "fast",  # the compiled traffic core: the reference's trajectories
}
"""Keys params.yaml gained after the campaign ran, at the value that changes no result:
filled into the published file where it lacks them (a key it holds is compared as is)."""


def _with_added_keys(raw: dict[str, Any]) -> dict[str, Any]:
    for key, value in ADDED_SINCE.items():
        node = raw
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node.setdefault(leaf, value)
    return raw


def _differences(ours: dict[str, Any], published: dict[str, Any]) -> list[str]:
    a, b = dict(leaves(ours)), dict(leaves(published))
    return [
        f"{k}: params.yaml {a.get(k, '<absent>')!r}, published {b.get(k, '<absent>')!r}"
        for k in sorted(set(a) | set(b))
        if not k.startswith(RECORDING_ONLY) and a.get(k, "<absent>") != b.get(k, "<absent>")
    ]


def test_params_yaml_is_the_published_protocol() -> None:
    ours = load_params(REPO / "params.yaml").model_dump(mode="json")
    raw = _with_added_keys(yaml.safe_load(PUBLISHED.read_text()))
    published = Params.model_validate(raw).model_dump(mode="json")
    diff = _differences(ours, published)
    assert not diff, (
        "params.yaml and "
        + str(PUBLISHED.relative_to(REPO))
        + " differ at\n  "
        + ("\n  ".join(diff))
    )


def test_the_added_keys_are_new_and_neutral() -> None:
    published = dict(leaves(yaml.safe_load(PUBLISHED.read_text())))
    ours = dict(leaves(load_params(REPO / "params.yaml").model_dump(mode="json")))
    assert not set(ADDED_SINCE) & set(published), "the published file has them: compare them"
    assert {k: ours[k] for k in ADDED_SINCE} == ADDED_SINCE


def test_a_drift_is_reported_by_its_dotted_key() -> None:
    ours = load_params(REPO / "params.yaml").model_dump(mode="json")
    changed = yaml.safe_load(yaml.safe_dump(ours))
    changed["train"]["iterations"] = 123
    changed["recording"]["train_every_episodes"] = 7  # recording only: skipped
    assert _differences(ours, changed) == ["train.iterations: params.yaml 10000, published 123"]
