"""The skill VAE (paper Sec. III-B): LSTM encoder q(z | tau), LSTM decoder p(tau | z, v0).

The decoder does not emit states. It emits T controls (acceleration, steering), squashed
into the vehicle's limits, and highway-env's own kinematic bicycle
(:func:`taec.kinematics.step_torch`) integrates them into T + 1 states. Every decoded skill
is therefore dynamically feasible, and executing its controls in the simulator
reproduces it exactly: acceleration is squashed into
``[max(-a_max, -v/dt), min(a_max, (v_max - v)/dt)]``, so highway-env's speed clip never
fires.

Decoder, after the authors' released checkpoint (REFERENCE §2): z initialises the LSTM's
(h0, c0); the LSTM is autoregressive, each new state re-embedded and fed back. We also
feed a z embedding at every step and condition (h0, c0) on v0; both help at no cost.
"""

from __future__ import annotations

import io
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import nn

from taec.io import write_torch
from taec.kinematics import Bicycle, feasible_accel_bounds, step_torch
from taec.params import Params, VaeLossWeights

__all__ = ["VaeConfig", "SkillVAE", "vae_loss", "reconstruction_errors"]


@dataclass(frozen=True)
class VaeConfig:
    """Everything needed to rebuild a trained model (saved with its weights)."""

    horizon: int
    latent_dim: int
    hidden: int
    embed: int
    bicycle: Bicycle
    squash: bool = False
    """The decoder reads tanh of the Gaussian latent (``vae.latent_squash: tanh``)."""

    @classmethod
    def from_params(cls, params: Params, horizon: int, latent_dim: int) -> VaeConfig:
        """The config for one (T, z) cell of ``params``."""
        return cls(
            horizon,
            latent_dim,
            params.vae.hidden,
            params.vae.embed,
            Bicycle.from_params(params.vehicle),
            squash=params.vae.latent_squash == "tanh",
        )

    @property
    def position_scale_m(self) -> float:
        """Longest distance a skill can cover, v_max * T * dt [m] (input normalisation)."""
        return max(self.bicycle.speed_max_mps * self.horizon * self.bicycle.dt_s, 1e-3)

    def to_dict(self) -> dict[str, Any]:
        """A plain-dict form, for the model file."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> VaeConfig:
        """Inverse of :meth:`to_dict`."""
        return cls(**{**d, "bicycle": Bicycle(**d["bicycle"])})


class SkillVAE(nn.Module):
    """Encoder, decoder and the bicycle that turns decoded controls into states."""

    def __init__(self, config: VaeConfig) -> None:
        super().__init__()
        self.config = config
        h, e, d = config.hidden, config.embed, config.latent_dim
        # Encoder input per step: the normalised state and the normalised speed change
        # since the previous step (so small accelerations are visible at any speed).
        self.encoder = nn.LSTM(5, h, batch_first=True)
        self.to_posterior = nn.Linear(h, 2 * d)
        self.init_state = nn.Linear(d + 1, 2 * h)
        self.embed_z = nn.Linear(d, e)
        self.embed_state = nn.Linear(4, e)
        self.cell = nn.LSTMCell(2 * e, h)
        self.head = nn.Linear(h, 2)

    def _normalise(self, states: torch.Tensor) -> torch.Tensor:
        c = self.config
        scale = states.new_tensor(
            [c.position_scale_m, c.position_scale_m, 1.0, c.bicycle.speed_max_mps]
        )
        return states / scale

    def encode(self, states: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior of ego-frame skills ``(B, T + 1, 4)``: ``(mu, logvar)``, each ``(B, d)``."""
        bike = self.config.bicycle
        dv = torch.diff(states[..., 3], dim=1, prepend=states[:, :1, 3])
        feats = torch.cat(
            [self._normalise(states), (dv / (bike.accel_max_mps2 * bike.dt_s))[..., None]], -1
        )
        _, (h_n, _) = self.encoder(feats)
        mu, logvar = self.to_posterior(h_n[-1]).chunk(2, dim=-1)
        return mu, logvar.clamp(-12.0, 6.0)

    def decode_train(self, z: torch.Tensor, v0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Differentiable decoding: ``z (B, d)``, ``v0 (B,)`` [m/s] -> controls, states.

        Returns controls ``(B, T, 2)`` (acceleration [m/s^2], steering [rad]) and states
        ``(B, T + 1, 4)`` (x, y, heading, v) starting at (0, 0, 0, v0).
        """
        bike = self.config.bicycle
        b = z.shape[0]
        h, c = torch.tanh(
            self.init_state(torch.cat([z, (v0 / bike.speed_max_mps)[:, None]], dim=-1))
        ).chunk(2, dim=-1)
        ez = self.embed_z(z)
        zeros = torch.zeros(b, device=z.device, dtype=z.dtype)
        state = torch.stack([zeros, zeros, zeros, v0], dim=-1)
        states, controls = [state], []
        for _ in range(self.config.horizon):
            inp = torch.cat([self.embed_state(self._normalise(state)), ez], dim=-1)
            h, c = self.cell(inp, (h, c))
            raw = self.head(h)
            lo, hi = feasible_accel_bounds(state[:, 3], bike)
            accel = lo + (hi - lo) * torch.sigmoid(raw[:, 0])
            steer = bike.steer_max_rad * torch.tanh(raw[:, 1])
            u = torch.stack([accel, steer], dim=-1)
            state = step_torch(state, u, bike)
            controls.append(u)
            states.append(state)
        return torch.stack(controls, dim=1), torch.stack(states, dim=1)

    def _fused(self) -> dict[str, torch.Tensor]:
        """Inference weights with the embeddings folded into the LSTM's input matrix.

        gates = W_ih [E_s(s / scale); E_z z] + b = A s + (W_ih_z E_z z + b'), so one
        small matmul per step replaces three linears, a cat and a normalisation. Cached
        until the weights change (training bumps their version counters).
        """
        key = tuple(p._version for p in self.parameters())
        cache = getattr(self, "_fused_cache", None)
        if cache is not None and cache[0] == key:
            return cache[1]
        e = self.config.embed
        c = self.config
        scale = torch.tensor(
            [c.position_scale_m, c.position_scale_m, 1.0, c.bicycle.speed_max_mps],
            device=self.head.weight.device,
        )
        w_s, w_z = self.cell.weight_ih[:, :e], self.cell.weight_ih[:, e:]
        with torch.no_grad():
            fused = {
                "a_t": ((w_s @ self.embed_state.weight) / scale).t().contiguous(),
                "w_zt": (w_z @ self.embed_z.weight).t().contiguous(),
                "b": w_s @ self.embed_state.bias
                + w_z @ self.embed_z.bias
                + self.cell.bias_ih
                + self.cell.bias_hh,
                "w_hh_t": self.cell.weight_hh.t().contiguous(),
                "head_t": self.head.weight.t().contiguous(),
                "head_b": self.head.bias.clone(),
            }
        self._fused_cache = (key, fused)
        return fused

    @torch.inference_mode()
    def decode(self, z: torch.Tensor, v0: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The API RL calls: ``z (B, d)``, ``v0 (B,)`` [m/s] -> controls ``(B, T, 2)``,
        states ``(B, T + 1, 4)``, without gradients, on the model's device.

        Numerically the same as :meth:`decode_train` (to float32 rounding; tested), but
        about 2x faster at batch 1: fused weights, and no clipping in the bicycle step,
        since decoded controls are inside the limits by construction.
        """
        dev = self.head.weight.device
        z = z.to(dev, torch.float32)
        v = v0.to(dev, torch.float32)
        f = self._fused()
        bike = self.config.bicycle
        dt, lr = bike.dt_s, bike.cg_to_rear_m
        ratio = bike.cg_to_rear_m / bike.length_m
        h, c = torch.tanh(
            self.init_state(torch.cat([z, (v / bike.speed_max_mps)[:, None]], dim=-1))
        ).chunk(2, dim=-1)
        const = torch.addmm(f["b"], z, f["w_zt"])
        b = z.shape[0]
        x = torch.zeros(b, device=dev)
        y = torch.zeros(b, device=dev)
        hd = torch.zeros(b, device=dev)
        states = torch.empty(b, self.config.horizon + 1, 4, device=dev)
        controls = torch.empty(b, self.config.horizon, 2, device=dev)
        states[:, 0, 3] = v
        states[:, 0, :3] = 0.0
        for k in range(self.config.horizon):
            s = torch.stack([x, y, hd, v], dim=-1)
            gates = torch.addmm(torch.addmm(const, s, f["a_t"]), h, f["w_hh_t"])
            i, fg, g, o = gates.chunk(4, dim=-1)
            c = torch.sigmoid(fg) * c + torch.sigmoid(i) * torch.tanh(g)
            h = torch.sigmoid(o) * torch.tanh(c)
            raw = torch.addmm(f["head_b"], h, f["head_t"])
            lo, hi = feasible_accel_bounds(v, bike)
            accel = lo + (hi - lo) * torch.sigmoid(raw[:, 0])
            steer = bike.steer_max_rad * torch.tanh(raw[:, 1])
            beta = torch.atan(ratio * torch.tan(steer))
            vdt = v * dt
            x = x + vdt * torch.cos(hd + beta)
            y = y + vdt * torch.sin(hd + beta)
            hd = hd + vdt * torch.sin(beta) / lr
            v = v + accel * dt
            controls[:, k, 0], controls[:, k, 1] = accel, steer
            states[:, k + 1, 0], states[:, k + 1, 1] = x, y
            states[:, k + 1, 2], states[:, k + 1, 3] = hd, v
        return controls, states

    def decoder_latent(self, gaussian: torch.Tensor) -> torch.Tensor:
        """What the decoder reads of a Gaussian latent ``(B, d)`` (a posterior sample or
        mean, or a prior draw): its tanh with ``config.squash``, else itself."""
        return torch.tanh(gaussian) if self.config.squash else gaussian

    def forward(self, states: torch.Tensor, sample: bool = True) -> dict[str, torch.Tensor]:
        """Encode, sample (or take the mean), decode. Returns a dict of tensors; ``z`` is
        the decoder's latent (:meth:`decoder_latent` of the sample or mean)."""
        mu, logvar = self.encode(states)
        gaussian = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar) if sample else mu
        z = self.decoder_latent(gaussian)
        controls, recon = self.decode_train(z, states[:, 0, 3])
        return {"mu": mu, "logvar": logvar, "z": z, "controls": controls, "recon": recon}

    def save(self, path: str | Path) -> None:
        """Write weights and config to ``path`` atomically."""
        write_torch({"config": self.config.to_dict(), "state_dict": self.state_dict()}, path)

    @classmethod
    def load(cls, source: str | Path | bytes, device: str | torch.device = "cpu") -> SkillVAE:
        """Rebuild a saved model, from its path or its file's bytes, on ``device``, in
        eval mode."""
        src = io.BytesIO(source) if isinstance(source, bytes) else source
        blob = torch.load(src, map_location=device, weights_only=True)
        model = cls(VaeConfig.from_dict(blob["config"]))
        model.load_state_dict(blob["state_dict"])
        return model.to(device).eval()


def _wrap(a: torch.Tensor) -> torch.Tensor:
    return torch.atan2(torch.sin(a), torch.cos(a))


def vae_loss(
    out: dict[str, torch.Tensor], target: torch.Tensor, w: VaeLossWeights, beta_kl: float
) -> tuple[torch.Tensor, dict[str, float]]:
    """The ELBO-style loss and its terms.

    Reconstruction: weighted mean squared position [m^2], speed [(m/s)^2] and heading
    [rad^2] errors over steps 1..T, plus the final displacement error [m]. Regulariser:
    beta * KL(N(mu, sigma) || N(0, I)) summed over latent dimensions, averaged over the
    batch. Returns ``(loss, terms)``.
    """
    rec = out["recon"][:, 1:]
    tgt = target[:, 1:]
    d2 = ((rec[..., :2] - tgt[..., :2]) ** 2).sum(-1)
    pos = d2.mean()
    spd = ((rec[..., 3] - tgt[..., 3]) ** 2).mean()
    hdg = (_wrap(rec[..., 2] - tgt[..., 2]) ** 2).mean()
    fde = torch.sqrt(d2[:, -1] + 1e-12).mean()
    mu, logvar = out["mu"], out["logvar"]
    kl = (0.5 * (mu**2 + logvar.exp() - 1.0 - logvar)).sum(-1).mean()
    loss = (
        w.position * pos + w.speed * spd + w.heading * hdg + w.final_position * fde + beta_kl * kl
    )
    terms = {
        "loss": loss.item(),
        "position_mse": pos.item(),
        "speed_mse": spd.item(),
        "heading_mse": hdg.item(),
        "fde": fde.item(),
        "kl": kl.item(),
    }
    return loss, terms


def per_skill_errors(recon: torch.Tensor, states: torch.Tensor) -> dict[str, torch.Tensor]:
    """Per-skill errors of a reconstruction ``recon (N, T + 1, 4)`` against ``states``
    (same shape; x, y [m], heading [rad], v [m/s]), over steps 1..T.

    Returns ``(N,)`` tensors: ``ade`` and ``fde`` [m], ``heading`` (mean |wrapped heading
    error| [rad]) and ``speed`` (mean |speed error| [m/s]).
    """
    rec, tgt = recon[:, 1:], states[:, 1:]
    dist = torch.linalg.norm(rec[..., :2] - tgt[..., :2], dim=-1)
    return {
        "ade": dist.mean(-1),
        "fde": dist[:, -1],
        "heading": _wrap(rec[..., 2] - tgt[..., 2]).abs().mean(-1),
        "speed": (rec[..., 3] - tgt[..., 3]).abs().mean(-1),
    }


@torch.no_grad()
def reconstruction_errors(
    model: SkillVAE, states: torch.Tensor, batch_size: int = 4096
) -> dict[str, float]:
    """Errors of mean-z reconstructions of ``states (N, T + 1, 4)``.

    Returns ADE and FDE [m], mean |heading error| [rad], mean |speed error| [m/s] (each
    over steps 1..T), mean KL [nats] and the largest |control| seen, for limit checks.
    """
    model.eval()
    dev = next(model.parameters()).device
    sums = {"ade": 0.0, "fde": 0.0, "heading": 0.0, "speed": 0.0, "kl": 0.0}
    amax = smax = 0.0
    n = states.shape[0]
    for a in range(0, n, batch_size):
        x = states[a : a + batch_size].to(dev)
        out = model(x, sample=False)
        for key, err in per_skill_errors(out["recon"], x).items():
            sums[key] += err.sum().item()
        mu, lv = out["mu"], out["logvar"]
        sums["kl"] += (0.5 * (mu**2 + lv.exp() - 1.0 - lv)).sum(-1).sum().item()
        amax = max(amax, out["controls"][..., 0].abs().max().item())
        smax = max(smax, out["controls"][..., 1].abs().max().item())
    res = {
        "val_ade_m": sums["ade"] / n,
        "val_fde_m": sums["fde"] / n,
        "val_heading_err_rad": sums["heading"] / n,
        "val_speed_err_mps": sums["speed"] / n,
        "val_kl": sums["kl"] / n,
        "max_abs_accel_mps2": amax,
        "max_abs_steer_rad": smax,
    }
    return res
