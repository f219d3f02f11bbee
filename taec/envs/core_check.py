"""The traffic core against the reference, whole episodes at a time.

For one scenario (one per process: highway-env's intersection edits class attributes),
two envs are built from the same params, one with ``scenarios.sim_core: reference`` and
one with ``fast``. Each seed resets both, drives both with the same actions and compares,
after every simulation step, every vehicle's position, heading, speed, lane and crash
flag, and the episode's termination. An episode is *identical* when every number is
equal bit for bit; it *diverges* at the first quantity that is not (a position farther
than ``tolerance_m`` from the reference, or any other quantity unequal), which is
reported as step, vehicle and quantity.

Policies (each env runs its own driver, whose actions are compared too: the careful
driver reads and updates the rules' state of the env it drives):

* ``zero``: acceleration and steering 0;
* ``careful``: :func:`taec.envs.scripted.careful_driver`;
* ``skill``: a random latent-skill policy: z uniform in the latent box, decoded by a
  skill VAE (a trained one from ``--vae``, else an untrained one seeded per episode)
  into T controls that run open loop, as TaEc-RL runs them.

    python -m taec.envs.core_check highway --policy careful --seeds 100
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import Counter
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from taec.envs.scenarios import ScenarioEnv, make_scenario
from taec.params import Params, load_params

__all__ = ["Divergence", "EpisodeComparison", "POLICIES", "compare_episode", "compare", "main"]

POLICIES = ("zero", "careful", "skill")


@dataclass(frozen=True)
class Divergence:
    """The first difference of an episode between the reference and the core."""

    step: int
    """Simulation steps since reset (0: right after reset)."""
    vehicle: int
    """Row in ``road.vehicles`` (0 is the ego), -1 for the episode itself."""
    quantity: str
    reference: str
    fast: str

    def __str__(self) -> str:
        return (
            f"step {self.step}, vehicle {self.vehicle}, {self.quantity}: "
            f"reference {self.reference}, fast {self.fast}"
        )


@dataclass(frozen=True)
class EpisodeComparison:
    """One seed's episode under both cores."""

    seed: int
    steps: int
    termination: str | None
    identical: bool
    """Every compared number equal bit for bit."""
    within_tolerance: bool
    """Positions within the tolerance, everything else equal."""
    divergence: Divergence | None
    max_position_error_m: float
    core_steps: int
    """Steps the fast env ran on the compiled core (the rest fell back to the reference)."""
    events: dict[str, int]
    """What the core met in the episode (:attr:`taec.envs.core_road.CoreRoad.core_steps`)."""


def _state(env: ScenarioEnv) -> list[tuple[Any, ...]]:
    return [
        (
            float(v.position[0]),
            float(v.position[1]),
            float(v.heading),
            float(v.speed),
            getattr(v, "lane_index", None),
            bool(v.crashed),
        )
        for v in env.inner.road.vehicles
    ]


_QUANTITIES = ("x", "y", "heading", "speed", "lane", "crashed")


def _first_difference(
    step: int, ref: list[tuple[Any, ...]], fast: list[tuple[Any, ...]], tol: float
) -> tuple[Divergence | None, bool, float]:
    """(first unequal quantity or None, all within tolerance, max position error [m])."""
    if len(ref) != len(fast):
        d = Divergence(step, -1, "vehicle count", str(len(ref)), str(len(fast)))
        return d, False, math.inf
    first: Divergence | None = None
    ok = True
    err = 0.0
    for k, (a, b) in enumerate(zip(ref, fast, strict=True)):
        e = math.hypot(a[0] - b[0], a[1] - b[1])
        err = max(err, e)
        for q, va, vb in zip(_QUANTITIES, a, b, strict=True):
            if va != vb or (isinstance(va, float) and math.copysign(1, va) != math.copysign(1, vb)):
                if first is None:
                    first = Divergence(step, k, q, repr(va), repr(vb))
                if q in ("x", "y"):
                    ok = ok and e <= tol
                elif q != "heading" and q != "speed":
                    ok = False
                elif abs(va - vb) > tol:
                    ok = False
    return first, ok, err


def _actions(
    policy: str, env: ScenarioEnv, params: Params, seed: int, vae: Any
) -> Iterator[np.ndarray]:
    """The policy's normalised actions on ``env``, forever."""
    if policy == "zero":
        while True:
            yield np.zeros(2, dtype=np.float32)
    if policy == "careful":
        from taec.envs.scripted import careful_driver

        driver = careful_driver(env.name)
        while True:
            yield driver(env)
    if policy == "skill":
        import torch

        # LatentSkillWrapper.decode's steps (taec.methods sits above taec.envs)
        bike = vae.config.bicycle
        scale = np.array([bike.accel_max_mps2, bike.steer_max_rad])
        box = params.methods.latent_box
        rng = np.random.default_rng(seed)
        while True:
            z = rng.uniform(-1.0, 1.0, size=vae.config.latent_dim) * box
            v0 = torch.tensor([float(env.ego.speed)], dtype=torch.float32)
            with torch.no_grad():
                controls, _ = vae.decode(
                    torch.as_tensor(z, dtype=torch.float32).reshape(1, -1),
                    v0.clamp(0.0, bike.speed_max_mps),
                )
            yield from (controls[0].numpy().astype(np.float64) / scale).astype(np.float32)
    raise ValueError(f"unknown policy {policy!r}; accepted: {', '.join(POLICIES)}")


def _skill_vae(params: Params, path: Path | None) -> Any:
    import torch

    from taec.vae.model import SkillVAE, VaeConfig

    if path is not None:
        return SkillVAE.load(path)
    torch.manual_seed(params.seed)
    cfg = VaeConfig.from_params(params, params.vae.main_horizon, params.vae.main_latent_dim)
    return SkillVAE(cfg).eval()


def compare_episode(
    ref: ScenarioEnv,
    fast: ScenarioEnv,
    policy: Callable[[ScenarioEnv], Iterator[np.ndarray]],
    seed: int,
    tol: float,
) -> EpisodeComparison:
    """Run one episode of ``seed`` on both envs, each driven by its own ``policy(env)``,
    and compare every step."""
    ref.reset(seed=seed)
    fast.reset(seed=seed)
    act_ref, act_fast = policy(ref), policy(fast)
    steps, identical, within, err_max = 0, True, True, 0.0
    first: Divergence | None = None
    termination: str | None = None
    done = False
    while True:
        d, ok, err = _first_difference(steps, _state(ref), _state(fast), tol)
        err_max = max(err_max, err)
        if d is not None:
            identical = False
            first = first or d
        within = within and ok
        if not within or done:
            break
        a, b = next(act_ref), next(act_fast)
        if not np.array_equal(np.asarray(a).view(np.uint8), np.asarray(b).view(np.uint8)):
            identical = within = False
            first = first or Divergence(steps, 0, "action", repr(a.tolist()), repr(b.tolist()))
            break
        _, _, term_r, trunc_r, info_r = ref.step(a)
        _, _, term_f, trunc_f, info_f = fast.step(b)
        steps += 1
        termination = info_r["termination"]
        if (term_r, trunc_r, info_r["termination"]) != (term_f, trunc_f, info_f["termination"]):
            identical = within = False
            first = first or Divergence(
                steps, -1, "termination", str(info_r["termination"]), str(info_f["termination"])
            )
            break
        done = bool(term_r or trunc_r)
    events = dict(getattr(fast.inner.road, "core_steps", {}))  # a new road every reset
    core_steps = events.pop("step_core", 0)
    return EpisodeComparison(
        seed, steps, termination, identical, within, first, err_max, core_steps, events
    )


def compare(
    name: str,
    params: Params,
    policy: str,
    seeds: range,
    tol: float = 1e-9,
    vae_path: Path | None = None,
    progress: bool = False,
) -> list[EpisodeComparison]:
    """Compare ``seeds`` episodes of scenario ``name`` under ``policy`` (module docstring)."""
    sc = params.scenarios
    ref = make_scenario(
        name,
        params.model_copy(update={"scenarios": sc.model_copy(update={"sim_core": "reference"})}),
    )
    fast = make_scenario(
        name, params.model_copy(update={"scenarios": sc.model_copy(update={"sim_core": "fast"})})
    )
    vae = _skill_vae(params, vae_path) if policy == "skill" else None
    out = []
    it: Any = tqdm(seeds, desc=f"{name}/{policy}", disable=not progress)
    for seed in it:
        if policy == "skill" and vae_path is None:
            vae = _skill_vae(params.model_copy(update={"seed": seed}), None)

        def drive(env: ScenarioEnv, seed: int = seed, vae: Any = vae) -> Iterator[np.ndarray]:
            return _actions(policy, env, params, seed, vae)

        out.append(compare_episode(ref, fast, drive, seed, tol))
    return out


def summary(results: list[EpisodeComparison]) -> dict[str, Any]:
    """Counts and the divergences of ``results``, as a JSON-able dict."""
    return {
        "episodes": len(results),
        "identical": sum(r.identical for r in results),
        "within_tolerance": sum(r.within_tolerance for r in results),
        "steps": sum(r.steps for r in results),
        "core_steps": sum(r.core_steps for r in results),
        "max_position_error_m": max((r.max_position_error_m for r in results), default=0.0),
        "core_events": dict(sum((Counter(r.events) for r in results), Counter())),
        "divergences": [
            {"seed": r.seed, "first": str(r.divergence), **asdict(r.divergence)}
            for r in results
            if r.divergence is not None
        ],
    }


def main(argv: list[str] | None = None, run: Callable[..., Any] = compare) -> int:
    """CLI: print one JSON summary line; returns 0 when every episode is within tolerance."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--policy", choices=POLICIES, default="zero")
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--params", type=Path, default=Path("params.yaml"))
    ap.add_argument("--vae", type=Path, default=None, help="a trained skill VAE (.pt)")
    ap.add_argument("--tolerance-m", type=float, default=1e-9)
    args = ap.parse_args(argv)
    params = load_params(args.params)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    results = run(args.scenario, params, args.policy, seeds, args.tolerance_m, args.vae, True)
    out = {"scenario": args.scenario, "policy": args.policy, **summary(results)}
    print(json.dumps(out))
    return 0 if out["within_tolerance"] == out["episodes"] else 1


if __name__ == "__main__":
    sys.exit(main())
