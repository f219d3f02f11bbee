"""Training the skill VAE, with seeded splits, progress, and checkpoints that resume."""

from __future__ import annotations

import hashlib
import json
import random
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from taec.io import write_torch
from taec.params import VaeParams
from taec.skills.library import Skills
from taec.vae.model import SkillVAE, VaeConfig, reconstruction_errors, vae_loss

__all__ = ["TrainResult", "skills_tensor", "split_indices", "pick_device", "train_vae"]


@dataclass
class TrainResult:
    """A trained model, its validation metrics and per-epoch curves."""

    model: SkillVAE
    metrics: dict[str, Any]
    curves: list[dict[str, float]] = field(default_factory=list)
    val_states: torch.Tensor | None = None
    resumed_from_epoch: int = 0


def skills_tensor(skills: Skills) -> torch.Tensor:
    """Skill states as float32 ``(n, T + 1, 4)``: x, y, heading, v."""
    arr = np.stack([skills.x, skills.y, skills.heading, skills.v], axis=-1)
    return torch.from_numpy(arr.astype(np.float32))


def split_indices(n: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """A seeded permutation split: ``(train_idx, val_idx)``, each sorted."""
    perm = np.random.default_rng(seed).permutation(n)
    n_val = max(1, int(round(n * val_fraction)))
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


def pick_device(choice: str) -> torch.device:
    """``auto`` gives CUDA when present, else CPU; ``cuda`` fails clearly without one."""
    if choice == "cuda" and not torch.cuda.is_available():
        raise RuntimeError("vae.device is 'cuda' but no CUDA device is available")
    if choice == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(choice)


def _fingerprint(cfg: VaeConfig, vp: VaeParams, seed: int, data: torch.Tensor) -> str:
    """Hash of everything that determines training, so a stale checkpoint is never reused."""
    h = hashlib.sha256()
    h.update(json.dumps([cfg.to_dict(), vp.model_dump(), seed], sort_keys=True).encode())
    h.update(data.numpy().tobytes())
    return h.hexdigest()


def _seed_everything(seed: int) -> None:
    random.seed(seed)
    torch.manual_seed(seed)


def train_vae(
    skills: Skills,
    config: VaeConfig,
    vp: VaeParams,
    seed: int,
    checkpoint: Path | None = None,
    progress: bool = True,
) -> TrainResult:
    """Train one VAE; resume from ``checkpoint`` when it matches this exact setup.

    A checkpoint (model, optimiser, RNG states, curves) is written atomically every
    ``vp.checkpoint_every`` epochs. Determinism: on CPU, the same inputs give the same
    weights and metrics, whether or not the run was interrupted and resumed.

    Returns:
        :class:`TrainResult` with validation metrics (see
        :func:`taec.vae.model.reconstruction_errors`) plus ``train_seconds`` and ``epochs``.
    """
    _seed_everything(seed)
    device = pick_device(vp.device)
    data = skills_tensor(skills)
    train_idx, val_idx = split_indices(data.shape[0], vp.val_fraction, seed)
    train, val = data[train_idx].to(device), data[val_idx]
    model = SkillVAE(config).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=vp.lr)
    # Cosine decay to zero over the run: the last epochs settle instead of oscillating.
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=vp.epochs)
    gen = torch.Generator().manual_seed(seed)
    curves: list[dict[str, float]] = []
    start_epoch, elapsed = 0, 0.0
    fp = _fingerprint(config, vp, seed, data)

    if checkpoint is not None and checkpoint.exists():
        blob = torch.load(checkpoint, map_location=device, weights_only=False)
        if blob.get("fingerprint") == fp:
            model.load_state_dict(blob["model"])
            opt.load_state_dict(blob["optimizer"])
            sched.load_state_dict(blob["scheduler"])
            gen.set_state(blob["generator"])
            torch.set_rng_state(blob["torch_rng"])
            curves = blob["curves"]
            start_epoch = blob["epoch"]
            elapsed = blob["elapsed_s"]

    n = train.shape[0]
    bar = tqdm(
        total=vp.epochs,
        initial=start_epoch,
        desc=f"vae T{config.horizon} z{config.latent_dim}",
        unit="epoch",
        disable=not progress,
    )
    t0 = time.perf_counter() - elapsed
    for epoch in range(start_epoch, vp.epochs):
        model.train()
        perm = torch.randperm(n, generator=gen)
        sums: dict[str, float] = {}
        batches = 0
        for a in range(0, n, vp.batch_size):
            x = train[perm[a : a + vp.batch_size].to(device)]
            out = model(x)
            loss, terms = vae_loss(out, x, vp.loss, vp.beta_kl)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            opt.step()
            for k, v in terms.items():
                sums[k] = sums.get(k, 0.0) + v
            batches += 1
        sched.step()
        val_m = reconstruction_errors(model, val)
        row = {
            "epoch": epoch + 1,
            **{f"train_{k}": v / batches for k, v in sums.items()},
            **{
                k: val_m[k]
                for k in (
                    "val_ade_m",
                    "val_fde_m",
                    "val_heading_err_rad",
                    "val_speed_err_mps",
                    "val_kl",
                )
            },
        }
        curves.append(row)
        bar.set_postfix(ade=f"{val_m['val_ade_m']:.3f}", fde=f"{val_m['val_fde_m']:.3f}")
        bar.update()
        done = epoch + 1
        if checkpoint is not None and (done % vp.checkpoint_every == 0 or done == vp.epochs):
            write_torch(
                {
                    "fingerprint": fp,
                    "model": model.state_dict(),
                    "optimizer": opt.state_dict(),
                    "scheduler": sched.state_dict(),
                    "generator": gen.get_state(),
                    "torch_rng": torch.get_rng_state(),
                    "curves": curves,
                    "epoch": done,
                    "elapsed_s": time.perf_counter() - t0,
                },
                checkpoint,
            )
    bar.close()
    metrics: dict[str, Any] = dict(reconstruction_errors(model, val))
    metrics.update(
        epochs=vp.epochs,
        train_skills=int(train.shape[0]),
        val_skills=int(val.shape[0]),
        device=str(device),
    )
    return TrainResult(
        model=model.eval(),
        metrics=metrics,
        curves=curves,
        val_states=val,
        resumed_from_epoch=start_epoch,
    )
