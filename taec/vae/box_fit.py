"""How much of the skill library the RL's latent box holds.

SAC acts in [-1, 1]^d, and the skill wrapper maps that to z in [-latent_box, latent_box]^d
(:class:`taec.methods.skill_env.LatentSkillWrapper`). A skill whose posterior mean lies
outside the box is out of the agent's reach: the nearest it can ask for is the skill
decoded from the mean clipped to the box. The VAE's KL term pulls the means towards the
prior N(0, I), but not into the box: in campaign-c4, the T20_z10 VAE put the straight
10 m/s cruise at |mu| = 1.75, and its clipped mean drives 8.8 m/s
(``docs/measured/campaign-c4/probes/speed_reach.py``). With ``vae.latent_squash: tanh``
the decoder reads tanh of the mean, inside (-1, 1)^d, so a box of 1 holds every skill.
"""

from __future__ import annotations

import torch

from taec.vae.model import SkillVAE, per_skill_errors


@torch.no_grad()
def box_fit(
    model: SkillVAE, states: torch.Tensor, latent_box: float, batch_size: int = 4096
) -> dict[str, float]:
    """The box's hold on the skills ``states (N, T + 1, 4)`` (ego frame; x, y [m],
    heading [rad], v [m/s]), from the decoder's latents mu ``(N, d)`` of their posterior
    means (:meth:`SkillVAE.decoder_latent`).

    Returns:
        ``library_in_box``: share of skills with every |mu_i| <= ``latent_box``;
        ``mu_abs_max_p99``: 99th percentile over skills of max_i |mu_i|;
        ``ade_m`` and ``speed_err_mps``: mean displacement [m] and mean |speed error|
        [m/s] over steps 1..T of the skills decoded from mu;
        ``clipped_ade_m`` and ``clipped_speed_err_mps``: the same, decoded from mu
        clipped to the box: what the agent can reach of each skill.
    """
    model.eval()
    dev = next(model.parameters()).device
    n = states.shape[0]
    if n == 0:
        raise ValueError("box_fit needs at least one skill")
    sums = dict.fromkeys(("ade", "speed", "clipped_ade", "clipped_speed"), 0.0)
    inside, mu_max = 0, []
    for a in range(0, n, batch_size):
        x = states[a : a + batch_size].to(dev, torch.float32)
        mu = model.decoder_latent(model.encode(x)[0])
        peak = mu.abs().amax(dim=-1)
        inside += int((peak <= latent_box).sum().item())
        mu_max.append(peak.cpu())
        for key, z in (("", mu), ("clipped_", mu.clamp(-latent_box, latent_box))):
            err = per_skill_errors(model.decode_train(z, x[:, 0, 3])[1], x)
            sums[f"{key}ade"] += err["ade"].sum().item()
            sums[f"{key}speed"] += err["speed"].sum().item()
    return {
        "library_in_box": inside / n,
        "mu_abs_max_p99": float(torch.quantile(torch.cat(mu_max), 0.99).item()),
        "ade_m": sums["ade"] / n,
        "speed_err_mps": sums["speed"] / n,
        "clipped_ade_m": sums["clipped_ade"] / n,
        "clipped_speed_err_mps": sums["clipped_speed"] / n,
    }
