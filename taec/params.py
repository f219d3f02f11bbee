"""The one validated parameter object, loaded from ``params.yaml``.

Every stage calls :func:`load_params_or_exit` first. Any unknown key, wrong type or
impossible value stops the stage with exit code 2 and a single line that names the key
and what is accepted, before any output is touched.

Units are SI throughout (metres, seconds, radians, m/s) unless a key says otherwise
(``*_deg`` keys are in degrees because people write lattices in degrees).
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, Self, get_args

import numpy as np
import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

__all__ = [
    "GridRange",
    "VehicleParams",
    "LatticeParams",
    "SpeedProfileParams",
    "LibraryBins",
    "LibraryParams",
    "VaeLossWeights",
    "VaeParams",
    "HighwayParams",
    "ExitRouteParams",
    "ScenarioParams",
    "RewardParams",
    "RecordingParams",
    "params_hash",
    "BevParams",
    "SacParams",
    "PpoParams",
    "MethodParams",
    "TrainParams",
    "ReportParams",
    "Params",
    "ParamsError",
    "load_params",
    "load_params_or_exit",
]


class ParamsError(ValueError):
    """A params.yaml problem, reduced to one human-readable line.

    Inside validators, ``key`` names the offending key relative to the model that raises.
    """

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


class _Strict(BaseModel):
    """Base model: unknown keys are errors, values are not coerced across types."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True, allow_inf_nan=False)


class GridRange(_Strict):
    """An evenly spaced grid ``numpy.linspace(min, max, count)``."""

    min: float
    max: float
    count: int = Field(ge=1)

    @field_validator("min", "max", mode="before")
    @classmethod
    def _int_is_float(cls, v: Any) -> Any:
        # YAML writes 5 for 5.0; accept ints for float fields, nothing else.
        return float(v) if isinstance(v, int) and not isinstance(v, bool) else v

    @model_validator(mode="after")
    def _ordered(self) -> Self:
        if self.min > self.max:
            raise ValueError(f"min ({self.min}) must be <= max ({self.max})")
        if self.count == 1 and self.min != self.max:
            raise ValueError("with count 1, min must equal max")
        return self

    def values(self) -> np.ndarray:
        """Return the grid values, shape ``(count,)``, float64."""
        return np.linspace(self.min, self.max, self.count)


def _no_repeats(values: list[int], what: str) -> list[int]:
    """``values`` unchanged; ParamsError naming the first repeated one otherwise."""
    seen: set[int] = set()
    for i, v in enumerate(values):
        if v in seen:
            raise ParamsError(f"must not repeat a {what} ({v} appears twice)", key=f"[{i}]")
        seen.add(v)
    return values


class _FloatsAccepted(_Strict):
    """Accept YAML ints where a float is expected (``5`` for ``5.0``)."""

    @model_validator(mode="before")
    @classmethod
    def _ints_to_floats(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        out = dict(data)
        for name, field in cls.model_fields.items():
            takes_float = field.annotation is float or float in get_args(field.annotation)
            if takes_float and isinstance(out.get(name), int):
                if not isinstance(out[name], bool):
                    out[name] = float(out[name])
        return out


class VehicleParams(_FloatsAccepted):
    """highway-env's kinematic bicycle (``Vehicle.step``), REFERENCE §3."""

    length_m: float = Field(5.0, gt=0)
    """Wheelbase l_f + l_r [m]; highway-env's ``Vehicle.LENGTH``."""
    cg_to_rear_m: float = Field(2.5, gt=0)
    """l_r, centre of gravity to rear axle [m]; highway-env uses LENGTH / 2."""
    speed_min_mps: float = Field(0.0, ge=0)
    """Lowest speed [m/s]; highway-env ``speed_range[0]``."""
    speed_max_mps: float = Field(15.0, gt=0)
    """Top speed [m/s]; highway-env ``speed_range[1]``."""
    accel_max_mps2: float = Field(5.0, gt=0)
    """|acceleration| limit [m/s^2]; highway-env ``acceleration_range`` is (-5, 5)."""
    steer_max_rad: float = Field(math.pi / 4, gt=0, lt=math.pi / 2)
    """|front-wheel steering| limit [rad]; highway-env ``steering_range`` is ±pi/4."""
    lat_accel_max_mps2: float = Field(6.0, gt=0)
    """|v^2 kappa| limit for library skills [m/s^2]. highway-env's kinematic model has no
    tyre limit; without one the library would hold 4 g turns at top speed."""
    dt_s: float = Field(0.1, gt=0)
    """Simulation and policy step [s] (10 Hz)."""

    @model_validator(mode="after")
    def _consistent(self) -> Self:
        if self.cg_to_rear_m >= self.length_m:
            raise ParamsError("must be < length_m", key="cg_to_rear_m")
        if self.speed_min_mps >= self.speed_max_mps:
            raise ParamsError("must be < speed_max_mps", key="speed_min_mps")
        return self

    @property
    def max_slip_rad(self) -> float:
        """Largest slip angle beta = atan(l_r / L * tan(delta_max)) [rad]."""
        return math.atan(self.cg_to_rear_m / self.length_m * math.tan(self.steer_max_rad))

    @property
    def max_curvature_per_m(self) -> float:
        """Steady-state curvature at full lock, sin(beta_max) / l_r [1/m].

        This is the CG-referenced bicycle that highway-env integrates; the rear-axle
        formula tan(delta_max) / L would overstate it (0.2 vs 0.179 1/m at the defaults).
        """
        return math.sin(self.max_slip_rad) / self.cg_to_rear_m


class LatticeParams(_FloatsAccepted):
    """End nodes of the state lattice in the ego frame, and the spiral solver."""

    longitudinal_m: GridRange
    """Forward distance x of the end node [m]; min must be > 0."""
    lateral_m: GridRange
    """Lateral offset y of the end node [m], left positive."""
    heading_deg: GridRange
    """End heading [deg], left positive; within ±150."""
    newton_max_iter: int = Field(40, ge=1, le=1000)
    """Newton iterations before a node counts as not converged."""
    newton_tol_m: float = Field(1e-6, gt=0, le=0.01)
    """End-position residual that counts as converged [m]."""
    max_length_ratio: float = Field(2.0, gt=1.0)
    """Drop solutions longer than this many times the chord (loops)."""

    @model_validator(mode="after")
    def _ranges(self) -> Self:
        if self.longitudinal_m.min <= 0:
            raise ParamsError("must be > 0 (end nodes lie ahead)", key="longitudinal_m.min")
        if max(abs(self.heading_deg.min), abs(self.heading_deg.max)) > 150:
            raise ParamsError("must lie within [-150, 150]", key="heading_deg")
        return self


class SpeedProfileParams(_FloatsAccepted):
    """Cubic speed profiles v(t) and how they pair with paths."""

    horizon_s: float = Field(4.0, gt=0)
    """Raw trajectory horizon T_h [s]."""
    v0_mps: GridRange
    """Initial speeds [m/s]."""
    a0_mps2: GridRange
    """Initial accelerations [m/s^2]."""
    v_end_mps: GridRange
    """Final speeds [m/s], reached at the settle time with zero acceleration."""
    settle_times_s: list[float] | None = Field(None, min_length=1)
    """When the cubic reaches v_end and then holds it [s], each in (0, horizon_s]; the
    grid is repeated per settle time. null: [horizon_s] (the paper's one cubic)."""

    ramp_accels_mps2: list[float] | None = Field(None, min_length=1)
    """Constant accelerations [m/s^2], each non-zero and within vehicle.accel_max_mps2,
    of extra ramp profiles v0 + a t held at v_end (:func:`taec.skills.speed_profile.ramp_grid`),
    a documented deviation from the paper's cubics. null: cubics only."""

    ramp_delays_s: list[float] | None = Field(None, min_length=1)
    """Start times of the ramps [s], each in [0, horizon_s): a ramp holds v0 until then
    (a slow turn, then hard acceleration out of it). null: [0], ramps from the start."""

    def settle_times(self) -> list[float]:
        """The settle times [s]: ``settle_times_s`` or ``[horizon_s]``."""
        return list(self.settle_times_s) if self.settle_times_s else [self.horizon_s]

    min_path_fraction: float = Field(0.5, ge=0.0, le=1.0)
    """A trajectory must traverse at least this fraction of its path's length."""
    past_path_end: Literal["drop", "continue_straight"] = "drop"
    """A profile that drives farther than its path in ``horizon_s``: ``drop`` the pair
    (the paper's rule), or ``continue_straight`` along the end course (the path ends
    with zero curvature; :func:`taec.skills.lattice.continue_straight`)."""


class LibraryBins(_FloatsAccepted):
    """Cell sizes of the 5-D lookup table, for a 1-s skill.

    The x, y, heading and arc-length cells scale linearly with the skill duration
    T * dt; the speed cell does not.
    """

    x_m: float = Field(gt=0)
    y_m: float = Field(gt=0)
    heading_deg: float = Field(gt=0)
    v_mps: float = Field(gt=0)
    arc_m: float = Field(gt=0)


class LibraryParams(_Strict):
    """Slicing and 5-D filtering of the raw trajectories into skills."""

    horizons: list[int] = Field(min_length=1)
    """Skill horizons T [steps]; each must be 1 or even (stride T/2)."""
    bins: LibraryBins

    @field_validator("horizons")
    @classmethod
    def _horizons(cls, hs: list[int]) -> list[int]:
        for i, h in enumerate(hs):
            if h < 1 or (h != 1 and h % 2):
                raise ParamsError(
                    f"got {h}; accepted: positive integers that are 1 or even, so that the"
                    " stride T/2 is whole",
                    key=f"[{i}]",
                )
        if len(set(hs)) != len(hs):
            raise ParamsError("must not repeat a horizon")
        return hs


class VaeLossWeights(_FloatsAccepted):
    """Weights of the reconstruction terms, each a mean over steps 1..T and the batch."""

    position: float = Field(1.0, ge=0)
    """Squared position error [m^2]."""
    speed: float = Field(1.0, ge=0)
    """Squared speed error [(m/s)^2]."""
    heading: float = Field(1.0, ge=0)
    """Squared heading error [rad^2]."""
    final_position: float = Field(0.1, ge=0)
    """Final displacement error [m] (not squared), as in the authors' loss."""


class DiversityParams(_FloatsAccepted):
    """The skill-diversity check of the library and vae stages (:mod:`taec.skills.diversity`).

    Reference: the smooth feasible manoeuvres of one skill (steering linear in time,
    constant acceleration, within the vehicle's limits) from each initial speed.
    """

    v0_mps: list[float] = Field(default_factory=lambda: [2.0, 5.0, 8.0, 12.0], min_length=1)
    """Initial speeds of the reference sets [m/s], within the vehicle's speed range."""
    steer_grid: int = Field(61, ge=1, le=1001)
    """Values of the steering at the start and at the end of the skill, each."""
    accel_grid: int = Field(41, ge=1, le=1001)
    """Values of the constant acceleration."""
    decoder_samples: int = Field(100_000, ge=1)
    """Uniform latents over the RL's latent box, per initial speed (vae stage)."""
    library_window_mps: float = Field(0.5, gt=0)
    """Library skills starting within this of a v0 form its group [m/s]."""
    tol_xy_m: float = Field(0.5, gt=0)
    """An end state within this position ... [m]"""
    tol_heading_deg: float = Field(5.0, gt=0, le=180)
    """... and this heading [deg] ..."""
    tol_v_mps: float = Field(0.5, gt=0)
    """... and this speed [m/s] covers a reference end state."""


class VaeParams(_FloatsAccepted):
    """The skill VAE (paper Sec. III-B) and its training."""

    latent_dims: list[int] = Field(default_factory=lambda: [2, 5, 10], min_length=1)
    """Latent sizes trained for each library horizon (the ablation grid)."""
    main_horizon: int = Field(10, ge=1)
    """T of the model the RL stages use."""
    main_latent_dim: int = Field(5, ge=1)
    """Latent size of the model the RL stages use."""
    hidden: int = Field(64, ge=4, le=4096)
    """LSTM hidden size, encoder and decoder."""
    embed: int = Field(64, ge=4, le=4096)
    """Size of the state and latent embeddings fed to the decoder LSTM."""
    beta_kl: float = Field(0.001, ge=0)
    """Weight of KL(q(z|tau) || N(0, I)), summed over latent dimensions."""
    latent_squash: Literal["none", "tanh"] = "none"
    """What the decoder reads of the Gaussian latent: ``none``, the sample itself, so the
    RL's box [-latent_box, latent_box]^d holds only the skills whose latents fall inside
    it; ``tanh``, its tanh, so every skill's latent lies in (-1, 1)^d and the box at
    ``methods.latent_box: 1`` holds them all (the authors' VAE, REFERENCE §2)."""
    loss: VaeLossWeights = Field(default_factory=VaeLossWeights)
    lr: float = Field(2e-3, gt=0, le=1.0)
    """Adam learning rate."""
    batch_size: int = Field(256, ge=1)
    epochs: int = Field(40, ge=1)
    val_fraction: float = Field(0.1, gt=0, lt=1)
    """Share of skills held out, by a seeded permutation."""
    checkpoint_every: int = Field(1, ge=1)
    """Epochs between checkpoints (resume points)."""
    device: str = "auto"
    """auto (CUDA when present), cpu or cuda."""
    cpu_threads: int = Field(2, ge=1)
    """torch CPU threads for training and the diversity check. The trained bytes depend on
    it (threads split float sums: 1 and 2 threads differ in the 4th decimal of the metrics),
    so it is a param, not the machine's core count or ``OMP_NUM_THREADS``."""

    @field_validator("latent_dims")
    @classmethod
    def _dims(cls, ds: list[int]) -> list[int]:
        for i, d in enumerate(ds):
            if d < 1:
                raise ParamsError(f"got {d}; accepted: positive integers", key=f"[{i}]")
        if len(set(ds)) != len(ds):
            raise ParamsError("must not repeat a latent size")
        return ds

    @field_validator("device")
    @classmethod
    def _device(cls, d: str) -> str:
        if d not in ("auto", "cpu", "cuda"):
            raise ParamsError(f"got {d!r}; accepted: auto, cpu, cuda")
        return d


class HighwayParams(_FloatsAccepted):
    """highway-v0: reach a point ``route_length_m`` ahead along the road."""

    duration_s: float = Field(30.0, gt=0)
    """Time limit [s]."""
    route_length_m: float = Field(250.0, gt=0)
    """Distance to the destination along the road [m]."""
    lanes: int = Field(4, ge=1, le=8)
    speed_limit_mps: float = Field(18.0, gt=0)
    """Road speed limit [m/s]; highway-env spawns traffic at 0.7-0.8 of it."""
    ego_speed_mps: float = Field(10.0, ge=0)
    """Ego speed at spawn [m/s]."""
    traffic_density: float | None = Field(None, ge=0.0, le=1.0)
    """This scenario's traffic level; null: ``scenarios.traffic_density``."""


class ExitRouteParams(_FloatsAccepted):
    """A scenario whose destination is a named exit node, some metres into its lane."""

    duration_s: float = Field(20.0, gt=0)
    """Time limit [s]."""
    exit: str
    """Destination node of the highway-env road network."""
    exit_distance_m: float = Field(20.0, gt=0)
    """How far into the exit lane the destination lies [m]."""
    approach_m: float | None = Field(None, gt=0)
    """The ego starts this far before the end of its entry lane [m]; null: where
    highway-env puts it."""
    ego_speed_mps: float = Field(8.0, ge=0)
    """Ego speed at spawn [m/s]."""
    traffic_density: float | None = Field(None, ge=0.0, le=1.0)
    """This scenario's traffic level; null: ``scenarios.traffic_density`` (the authors'
    intersection ran at 0.45)."""


_SCENARIO_NAMES = ("highway", "roundabout", "intersection")


class ScenarioParams(_FloatsAccepted):
    """The three tasks, their traffic and their destinations."""

    names: list[str] = Field(default_factory=lambda: list(_SCENARIO_NAMES), min_length=1)
    """Scenarios the pipeline runs (a DVC matrix)."""
    preview_episodes: int = Field(10, ge=1)
    """Scripted episodes recorded (MCAP, Rerun) by the ``scenario`` stage."""
    reference_episodes: int = Field(100, ge=1)
    """Seeds over which the ``scenario`` stage measures the reference drivers."""
    sim_core: Literal["fast", "reference"] = "fast"
    """How the traffic is simulated: ``fast`` steps highway-env's IDM/MOBIL cars as arrays
    with compiled code (:mod:`taec.envs.core_road`), ``reference`` one Python object at a
    time (:mod:`taec.envs.fast_road`). Both give the same trajectories bit for bit
    (``tests/test_core_road.py``); ``reference`` is kept to check that."""
    stock_traffic: bool = False
    """True: highway-env's own NPC behaviour and spawn rate, without taec.envs.traffic's
    rules (for comparison only: NPCs then reverse, gridlock and never yield to the ego)."""
    route_corridor_m: float = Field(4.0, gt=0)
    """Farther than this from the route ends the episode as ``off_road`` [m] (one lane)."""

    traffic_density: float = Field(0.3, ge=0.0, le=1.0)
    """Traffic level; 0.3 gives each scenario highway-env's own default traffic and the
    other values scale it linearly (see taec.envs.tasks for the mapping)."""
    goal_tolerance_m: float = Field(1.0, ge=0.0)
    """Success when progress >= route length - tolerance [m]."""
    highway: HighwayParams = Field(default_factory=HighwayParams)
    roundabout: ExitRouteParams = Field(
        default_factory=lambda: ExitRouteParams(exit="nxs", duration_s=25.0)
    )
    intersection: ExitRouteParams = Field(
        default_factory=lambda: ExitRouteParams(exit="o1", duration_s=30.0, exit_distance_m=25.0)
    )

    def density(self, name: str) -> float:
        """The traffic level of scenario ``name``: its own, else the global one."""
        own = getattr(self, name).traffic_density
        return self.traffic_density if own is None else float(own)

    @field_validator("names")
    @classmethod
    def _names(cls, ns: list[str]) -> list[str]:
        for i, n in enumerate(ns):
            if n not in _SCENARIO_NAMES:
                raise ParamsError(
                    f"got {n!r}; accepted: {', '.join(_SCENARIO_NAMES)}", key=f"[{i}]"
                )
        if len(set(ns)) != len(ns):
            raise ParamsError("must not repeat a scenario")
        return ns


class RewardParams(_FloatsAccepted):
    """Per-step reward weights (paper: c1 driving, c2 speed, c3 termination, c4 jerk).

    Defaults follow the authors' dense reward "used in TaEcRL" (REFERENCE §2).
    """

    driving: float = 0.2
    """c1, per metre of route progress times the lateral factor."""
    speed: float = 0.05
    """c2, times v / v_max."""
    low_speed: float = -0.04
    """Added while v < ``low_speed_mps``."""
    low_speed_mps: float = Field(4.0, ge=0)
    heading: float = -0.15
    """Times |heading error to the current lane| [rad]."""
    jerk_bonus: float = 0.03
    """c4 part 1: a constant bonus every step..."""
    jerk: float = -0.6
    """c4 part 2: ...plus this times tanh(|jerk| / jerk_scale_mps3)."""
    jerk_scale_mps3: float = Field(100.0, gt=0)
    success: float = 10.0
    """c3 on success."""
    crash: float = -4.0
    off_road: float = -5.0
    timeout: float = -5.0
    terminal_replaces_step: bool = True
    """On the last step, the termination value replaces the dense terms (as the authors do)."""


class BevParams(_FloatsAccepted):
    """Bird's-eye-view observation (paper: 200 x 200 px at 0.25 m/px)."""

    size_px: int = Field(64, ge=8, le=512)
    m_per_px: float = Field(0.8, gt=0)
    ego_history: int = Field(10, ge=0)
    """Past ego positions drawn in channel 2."""


_METHOD_NAMES = ("taec", "flat_taec", "sac", "sac_constant", "ppo")


def _no_overrides() -> dict[str, dict[str, Any]]:
    return {m: {} for m in _METHOD_NAMES}


class SacParams(_FloatsAccepted):
    """SAC hyperparameters (REFERENCE §2b: the authors' code; params.yaml says which)."""

    lr: float = Field(3e-4, gt=0)
    """Learning rate of actor, critic and entropy coefficient."""
    gamma_step: float = Field(0.99, gt=0, le=1)
    """Discount per simulator step (``vehicle.dt_s``). A decision that runs k steps (a
    TaEc-RL skill or a SAC-constant hold, k = T) is discounted by ``gamma_step ** k``,
    as in the authors' code (0.99 per 0.1 s step: 0.904 per 1-s skill)."""
    gamma: float | None = Field(None, gt=0, le=1)
    """Discount per decision, set directly; null: ``gamma_step ** k`` (the default)."""
    tau: float = Field(0.005, gt=0, le=1)
    batch_size: int = Field(64, ge=1)
    buffer_size: int = Field(100_000, ge=1)
    learning_starts: int = Field(0, ge=0)
    """Decisions with uniformly random actions before the first update (0: none)."""
    train_freq: int = Field(1, ge=1)
    """Decisions per parallel env between two rounds of updates (SB3 ``train_freq``)."""
    gradient_steps: int = Field(1, ge=1)
    """Gradient steps per round (SB3 ``gradient_steps``). One gradient step per
    ``train_freq * train.n_envs / gradient_steps`` decisions: 1 here, 50 in the
    authors' runs (100 steps after 250 decisions of each of 20 envs)."""
    ent_coef: float | Literal["auto"] = 0.2
    """Entropy coefficient α: a number holds it fixed (the authors' code: 0.2);
    ``auto``: tuned towards ``target_entropy`` from ``initial_ent_coef`` (the paper's text)."""
    initial_ent_coef: float = Field(0.2, gt=0)
    """Start of the auto-tuned entropy coefficient (``ent_coef: auto`` only)."""
    target_entropy: float | Literal["auto"] = "auto"
    """Entropy target of ``ent_coef: auto``; ``auto``: SB3's −(action dimensions)."""
    lr_final: float | None = Field(None, gt=0)
    """Learning rate reached at gradient step ``lr_decay_end``, linearly from ``lr`` after
    step ``lr_decay_start``, and held after; null: ``lr`` throughout (the authors' code).
    A late decay holds a learnt policy still (issue 15 §1: the evaluation episodes are
    fixed, yet a seed's success moves by up to 25 points between two evaluations)."""
    lr_decay_start: int = Field(5000, ge=0)
    """Gradient step at which the decay to ``lr_final`` begins."""
    lr_decay_end: int = Field(10_000, ge=1)
    """Gradient step at which the learning rate reaches ``lr_final``."""
    encoder_loss: Literal["actor", "critic"] = "critic"
    """Which loss trains the BEV encoder that actor and critic share. ``actor``: SB3's
    ``share_features_extractor=True`` (the critic reads its features without gradient).
    ``critic``: the TD loss trains it and the actor reads detached features, as in
    SAC-AE and DrQ (Yarats et al., 2019, 2021), so the features are shaped by value."""

    @field_validator("ent_coef")
    @classmethod
    def _positive_alpha(cls, v: float | str) -> float | str:
        if not isinstance(v, str) and v <= 0:
            raise ParamsError(f"got {v}; accepted: a number > 0, or auto")
        return v

    @model_validator(mode="after")
    def _decay_window(self) -> Self:
        if self.lr_final is not None and self.lr_decay_end <= self.lr_decay_start:
            raise ParamsError(
                f"got {self.lr_decay_end}; accepted: an integer > lr_decay_start"
                f" ({self.lr_decay_start})",
                key="lr_decay_end",
            )
        return self

    def lr_decay(self) -> tuple[int, int, float] | None:
        """``(start, end, final)`` of the late decay in gradient steps, or None (constant)."""
        if self.lr_final is None:
            return None
        return (self.lr_decay_start, self.lr_decay_end, self.lr_final)

    def decision_gamma(self, steps_per_decision: int) -> float:
        """Discount per decision: ``gamma`` if set, else ``gamma_step ** steps_per_decision``."""
        return self.gamma if self.gamma is not None else self.gamma_step**steps_per_decision

    def updates_per_decision(self, n_envs: int) -> float:
        """Gradient steps per decision collected (1/50 in the authors' runs)."""
        return self.gradient_steps / (self.train_freq * n_envs)


class PpoParams(_FloatsAccepted):
    """PPO hyperparameters (one simulator step per decision)."""

    lr: float = Field(3e-4, gt=0)
    gamma_step: float = Field(0.99, gt=0, le=1)
    """Discount per simulator step, which for PPO is one decision."""
    gamma: float | None = Field(None, gt=0, le=1)
    """Discount per decision, set directly; null: ``gamma_step``."""
    n_steps: int = Field(2048, ge=2)
    """Steps per parallel env between updates (SB3 ``n_steps``)."""
    batch_size: int = Field(64, ge=2)
    n_epochs: int = Field(10, ge=1)

    def decision_gamma(self, steps_per_decision: int = 1) -> float:
        """Discount per decision: ``gamma`` if set, else ``gamma_step ** steps_per_decision``."""
        return self.gamma if self.gamma is not None else self.gamma_step**steps_per_decision


class MethodParams(_FloatsAccepted):
    """The five methods: TaEc-RL and its baselines."""

    names: list[str] = Field(default_factory=lambda: list(_METHOD_NAMES), min_length=1)
    latent_box: float = Field(1.0, gt=0)
    """SAC's action in [-1, 1]^d maps to z in [-latent_box, latent_box]^d (1: the
    authors' tanh-squashed z)."""
    encoder: Literal["lean", "nature"] = "lean"
    """``lean``: BevSpeedExtractor; ``nature``: SB3's default NatureCNN (for comparison)."""
    features_dim: int = Field(128, ge=2)
    """Output size of the lean BEV + speed encoder."""
    sac: SacParams = Field(default_factory=SacParams)
    """SAC hyperparameters of taec, flat_taec, sac and sac_constant."""
    ppo: PpoParams = Field(default_factory=PpoParams)
    overrides: dict[str, dict[str, Any]] = Field(default_factory=_no_overrides)
    """Per-method changes to ``sac`` / ``ppo``, one entry per method in ``names`` (``{}``
    for none), e.g. ``sac_constant: {gamma: 0.9}``. Each ``train`` cell tracks only its
    own entry in DVC, so changing one method's override reruns only that method."""

    def sac_for(self, method: str) -> SacParams:
        """The SAC hyperparameters of ``method``: ``sac`` with its overrides applied."""
        return SacParams.model_validate({**self.sac.model_dump(), **self.overrides.get(method, {})})

    def ppo_for(self, method: str = "ppo") -> PpoParams:
        """The PPO hyperparameters of ``method``: ``ppo`` with its overrides applied."""
        return PpoParams.model_validate({**self.ppo.model_dump(), **self.overrides.get(method, {})})

    @field_validator("overrides")
    @classmethod
    def _overrides(cls, ov: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
        for method, changes in ov.items():
            if method not in _METHOD_NAMES:
                raise ParamsError(
                    f"got {method!r}; accepted: {', '.join(_METHOD_NAMES)}", key=method
                )
            model: type[BaseModel] = PpoParams if method == "ppo" else SacParams
            for k in changes:
                if k not in model.model_fields:
                    raise ParamsError(
                        f"unknown key {k!r}; accepted: {', '.join(model.model_fields)}",
                        key=f"{method}.{k}",
                    )
            try:
                model.model_validate({**model().model_dump(), **changes})
            except ValidationError as e:
                err = e.errors()[0]
                raise ParamsError(
                    str(err["msg"]), key=f"{method}.{'.'.join(map(str, err['loc']))}"
                ) from None
        return ov

    @field_validator("names")
    @classmethod
    def _names(cls, ns: list[str]) -> list[str]:
        for i, n in enumerate(ns):
            if n not in _METHOD_NAMES:
                raise ParamsError(f"got {n!r}; accepted: {', '.join(_METHOD_NAMES)}", key=f"[{i}]")
        if len(set(ns)) != len(ns):
            raise ParamsError("must not repeat a method")
        return ns

    @model_validator(mode="after")
    def _one_override_per_method(self) -> Self:
        missing = [m for m in self.names if m not in self.overrides]
        if missing:
            raise ParamsError(
                f"no entry for {', '.join(missing)}; accepted: one mapping per method in"
                " methods.names ({} for none), because DVC tracks methods.overrides.<method>",
                key="overrides",
            )
        return self


class TrainParams(_FloatsAccepted):
    """Budgets and evaluation of the RL runs."""

    seeds: list[int] = Field(default_factory=lambda: [0, 1, 2], min_length=1)
    iterations: int = Field(100_000, ge=1)
    """Gradient steps (back-propagations) per run."""
    eval_every: int = Field(1000, ge=1)
    """Iterations between evaluations."""
    eval_episodes: int = Field(20, ge=1)
    """Episodes per evaluation, on fixed seeds disjoint from training (authors: 20)."""
    n_envs: int = Field(1, ge=1)
    """Parallel training envs of a run (SB3 DummyVecEnv, one process; authors: 20)."""
    checkpoint_every: int = Field(5000, ge=1)
    """Iterations between checkpoints (model, replay buffer, RNG, curve)."""
    executor: Literal["local", "ray", "sequential"] = "local"
    """``local``: the seeds of a cell run in parallel in spawned processes on this
    machine, opening no port; ``ray``: as Ray tasks (a private cluster, or the one
    ``RAY_ADDRESS`` names; a named ``RAY_ADDRESS`` always means Ray); ``sequential``:
    one after another in the stage's process."""
    cpus_per_run: int = Field(1, ge=1)
    """CPU cores (Ray resources and torch threads) per run."""
    workers: int | None = Field(None, ge=1)
    """Runs at once on this machine under the ``local`` executor (the ``grid`` stage runs
    every out-of-date run of every cell at once, up to this); null: the cores divided by
    ``cpus_per_run``. Under Ray the cluster's CPUs set the capacity instead."""
    storage: str | None = None
    """Where runs keep their checkpoints and recordings so that any node can reach them:
    a URI that ``pyarrow.fs`` opens (``file:///shared/taec``, ``s3://bucket/prefix``),
    as Ray Train's ``storage_path``; a seed retried on another node resumes from there.
    null: under ``data/checkpoints/`` on the machine running the seed (one machine, or a
    cluster sharing the data root)."""
    max_retries: int = Field(2, ge=0, le=100)
    """Times a seed whose process dies (killed, out of memory) is started again, from its
    last checkpoint, under the ``local`` and ``ray`` executors; the other seeds carry on."""
    device: Literal["auto", "cpu", "cuda"] = "auto"
    """Torch device of the learners; ``auto``: CUDA when present."""

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, seeds: list[int]) -> list[int]:
        return _no_repeats(seeds, "seed")

    @field_validator("storage")
    @classmethod
    def _storage(cls, uri: str | None) -> str | None:
        if uri is not None and "://" not in uri:
            raise ValueError(
                f"{uri!r} is not a URI: give scheme://path (file:///shared/taec,"
                " s3://bucket/prefix), or null for data/checkpoints/"
            )
        return uri

    @model_validator(mode="after")
    def _budgets(self) -> Self:
        for name in ("eval_every", "checkpoint_every"):
            if getattr(self, name) > self.iterations:
                raise ParamsError(
                    f"{getattr(self, name)} exceeds train.iterations = {self.iterations}",
                    key=name,
                )
        return self


class AblationParams(_FloatsAccepted):
    """TaEc-RL over skill horizon x latent size (paper Sec. IV ablation)."""

    scenario: Literal["highway", "roundabout", "intersection"] = "highway"
    horizons: list[int] = Field(default_factory=lambda: [1, 10, 20], min_length=1)
    latent_dims: list[int] = Field(default_factory=lambda: [2, 5, 10], min_length=1)
    seeds: list[int] = Field(default_factory=lambda: [0, 1, 2], min_length=1)
    iterations: int = Field(100_000, ge=1)
    """Gradient steps per run; evaluation and checkpoints follow ``train``."""

    @field_validator("seeds", "horizons", "latent_dims")
    @classmethod
    def _unique(cls, values: list[int], info: ValidationInfo) -> list[int]:
        what = {"seeds": "seed", "horizons": "horizon", "latent_dims": "latent size"}
        return _no_repeats(values, what[str(info.field_name)])


class RecordingParams(_FloatsAccepted):
    """Rollout recordings (MCAP for Foxglove, ``.rrd`` for Rerun) of the RL runs."""

    enabled: bool = True
    """Record evaluation episodes (all of them) and training episodes (at a stride)."""
    formats: list[Literal["mcap", "rrd"]] = Field(
        default_factory=lambda: ["mcap", "rrd"],  # type: ignore[arg-type]  # literals
        min_length=1,
    )
    """Which files to write per episode."""
    train_every_episodes: int = Field(1, ge=0)
    """Record every k-th training episode, lightweight (no BEV); 0: none."""
    bev_every_steps: int = Field(1, ge=1)
    """Evaluation episodes carry the BEV observation every k steps."""
    scene_radius_m: float = Field(150.0, gt=0)
    """Other vehicles are recorded while their centre is within this distance of the
    ego [m]. highway-v0 spreads its 50 vehicles over kilometres: about 4 are within
    150 m (3x the BEV's view), and boxes dominate a recording's cost."""


class ReportParams(_FloatsAccepted):
    """The ``aggregate`` stage: budgets and thresholds of the report's tables."""

    iteration_budgets: list[int] = Field(
        default_factory=lambda: [2500, 5000, 10000, 20000], min_length=1
    )
    """Gradient-step budgets of the tables (the final evaluation is always added)."""
    wall_time_budgets_s: list[float] = Field(
        default_factory=lambda: [3600.0, 14400.0, 43200.0, 86400.0], min_length=1
    )
    """Wall-time budgets of the tables [s]."""
    env_step_budgets: list[int] = Field(
        default_factory=lambda: [10_000, 100_000, 1_000_000], min_length=1
    )
    """Simulator-step budgets of the tables (0.1-s steps; a T-step skill is T of them)."""
    success_thresholds: list[float] = Field(default_factory=lambda: [0.6, 0.9], min_length=1)
    """Iterations to the first evaluation whose seed-mean success reaches each of these."""
    final_window: int = Field(3, ge=1)
    """"Final" = the mean of each seed's last k evaluations (curves oscillate)."""

    @field_validator("iteration_budgets", "wall_time_budgets_s", "env_step_budgets")
    @classmethod
    def _increasing(cls, bs: list[Any]) -> list[Any]:
        if any(b <= 0 for b in bs) or any(b >= c for b, c in zip(bs, bs[1:], strict=False)):
            raise ParamsError(f"got {bs}; accepted: positive, strictly increasing values")
        return bs

    @field_validator("success_thresholds")
    @classmethod
    def _fractions(cls, ts: list[float]) -> list[float]:
        if any(not 0.0 < t <= 1.0 for t in ts):
            raise ParamsError(f"got {ts}; accepted: success rates in (0, 1]")
        return ts


class Params(_Strict):
    """Everything in params.yaml."""

    seed: int = Field(0, ge=0)
    """Master seed for every random choice in the pipeline."""
    vehicle: VehicleParams = Field(default_factory=VehicleParams)
    lattice: LatticeParams
    speed_profile: SpeedProfileParams
    library: LibraryParams
    vae: VaeParams = Field(default_factory=VaeParams)
    diversity: DiversityParams = Field(default_factory=DiversityParams)
    scenarios: ScenarioParams = Field(default_factory=ScenarioParams)
    reward: RewardParams = Field(default_factory=RewardParams)
    bev: BevParams = Field(default_factory=BevParams)
    methods: MethodParams = Field(default_factory=MethodParams)
    train: TrainParams = Field(default_factory=TrainParams)
    ablation: AblationParams = Field(default_factory=AblationParams)
    recording: RecordingParams = Field(default_factory=RecordingParams)
    report: ReportParams = Field(default_factory=ReportParams)

    @model_validator(mode="after")
    def _cross(self) -> Self:
        if self.vae.latent_squash == "tanh" and self.methods.latent_box > 1.0:
            raise ParamsError(
                f"{self.methods.latent_box} is beyond the decoder's latents: with"
                " vae.latent_squash = tanh they lie in (-1, 1); accepted: (0, 1]",
                key="methods.latent_box",
            )
        if self.train.eval_every > self.ablation.iterations:
            raise ParamsError(
                f"{self.ablation.iterations} is below train.eval_every = {self.train.eval_every}"
                " (the ablation evaluates on train's schedule)",
                key="ablation.iterations",
            )
        steps = self.speed_profile.horizon_s / self.vehicle.dt_s
        if abs(steps - round(steps)) > 1e-9:
            raise ParamsError(
                "must be a whole number of vehicle.dt_s steps", key="speed_profile.horizon_s"
            )
        for t_s in self.speed_profile.settle_times():
            if not 0.0 < t_s <= self.speed_profile.horizon_s:
                raise ParamsError(
                    f"{t_s} must lie in (0, speed_profile.horizon_s ="
                    f" {self.speed_profile.horizon_s}]",
                    key="speed_profile.settle_times_s",
                )
        for i, v0 in enumerate(self.diversity.v0_mps):
            if not self.vehicle.speed_min_mps <= v0 <= self.vehicle.speed_max_mps:
                raise ParamsError(
                    f"{v0} must lie within [vehicle.speed_min_mps, vehicle.speed_max_mps]"
                    f" = [{self.vehicle.speed_min_mps}, {self.vehicle.speed_max_mps}]",
                    key=f"diversity.v0_mps[{i}]",
                )
        for a_r in self.speed_profile.ramp_accels_mps2 or []:
            if a_r == 0.0 or abs(a_r) > self.vehicle.accel_max_mps2:
                raise ParamsError(
                    f"{a_r} must be non-zero and within ±vehicle.accel_max_mps2 ="
                    f" ±{self.vehicle.accel_max_mps2}",
                    key="speed_profile.ramp_accels_mps2",
                )
        for d in self.speed_profile.ramp_delays_s or []:
            if not 0.0 <= d < self.speed_profile.horizon_s:
                raise ParamsError(
                    f"{d} must lie in [0, speed_profile.horizon_s ="
                    f" {self.speed_profile.horizon_s})",
                    key="speed_profile.ramp_delays_s",
                )
        for name in ("v0_mps", "v_end_mps"):
            g: GridRange = getattr(self.speed_profile, name)
            if g.min < self.vehicle.speed_min_mps or g.max > self.vehicle.speed_max_mps:
                raise ParamsError(
                    "must lie within [vehicle.speed_min_mps, vehicle.speed_max_mps]"
                    f" = [{self.vehicle.speed_min_mps}, {self.vehicle.speed_max_mps}]",
                    key=f"speed_profile.{name}",
                )
        a = self.speed_profile.a0_mps2
        if max(abs(a.min), abs(a.max)) > self.vehicle.accel_max_mps2:
            raise ParamsError(
                f"must lie within ±vehicle.accel_max_mps2 = ±{self.vehicle.accel_max_mps2}",
                key="speed_profile.a0_mps2",
            )
        n_steps = round(steps)
        for h in self.library.horizons:
            if h > n_steps:
                raise ParamsError(
                    f"{h} exceeds the raw trajectory's {n_steps} steps"
                    " (speed_profile.horizon_s / vehicle.dt_s)",
                    key="library.horizons",
                )
        if self.vae.main_horizon not in self.library.horizons:
            raise ParamsError(
                f"{self.vae.main_horizon} is not in library.horizons {self.library.horizons}",
                key="vae.main_horizon",
            )
        if self.vae.main_latent_dim not in self.vae.latent_dims:
            raise ParamsError(
                f"{self.vae.main_latent_dim} is not in vae.latent_dims {self.vae.latent_dims}",
                key="vae.main_latent_dim",
            )
        for name, values, allowed, where in (
            ("horizons", self.ablation.horizons, self.library.horizons, "library.horizons"),
            ("latent_dims", self.ablation.latent_dims, self.vae.latent_dims, "vae.latent_dims"),
        ):
            extra = [v for v in values if v not in allowed]
            if extra:
                raise ParamsError(
                    f"{extra} not in {where} {allowed} (no library or VAE for them)",
                    key=f"ablation.{name}",
                )
        return self

    @property
    def raw_steps(self) -> int:
        """Number of steps in a raw trajectory, T_h / dt (states are 0..raw_steps)."""
        return round(self.speed_profile.horizon_s / self.vehicle.dt_s)


_TYPE_WORDS = {
    "int_type": "an integer",
    "int_parsing": "an integer",
    "float_type": "a number",
    "float_parsing": "a number",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "bool_type": "true or false",
    "string_type": "a string",
}


def _key(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "<top level>"


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model class that owns the mapping at ``loc`` (for accepted keys)."""
    model: Any = Params
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        ann = field.annotation
        model = ann if isinstance(ann, type) and issubclass(ann, BaseModel) else None
        if model is None:
            return None
    return model if isinstance(model, type) and issubclass(model, BaseModel) else None


def _one_line(err: Mapping[str, Any], source: str) -> str:
    loc = tuple(err["loc"])
    typ = err["type"]
    if typ == "extra_forbidden":
        parent = _model_at(loc[:-1])
        accepted = ", ".join(parent.model_fields) if parent else "?"
        return f"{source}: unknown key '{_key(loc)}'; accepted keys here: {accepted}"
    if typ == "missing":
        return f"{source}: missing key '{_key(loc)}'"
    if typ in _TYPE_WORDS:
        return f"{source}: key '{_key(loc)}' must be {_TYPE_WORDS[typ]}, got {err.get('input')!r}"
    msg = str(err.get("msg", "invalid")).removeprefix("Value error, ")
    ctx = err.get("ctx") or {}
    if typ in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        return f"{source}: key '{_key(loc)}' = {err.get('input')!r}: {msg}"
    pe = ctx.get("error")
    if isinstance(pe, ParamsError):
        key = _key(loc)
        if pe.key:
            key = key + pe.key if pe.key.startswith("[") else _key(loc + tuple(pe.key.split(".")))
        return f"{source}: key '{key}': {pe}"
    return f"{source}: key '{_key(loc)}': {msg}"


def params_hash(params: Params, sections: set[str]) -> str:
    """A 16-hex-digit hash of the named top-level sections of ``params``."""
    blob = json.dumps(params.model_dump(include=sections, mode="json"), sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


class _DuplicateKey(ValueError):
    """A mapping names one key twice (YAML would keep the last value silently)."""


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML's SafeLoader, refusing a key that a mapping repeats.

    Hand-written because PyYAML has no option for it: ``safe_load`` keeps the last
    value, so ``iterations:`` written twice would silently train the second budget.
    """

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)  # type: ignore[no-untyped-call]
            line = key_node.start_mark.line + 1
            if not isinstance(key, str | int | float | bool):
                continue  # a complex key: SafeLoader's own checks apply
            if key in seen:
                raise _DuplicateKey(
                    f"key {key!r} appears twice in one mapping (lines {seen[key]} and {line})"
                )
            seen[key] = line
        return super().construct_mapping(node, deep=deep)


def validate_mapping(raw: dict[str, Any], source: str) -> Params:
    """``raw`` (a params mapping read from ``source``) as a validated :class:`Params`;
    raises :class:`ParamsError` with one line naming the first bad key and what it
    accepts (and how many more problems there are)."""
    try:
        return Params.model_validate(raw)
    except ValidationError as e:
        errs = e.errors()
        line = _one_line(errs[0], source)
        if len(errs) > 1:
            line += f" (and {len(errs) - 1} more problem{'s' if len(errs) > 2 else ''})"
        raise ParamsError(line) from None


def load_params(path: str | Path = "params.yaml") -> Params:
    """Parse and validate ``path``; raise :class:`ParamsError` with one line on any problem."""
    path = Path(path)
    source = path.name
    try:
        raw = yaml.load(path.read_text(), Loader=_UniqueKeyLoader)  # a SafeLoader
    except FileNotFoundError as e:
        raise ParamsError(f"{path}: no such file") from e
    except IsADirectoryError as e:
        raise ParamsError(f"{path}: is a directory, not a params file") from e
    except UnicodeDecodeError as e:
        raise ParamsError(f"{source}: not a text file ({e.reason} at byte {e.start})") from e
    except OSError as e:
        raise ParamsError(f"{path}: cannot be read ({e.strerror})") from e
    except _DuplicateKey as e:
        raise ParamsError(f"{source}: {e}") from e
    except yaml.YAMLError as e:
        first = str(e).splitlines()[0] if str(e) else "invalid YAML"
        raise ParamsError(f"{source}: not valid YAML ({first})") from e
    if not isinstance(raw, dict):
        raise ParamsError(f"{source}: the top level must be a mapping of sections")
    params = validate_mapping(raw, source)
    missing = _missing_keys(params.model_dump(mode="json"), raw)
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise ParamsError(
            f"{source}: missing key '{missing[0]}'{more}; a params file spells out every"
            " key, as params.yaml does (DVC tracks only the keys a file has, so a default"
            " would be an untracked parameter)"
        )
    return params


def _missing_keys(full: dict[str, Any], given: dict[str, Any], prefix: str = "") -> list[str]:
    """Dotted keys of ``full`` (a validated params dump) that ``given`` (the file) lacks."""
    out = []
    for key, value in full.items():
        if key not in given:
            out.append(prefix + key)
        elif isinstance(value, dict) and isinstance(given[key], dict):
            out += _missing_keys(value, given[key], f"{prefix}{key}.")
    return out


def load_params_or_exit(path: str | Path = "params.yaml") -> Params:
    """Like :func:`load_params`, but print the one-line error and exit with code 2."""
    try:
        return load_params(path)
    except ParamsError as e:
        print(f"error: {e}", file=sys.stderr)
        raise SystemExit(2) from None


def main(argv: list[str] | None = None) -> int:
    """``python -m taec.params [params.yaml]``: validate and report; exit 2 if invalid."""
    args = sys.argv[1:] if argv is None else argv
    path = args[0] if args else "params.yaml"
    load_params_or_exit(path)
    print(f"{path}: ok")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
