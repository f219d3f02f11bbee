"""DVC stage ``vae@T-z``: train the skill VAE on ``data/library/T{T}`` -> ``data/vae/T{T}_z{z}/``.

Writes ``model.pt`` (weights and config; load with ``SkillVAE.load``), ``metrics.json``
(validation ADE/FDE [m], heading [rad] and speed [m/s] errors, KL), ``curves.csv``
(per-epoch training curves, a dvc plot), ``timing.json``, ``fig_reconstructions.png``,
``fig9_latent.png`` and the diversity check (``fig_diversity.png``;
``metrics.json["diversity"]``: the shares of the smooth feasible manoeuvres and of the
library that the decoder covers over the RL's latent box, :mod:`taec.skills.diversity`) and
the box's hold on the library (``metrics.json["box_fit"]``: the share of skills whose
posterior mean lies in the box, and the errors of decoding the means clipped to it,
:mod:`taec.vae.box_fit`). An
interrupted run resumes from ``data/checkpoints/vae/T{T}_z{z}.pt``.
"""

from __future__ import annotations

import sys
import time

import pandas as pd
import torch

from taec.inputs import InputError, exit_on_input_error, read_parquet_input
from taec.io import staged_dir, write_csv, write_json
from taec.layout import DataLayout, stage_parser
from taec.params import load_params_or_exit
from taec.skills import diversity
from taec.skills.figures import plot_diversity
from taec.skills.library import skills_from_frame
from taec.vae.box_fit import box_fit
from taec.vae.figures import plot_latent_map, plot_reconstructions
from taec.vae.model import VaeConfig
from taec.vae.train import skills_tensor, train_vae


def main(argv: list[str] | None = None) -> int:
    """Train one (T, z) model; returns the exit code (2 for invalid params)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--horizon", type=int, required=True, help="skill horizon T [steps]")
    ap.add_argument("--latent", type=int, required=True, help="latent size")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    t, z = args.horizon, args.latent
    if t not in params.library.horizons or z not in params.vae.latent_dims:
        print(
            f"error: (--horizon {t}, --latent {z}) is not in library.horizons "
            f"{params.library.horizons} x vae.latent_dims {params.vae.latent_dims}",
            file=sys.stderr,
        )
        return 2
    name = f"T{t}_z{z}"
    layout = DataLayout(args.data)
    out, ckpt, library = layout.vae(t, z), layout.vae_checkpoint(t, z), layout.library(t)

    try:
        frame = read_parquet_input(library / "skills.parquet", f"dvc repro library@{t}")
    except InputError as e:
        return exit_on_input_error(e)
    skills = skills_from_frame(frame)
    # process-wide, so set here in the entry point: the trained bytes depend on it
    torch.set_num_threads(params.vae.cpu_threads)
    t0 = time.perf_counter()
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    result = train_vae(
        skills, VaeConfig.from_params(params, t, z), params.vae, params.seed, checkpoint=ckpt
    )
    if result.resumed_from_epoch:
        print(f"vae {name}: resumed from the checkpoint at epoch {result.resumed_from_epoch}")
    train_s = time.perf_counter() - t0
    div_rows, div_sets = diversity.diversity_rows(
        params.vehicle,
        params.diversity,
        skills,
        result.model.cpu(),
        params.methods.latent_box,
        params.seed,
        progress=True,
    )
    result.metrics["diversity"] = {
        "latent_box": params.methods.latent_box,
        **diversity.diversity_metrics(params.diversity, div_rows),
    }
    result.metrics["box_fit"] = {
        "latent_box": params.methods.latent_box,
        **box_fit(result.model, skills_tensor(skills), params.methods.latent_box),
    }
    with staged_dir(out) as tmp:
        result.model.save(tmp / "model.pt")
        write_json(result.metrics, tmp / "metrics.json")
        write_csv(pd.DataFrame(result.curves), tmp / "curves.csv")
        write_json(
            {
                "train_seconds_this_run": round(train_s, 2),
                "resumed_from_epoch": result.resumed_from_epoch,
            },
            tmp / "timing.json",
        )
        assert result.val_states is not None
        plot_reconstructions(result.model, result.val_states, tmp / "fig_reconstructions.png")
        plot_latent_map(result.model, tmp / "fig9_latent.png", seed=params.seed)
        plot_diversity(div_rows, div_sets, t, tmp / "fig_diversity.png")
    ckpt.unlink(missing_ok=True)  # the outputs are final now
    m = result.metrics
    print(
        f"vae {name}: val ADE {m['val_ade_m']:.3f} m, FDE {m['val_fde_m']:.3f} m, "
        f"heading {m['val_heading_err_rad']:.4f} rad, speed {m['val_speed_err_mps']:.3f} "
        f"m/s, {train_s:.0f} s on {m['device']}; decoder covers "
        + ", ".join(f"{r['decoder_covers_reference']:.1%}" for r in div_rows)
        + f" of the reference at v0 = {params.diversity.v0_mps} m/s; the latent box holds"
        f" {m['box_fit']['library_in_box']:.1%} of the library -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
