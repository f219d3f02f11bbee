"""Write the issue-15 probe params (one per seed) from the repository's params.yaml.

The probe protocol, kept from the earlier probes so that one factor changes at a time:
one SAC update per decision from one env, batch 128, 1000 random decisions first,
5k iterations evaluated every 500 on 10 episodes, alpha fixed at 0.2, gamma 0.99 per
0.1-s step compounded per decision. ``--cap10`` adds the authors' skill top speed: 10 m/s,
with the speed grids 0..10 m/s.

Usage: ``python docs/measured/protocol_probe/make_params.py OUT_DIR [--cap10]``
"""

import copy
import sys
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[3]


def probe(base: dict, seed: int, cap10: bool) -> dict:
    """The probe params for one seed (a nested dict)."""
    p = copy.deepcopy(base)
    if cap10:
        p["vehicle"]["speed_max_mps"] = 10.0
        p["speed_profile"]["v0_mps"] = {"min": 0.0, "max": 10.0, "count": 5}
        p["speed_profile"]["v_end_mps"] = {"min": 0.0, "max": 10.0, "count": 5}
        p["diversity"]["v0_mps"] = [2.0, 5.0, 8.0]
    p["library"]["horizons"] = [10]
    p["vae"]["latent_dims"] = [5]
    p["ablation"].update(horizons=[10], latent_dims=[5])
    p["methods"]["sac"].update(
        batch_size=128, learning_starts=1000, train_freq=1, gradient_steps=1, ent_coef=0.2
    )
    p["train"].update(
        seeds=[seed],
        iterations=5000,
        eval_every=500,
        eval_episodes=10,
        n_envs=1,
        checkpoint_every=1000,
        executor="sequential",
    )
    p["recording"]["train_every_episodes"] = 0
    return p


if __name__ == "__main__":
    out, cap10 = Path(sys.argv[1]), "--cap10" in sys.argv
    base = yaml.safe_load((REPO / "params.yaml").read_text())
    for seed in (0, 1):
        name = f"params_{'cap10' if cap10 else 'cap15'}_seed{seed}.yaml"
        (out / name).write_text(yaml.safe_dump(probe(base, seed, cap10), sort_keys=False))
