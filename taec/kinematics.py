"""highway-env's kinematic bicycle (``Vehicle.step``), in numpy and in differentiable torch.

One step of dt, exactly as highway-env 1.12 integrates it (REFERENCE §3):

1. ``clip_actions``: a = min(a, v_max - v) if v > v_max; a = max(a, v_min - v) if
   v < v_min (m/s used as m/s^2, as highway-env does);
2. beta = atan(l_r / L * tan(delta));
3. x += v cos(psi + beta) dt, y += v sin(psi + beta) dt   (old psi and v);
4. psi += v sin(beta) / l_r * dt;
5. v += a dt.

Controls are first clipped to the ContinuousAction ranges (|a| <= a_max,
|delta| <= delta_max), as its ``clip=True`` does. States are (x, y, heading, v) in
metres, radians and m/s; controls are (acceleration [m/s^2], steering [rad]).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from taec.params import VehicleParams

if TYPE_CHECKING:  # the torch functions import it themselves: the library stage needs
    # only the numpy bicycle, and importing torch costs a stage process 2-4 s
    import torch

__all__ = ["Bicycle", "rollout_np", "step_torch", "rollout_torch", "feasible_accel_bounds"]


@dataclass(frozen=True)
class Bicycle:
    """The model's constants, taken from :class:`~taec.params.VehicleParams`."""

    length_m: float = 5.0
    cg_to_rear_m: float = 2.5
    speed_min_mps: float = 0.0
    speed_max_mps: float = 15.0
    accel_max_mps2: float = 5.0
    steer_max_rad: float = float(np.pi / 4)
    dt_s: float = 0.1

    @classmethod
    def from_params(cls, v: VehicleParams) -> Bicycle:
        """The bicycle of ``params.vehicle``."""
        return cls(
            v.length_m,
            v.cg_to_rear_m,
            v.speed_min_mps,
            v.speed_max_mps,
            v.accel_max_mps2,
            v.steer_max_rad,
            v.dt_s,
        )


def rollout_np(state0: np.ndarray, controls: np.ndarray, model: Bicycle) -> np.ndarray:
    """Integrate controls from ``state0``.

    Args:
        state0: ``(batch, 4)`` initial (x, y, heading, v).
        controls: ``(batch, T, 2)`` (acceleration, steering).
        model: the bicycle constants.

    Returns:
        ``(batch, T + 1, 4)`` states, float64, step 0 being ``state0``.
    """
    s = np.asarray(state0, dtype=np.float64)
    u = np.asarray(controls, dtype=np.float64)
    b, t = u.shape[0], u.shape[1]
    out = np.empty((b, t + 1, 4))
    out[:, 0] = s
    x, y, h, v = s[:, 0].copy(), s[:, 1].copy(), s[:, 2].copy(), s[:, 3].copy()
    ratio = model.cg_to_rear_m / model.length_m
    for k in range(t):
        a = np.clip(u[:, k, 0], -model.accel_max_mps2, model.accel_max_mps2)
        d = np.clip(u[:, k, 1], -model.steer_max_rad, model.steer_max_rad)
        a = np.where(v > model.speed_max_mps, np.minimum(a, model.speed_max_mps - v), a)
        a = np.where(v < model.speed_min_mps, np.maximum(a, model.speed_min_mps - v), a)
        beta = np.arctan(ratio * np.tan(d))
        x = x + v * np.cos(h + beta) * model.dt_s
        y = y + v * np.sin(h + beta) * model.dt_s
        h = h + v * np.sin(beta) / model.cg_to_rear_m * model.dt_s
        v = v + a * model.dt_s
        out[:, k + 1, 0], out[:, k + 1, 1], out[:, k + 1, 2], out[:, k + 1, 3] = x, y, h, v
    return out


def step_torch(state: torch.Tensor, control: torch.Tensor, model: Bicycle) -> torch.Tensor:
    """One differentiable step: ``(batch, 4)`` state, ``(batch, 2)`` control -> ``(batch, 4)``."""
    import torch

    x, y, h, v = state.unbind(-1)
    a = control[..., 0].clamp(-model.accel_max_mps2, model.accel_max_mps2)
    d = control[..., 1].clamp(-model.steer_max_rad, model.steer_max_rad)
    a = torch.where(v > model.speed_max_mps, torch.minimum(a, model.speed_max_mps - v), a)
    a = torch.where(v < model.speed_min_mps, torch.maximum(a, model.speed_min_mps - v), a)
    beta = torch.atan(model.cg_to_rear_m / model.length_m * torch.tan(d))
    dt = model.dt_s
    return torch.stack(
        [
            x + v * torch.cos(h + beta) * dt,
            y + v * torch.sin(h + beta) * dt,
            h + v * torch.sin(beta) / model.cg_to_rear_m * dt,
            v + a * dt,
        ],
        dim=-1,
    )


def rollout_torch(state0: torch.Tensor, controls: torch.Tensor, model: Bicycle) -> torch.Tensor:
    """Differentiable :func:`rollout_np`: ``(B, 4)``, ``(B, T, 2)`` -> ``(B, T + 1, 4)``."""
    import torch

    states = [state0]
    for k in range(controls.shape[1]):
        states.append(step_torch(states[-1], controls[:, k], model))
    return torch.stack(states, dim=1)


def feasible_accel_bounds(v: torch.Tensor, model: Bicycle) -> tuple[torch.Tensor, torch.Tensor]:
    """Acceleration range [m/s^2] that keeps the next speed in [v_min, v_max].

    Returns ``(lo, hi)`` with lo = max(-a_max, (v_min - v) / dt) and
    hi = min(a_max, (v_max - v) / dt). A control inside it never triggers highway-env's
    speed clip, so the decoded skill and the simulator agree exactly.
    """
    import torch

    lo = torch.clamp((model.speed_min_mps - v) / model.dt_s, min=-model.accel_max_mps2)
    hi = torch.clamp((model.speed_max_mps - v) / model.dt_s, max=model.accel_max_mps2)
    return torch.minimum(lo, hi), hi
