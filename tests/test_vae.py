"""The skill VAE: overfitting, limits by construction, save/load, determinism, resume."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from taec.io import write_parquet
from taec.kinematics import rollout_np
from taec.layout import DataLayout
from taec.params import Params, VaeParams
from taec.skills.compose import generate_raw
from taec.skills.library import build_library, skills_to_frame
from taec.vae.model import SkillVAE, VaeConfig, reconstruction_errors, vae_loss
from taec.vae.train import skills_tensor, train_vae
from tests.helpers import REPO, tiny_dict, write_params


@pytest.fixture(scope="module")
def params() -> Params:
    return Params.model_validate(tiny_dict())


@pytest.fixture(scope="module")
def skills(params):  # type: ignore[no-untyped-def]
    raw = generate_raw(params, progress=False)
    return build_library(raw, 10, params.library.bins)[1]


def test_overfitting_a_handful_of_skills_drives_the_loss_near_zero(params, skills) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(0)
    x = skills_tensor(skills)[torch.linspace(0, skills.n - 1, 8).long()]
    model = SkillVAE(VaeConfig.from_params(params, 10, 5))
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    w = params.vae.loss
    first = None
    for _ in range(1500):
        loss, terms = vae_loss(model(x, sample=False), x, w, beta_kl=0.0)
        first = first or terms["loss"]
        opt.zero_grad()
        loss.backward()
        opt.step()
    errs = reconstruction_errors(model, x)
    assert terms["loss"] < 0.01 * first
    assert errs["val_ade_m"] < 0.05


def test_decoded_skills_respect_the_limits_and_replay_exactly(params) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(1)
    model = SkillVAE(VaeConfig.from_params(params, 10, 5))
    for p in model.parameters():  # large weights push the squashing to its ends
        p.data.mul_(8.0)
    z = 3.0 * torch.randn(4096, 5)
    v0 = torch.rand(4096) * params.vehicle.speed_max_mps
    controls, states = model.decode(z, v0)
    veh = params.vehicle
    assert controls[..., 0].abs().max() <= veh.accel_max_mps2 + 1e-5
    assert controls[..., 1].abs().max() <= veh.steer_max_rad + 1e-6
    assert states[..., 3].min() >= -1e-4
    assert states[..., 3].max() <= veh.speed_max_mps + 1e-4
    # highway-env's clip rules never fire, so replaying the controls gives the states.
    replay = rollout_np(
        states[:, 0].double().numpy(), controls.double().numpy(), model.config.bicycle
    )
    np.testing.assert_allclose(replay, states.double().numpy(), atol=2e-4)
    assert controls.shape == (4096, 10, 2) and states.shape == (4096, 11, 4)


def test_saved_then_loaded_decoder_gives_identical_outputs(params, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    model = SkillVAE(VaeConfig.from_params(params, 10, 5)).eval()
    model.save(tmp_path / "model.pt")
    loaded = SkillVAE.load(tmp_path / "model.pt")
    z, v0 = torch.randn(64, 5), torch.rand(64) * 15.0
    for a, b in zip(model.decode(z, v0), loaded.decode(z, v0), strict=True):
        assert torch.equal(a, b)
    assert loaded.config == model.config
    # the same model gives the same bytes, wherever it is saved (issue 19: the temporary
    # file's random name used to enter torch's archive, so every save had its own md5)
    model.save(tmp_path / "again" / "model.pt")
    assert (tmp_path / "again/model.pt").read_bytes() == (tmp_path / "model.pt").read_bytes()


def test_same_seed_same_metrics(params, skills) -> None:  # type: ignore[no-untyped-def]
    cfg = VaeConfig.from_params(params, 10, 2)
    a = train_vae(skills, cfg, params.vae, seed=3, progress=False).metrics
    b = train_vae(skills, cfg, params.vae, seed=3, progress=False).metrics
    c = train_vae(skills, cfg, params.vae, seed=4, progress=False).metrics
    assert a == b
    assert a["val_ade_m"] != c["val_ade_m"]


def _stage(args: list[str]) -> list[str]:
    return [sys.executable, "stages/vae.py", *args]


def test_killed_training_resumes_from_its_checkpoint(params, skills, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    ref, run = DataLayout(tmp_path / "ref"), DataLayout(tmp_path / "run")
    for layout in (ref, run):
        layout.library(10).mkdir(parents=True)
        write_parquet(skills_to_frame(skills), layout.library(10) / "skills.parquet")
    d = tiny_dict()
    d["vae"].update(epochs=8, checkpoint_every=1)
    prm = write_params(tmp_path / "params.yaml", d)
    common = ["--horizon", "10", "--latent", "2", "--params", str(prm)]
    env = dict(os.environ, PYTHONPATH=str(REPO))

    # Uninterrupted reference.
    ref_out = ref.vae(10, 2)
    subprocess.run(
        _stage([*common, "--data", str(ref.root)]),
        cwd=REPO,
        env=env,
        check=True,
        capture_output=True,
        timeout=600,
    )

    # Killed after its first checkpoint, then run again.
    out, ckpt = run.vae(10, 2), run.vae_checkpoint(10, 2)
    args = _stage([*common, "--data", str(run.root)])
    proc = subprocess.Popen(
        args, cwd=REPO, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.time() + 300
    while not ckpt.exists() and time.time() < deadline and proc.poll() is None:
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert ckpt.exists(), "no checkpoint was written before the kill"
    assert not out.exists(), "a killed run must not leave outputs"
    done = subprocess.run(args, cwd=REPO, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    resumed = int(done.stdout.split("resumed from the checkpoint at epoch ")[1].split()[0])
    assert 1 <= resumed < 8
    assert not ckpt.exists()
    assert json.loads((out / "metrics.json").read_text()) == json.loads(
        (ref_out / "metrics.json").read_text()
    )


def test_stale_checkpoint_is_not_reused(params, skills, tmp_path: Path) -> None:  # type: ignore[no-untyped-def]
    cfg = VaeConfig.from_params(params, 10, 2)
    ckpt = tmp_path / "c.pt"
    train_vae(skills, cfg, params.vae, seed=0, checkpoint=ckpt, progress=False)
    other = VaeParams.model_validate({**params.vae.model_dump(), "lr": 0.0005})
    r = train_vae(skills, cfg, other, seed=0, checkpoint=ckpt, progress=False)
    assert r.resumed_from_epoch == 0


def test_fast_decode_equals_the_differentiable_decoder(params) -> None:  # type: ignore[no-untyped-def]
    torch.manual_seed(2)
    model = SkillVAE(VaeConfig.from_params(params, 10, 5)).eval()
    z, v0 = 2.0 * torch.randn(512, 5), torch.rand(512) * 15.0
    with torch.no_grad():
        c_ref, s_ref = model.decode_train(z, v0)
    c, s = model.decode(z, v0)
    torch.testing.assert_close(c, c_ref, atol=1e-4, rtol=0)
    torch.testing.assert_close(s, s_ref, atol=1e-4, rtol=0)
    # The fused weights follow training updates.
    with torch.no_grad():
        model.head.bias.add_(0.5)
        c_ref2, _ = model.decode_train(z, v0)
    torch.testing.assert_close(model.decode(z, v0)[0], c_ref2, atol=1e-4, rtol=0)


def test_a_squashing_model_decodes_the_tanh_of_its_latent(params, tmp_path) -> None:  # type: ignore[no-untyped-def]
    from taec.vae.box_fit import box_fit

    d = params.model_dump()
    d["vae"]["latent_squash"] = "tanh"
    d["methods"]["latent_box"] = 1.0
    cfg = VaeConfig.from_params(Params.model_validate(d), 10, 3)
    assert cfg.squash and not VaeConfig.from_params(params, 10, 3).squash
    torch.manual_seed(0)
    model = SkillVAE(cfg).eval()
    for p in model.to_posterior.parameters():  # posterior means well beyond +-1
        p.data.mul_(40.0)
    x = torch.as_tensor(rollout_demo_states(), dtype=torch.float32)
    out = model(x, sample=False)
    assert out["mu"].abs().max() > 1.0
    torch.testing.assert_close(out["z"], torch.tanh(out["mu"]))
    torch.testing.assert_close(out["recon"], model.decode_train(out["z"], x[:, 0, 3])[1])
    assert box_fit(model, x, 1.0)["library_in_box"] == 1.0  # tanh: every latent inside
    model.save(tmp_path / "m.pt")
    assert SkillVAE.load(tmp_path / "m.pt").config.squash
    # a model file from before the option reads as not squashing
    old = {k: v for k, v in cfg.to_dict().items() if k != "squash"}
    assert VaeConfig.from_dict(old).squash is False


def rollout_demo_states() -> np.ndarray:
    """Eight straight and turning 1-s skills from 8 m/s: states ``(8, 11, 4)``."""
    from taec.params import VehicleParams
    from taec.skills.diversity import reference_set

    return reference_set(VehicleParams(), 8.0, 10, 3, 3, 2).states[:8]
