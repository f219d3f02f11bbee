"""The latent box's hold on the library (``taec.vae.box_fit``) for every VAE of a
campaign root, at its box (issue 15 §1: the ablation's T20_z10 times out on the highway).

    python docs/measured/campaign-c4/probes/box_fit_all.py [ROOT] [--box 1.0]

ROOT holds ``library/T{T}/skills.parquet`` and ``vae/T{T}_z{z}/model.pt`` (default:
campaign-c4's ``/work/campaign-c4/shared``). One line per model: the share of library
skills whose posterior mean lies in the box, the 99th percentile of max |mu|, and the
displacement [m] and speed [m/s] errors of decoding the means, unclipped and clipped.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import pandas as pd
import torch

from taec.skills.library import skills_from_frame
from taec.vae.box_fit import box_fit
from taec.vae.model import SkillVAE
from taec.vae.train import skills_tensor


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, nargs="?", default=Path("/work/campaign-c4/shared"))
    ap.add_argument("--box", type=float, default=1.0)
    a = ap.parse_args()
    torch.set_num_threads(1)
    for lib in sorted(
        a.root.glob("library/T*/skills.parquet"), key=lambda p: int(p.parent.name[1:])
    ):
        t = int(lib.parent.name[1:])
        states = skills_tensor(skills_from_frame(pd.read_parquet(lib)))
        for path in sorted(
            a.root.glob(f"vae/T{t}_z*/model.pt"), key=lambda p: int(p.parent.name.split("_z")[1])
        ):
            t0 = time.perf_counter()
            fit = box_fit(SkillVAE.load(path), states, a.box)
            print(
                f"{path.parent.name} (n {states.shape[0]}, {time.perf_counter() - t0:.1f} s): "
                + ", ".join(f"{k} {v:.3f}" for k, v in fit.items()),
                flush=True,
            )


if __name__ == "__main__":
    main()
