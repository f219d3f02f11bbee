"""The latent box's hold on the library (taec.vae.box_fit)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from taec.kinematics import Bicycle
from taec.params import VehicleParams
from taec.skills import diversity as D
from taec.vae.box_fit import box_fit
from taec.vae.model import SkillVAE, VaeConfig, reconstruction_errors

VEH = VehicleParams()


@pytest.fixture(scope="module")
def model_and_states() -> tuple[SkillVAE, torch.Tensor]:
    torch.manual_seed(0)
    model = SkillVAE(VaeConfig(10, 3, 16, 16, Bicycle.from_params(VEH))).eval()
    states = torch.as_tensor(D.reference_set(VEH, 8.0, 10, 5, 5, 3).states, dtype=torch.float32)
    return model, states


def test_share_in_box_is_the_share_of_means_inside_it(model_and_states) -> None:  # type: ignore[no-untyped-def]
    model, states = model_and_states
    with torch.no_grad():
        peak = model.encode(states)[0].abs().amax(-1).numpy()
    box = float(np.median(peak))  # about half the skills on each side
    fit = box_fit(model, states, box, batch_size=7)  # uneven batches
    assert fit["library_in_box"] == pytest.approx(np.mean(peak <= box))
    assert 0.2 < fit["library_in_box"] < 0.8
    assert fit["mu_abs_max_p99"] == pytest.approx(np.quantile(peak, 0.99), rel=1e-5)


def test_a_box_holding_every_mean_changes_nothing(model_and_states) -> None:  # type: ignore[no-untyped-def]
    model, states = model_and_states
    fit = box_fit(model, states, 1e6)
    rec = reconstruction_errors(model, states)
    assert fit["library_in_box"] == 1.0
    assert fit["clipped_ade_m"] == pytest.approx(fit["ade_m"])
    assert fit["ade_m"] == pytest.approx(rec["val_ade_m"], rel=1e-5)
    assert fit["speed_err_mps"] == pytest.approx(rec["val_speed_err_mps"], rel=1e-5)


def test_a_box_of_nothing_decodes_one_skill_for_all(model_and_states) -> None:  # type: ignore[no-untyped-def]
    model, states = model_and_states
    fit = box_fit(model, states, 0.0)
    # every mean clipped to z = 0: the decoder's one skill at v0 = 8 m/s, against all of them
    _, one = model.decode_train(torch.zeros(1, 3), torch.tensor([8.0]))
    err = torch.linalg.norm(one[:, 1:, :2] - states[:, 1:, :2], dim=-1).mean().item()
    assert fit["library_in_box"] == 0.0
    assert fit["clipped_ade_m"] == pytest.approx(err, rel=1e-5)


def test_no_skills_is_an_error(model_and_states) -> None:  # type: ignore[no-untyped-def]
    model, states = model_and_states
    with pytest.raises(ValueError, match="at least one skill"):
        box_fit(model, states[:0], 1.0)
