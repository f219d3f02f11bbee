"""Is a SAC critic's value above or below what its policy earns? (issue 15 §1: "Q-values
against real returns")

    python docs/measured/campaign-c4/probes/soft_return.py RUN_DIR --method flat_taec \\
        --params PARAMS --vae MODEL_PT [--scenario intersection] [--episodes 10]

The curves' ``initial_value`` is the critic's Q of the first state and its deterministic
action, and ``discounted_return`` the reward the deterministic policy then collects. But
SAC's Q is a *soft* value: its target also counts the entropy bonus of every later
decision, ``α H(π(·|s_k))``. So Q above the reward alone is not yet overestimation.

This probe runs the training's own evaluation episodes deterministically and, at each
decision, estimates the policy's entropy from ``--samples`` draws of its stochastic
actor (``H ≈ -mean log π(a|s)``, nats; SB3's log π of the squashed Gaussian). It prints
per episode and on average: Q(s0, a0), G = Σ γ^k r_k, the entropy part
α Σ_{k≥1} γ^k H_k, and G_soft = G plus that part, the quantity the critic's target
estimates. Q ≈ G_soft: the critic is right and the gap is the entropy; Q ≫ G_soft:
overestimation.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch as th

from taec.envs.scenarios import make_scenario
from taec.methods.evaluate import eval_seeds
from taec.methods.introspect import entropy_coefficient, state_value
from taec.methods.registry import method_spec
from taec.methods.sac_shared import SharedFeaturesSAC
from taec.params import load_params
from taec.vae.model import SkillVAE


def entropy(model: SharedFeaturesSAC, obs: object, samples: int) -> float:
    """The policy's entropy at one observation [nats], from ``samples`` draws."""
    with th.no_grad():
        obs_t, _ = model.policy.obs_to_tensor(obs)
        batch = {k: v.repeat(samples, *([1] * (v.dim() - 1))) for k, v in obs_t.items()}
        _, log_prob = model.actor.action_log_prob(batch)
    return float(-log_prob.mean().item())


def main() -> None:
    """Command line (module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path)
    ap.add_argument("--method", required=True)
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--vae", type=Path)
    ap.add_argument("--scenario", default="intersection")
    ap.add_argument("--episodes", type=int, default=10)
    ap.add_argument("--samples", type=int, default=32)
    a = ap.parse_args()
    params = load_params(a.params)
    spec = method_spec(a.method)
    vae = SkillVAE.load(a.vae) if spec.needs_vae else None
    model = SharedFeaturesSAC.load(a.run / "model.zip", device="cpu")
    gamma, alpha = float(model.gamma), entropy_coefficient(model)
    env = spec.wrap(make_scenario(a.scenario, params), vae, params)
    rows = []
    for seed in eval_seeds(a.episodes):
        obs, _ = env.reset(seed=int(seed))
        q0 = state_value(model, obs)
        g = bonus = 0.0
        k, ends, entropies = 0, "", []
        while True:
            if k > 0:  # the target counts the bonus from the next decision on
                h = entropy(model, obs, a.samples)
                entropies.append(h)
                bonus += gamma**k * alpha * h
            action = np.asarray(model.predict(obs, deterministic=True)[0])
            obs, r, term, trunc, info = env.step(action)
            g += gamma**k * float(r)
            k += 1
            if term or trunc:
                ends = str(info.get("termination"))
                break
        rows.append((q0, g, bonus, g + bonus, float(np.mean(entropies or [np.nan])), k, ends))
        print(
            f"seed {seed}: Q {q0:6.2f} | G {g:6.2f} + entropy part {bonus:6.2f} = G_soft"
            f" {g + bonus:6.2f} | H {rows[-1][4]:5.2f} nats | {k} decisions, {ends}",
            flush=True,
        )
    env.close()
    q, g, b, s, h = (np.mean([r[i] for r in rows]) for i in range(5))
    print(
        f"{a.method}, γ {gamma:.3f} per decision, α {alpha:.2f}, {len(rows)} episodes: "
        f"Q {q:.2f} | G {g:.2f} | entropy part {b:.2f} | G_soft {s:.2f} | Q - G_soft {q - s:.2f}"
        f" | H {h:.2f} nats per decision"
    )


if __name__ == "__main__":
    main()
