"""Benchmark: the 5-channel BEV's cost per observation against highway-env's Kinematics.

On a stock ``highway-v0`` (50 vehicles), drives a few steps with random actions and, at
every step, times only the rendering (``BevRenderer.render``, push + draw; the ``vehicles_array``
extraction from the live env separately) at 64 x 64 (0.8 m/px), 128 x 128 (0.4 m/px) and
the paper's 200 x 200 (0.25 m/px), and, in the same run, the stock ``Kinematics``
observation's ``observe()``. Also times ``RoadRaster.from_network`` (once per episode) and
saves a PNG of the five channels side by side, one row per size, next to highway-env's
own rendering of the same square (screen settings only) rotated so that the ego faces
up (highway-env's view does not turn with the ego, so they match when its heading ~ 0).
In the stock config one env step is 1 s, so t-1 and t-2 are 1 s and 2 s back.

    python benchmarks/bev.py [OUT_PNG] [--steps 8] [--repeats 50] [--seed 0]
"""

from __future__ import annotations

import argparse
import copy
import os
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")  # "dummy" renders all zeros

import gymnasium as gym  # noqa: E402
import highway_env  # noqa: E402,F401

from taec.envs.bev import BevRenderer, BevSpec, RoadRaster, vehicles_array  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SPECS = [BevSpec(64, 0.8), BevSpec(128, 0.4), BevSpec(200, 0.25)]
CHANNELS = ["road / route", "ego history", "vehicles t", "vehicles t-1", "vehicles t-2"]


def _mean_s(fn: Callable[[], object], repeats: int) -> float:
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - t0) / repeats


def _save_png(path: Path, frame: np.ndarray | None, obs: list[np.ndarray]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ncol = 6
    fig, axes = plt.subplots(len(obs), ncol, figsize=(2.3 * ncol, 2.5 * len(obs)))
    for r, (spec, o) in enumerate(zip(SPECS, obs, strict=True)):
        ax = axes[r, 0]
        if frame is not None and r == 0:
            # highway-env draws +x right, +y down; rotate 90 deg anticlockwise: ego faces up.
            ax.imshow(np.rot90(frame, k=1))
            ax.set_title(
                f"highway-env render, same {SPECS[0].view_m:.1f} m\nsquare, rotated 90° CCW",
                fontsize=8,
            )
        ax.axis("off")
        for c in range(5):
            ax = axes[r, c + 1]
            ax.imshow(o[c], cmap="gray", vmin=0, vmax=255, interpolation="nearest")
            er, ec = spec.ego_pixel
            ax.plot([ec - 0.5], [er - 0.5], marker="^", color="tab:red", markersize=4)
            ax.set_title(f"{c}: {CHANNELS[c]}\n{spec.size_px}px @ {spec.m_per_px} m/px", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle("BEV on highway-v0 (ego = red triangle, facing up; +y side = right)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    """Run the benchmark, print its figures and save the example PNG."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", default=str(REPO / "benchmarks/out/bev_highway.png"))
    ap.add_argument("--steps", type=int, default=8, help="env steps to time over")
    ap.add_argument("--repeats", type=int, default=50, help="renders timed per step")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    # Stock dynamics and observation (50 vehicles, 15 Hz simulation, 1 Hz policy); only
    # the screen is changed, so that highway-env's render covers the 64 px BEV's square.
    view = SPECS[0].view_m
    screen = {
        "screen_width": 256,
        "screen_height": 256,
        "scaling": 256 / view,
        "centering_position": [0.5, 0.5],
    }
    env = gym.make("highway-v0", render_mode="rgb_array", config=screen)
    env.reset(seed=args.seed)
    env.action_space.seed(args.seed)
    u: Any = env.unwrapped
    ego = u.vehicle
    x = float(ego.position[0])

    t0 = time.perf_counter()
    RoadRaster.from_network(u.road.network, route=[ego.lane_index], m_per_cell=0.4)
    t_full = time.perf_counter() - t0
    bounds = (x - 100.0, -40.0, x + 1500.0, 56.0)  # what a 40-s episode can reach
    t0 = time.perf_counter()
    RoadRaster.from_network(u.road.network, route=[ego.lane_index], m_per_cell=0.4, bounds=bounds)
    t_bounded = time.perf_counter() - t0

    renderers = []
    for spec in SPECS:
        rr = RoadRaster.from_network(
            u.road.network, route=[ego.lane_index], m_per_cell=spec.m_per_px / 2, bounds=bounds
        )
        renderers.append(BevRenderer(spec, rr, history=10))

    t_render: list[list[float]] = [[] for _ in SPECS]
    t_extract: list[float] = []
    t_kin: list[float] = []
    n_veh: list[int] = []
    obs_last: list[np.ndarray] = []
    for _ in range(args.steps):
        env.step(env.action_space.sample())
        ego = u.vehicle
        others = vehicles_array(u.road.vehicles, exclude=ego)
        n_veh.append(others.shape[0])
        t_extract.append(
            _mean_s(partial(vehicles_array, u.road.vehicles, exclude=ego), args.repeats)
        )
        obs_last = []
        for k, r in enumerate(renderers):
            # Time push + draw on a copy (it keeps pushing this same state), then advance
            # the real renderer once.
            scratch = copy.deepcopy(r)
            call = partial(scratch.render, ego.position, ego.heading, others)
            t_render[k].append(_mean_s(call, args.repeats))
            obs_last.append(r.render(ego.position, ego.heading, others))
        t_kin.append(_mean_s(u.observation_type.observe, max(5, args.repeats // 5)))

    frame: Any = env.render()
    env.close()
    _save_png(Path(args.out), frame, obs_last)

    print(
        f"highway-v0 stock, seed {args.seed}: {args.steps} random steps, "
        f"{min(n_veh)}-{max(n_veh)} other vehicles"
    )
    print(f"per observation, median over steps of the mean of {args.repeats} calls:")
    for spec, ts in zip(SPECS, t_render, strict=True):
        ms = statistics.median(ts) * 1e3
        print(
            f"  BEV {spec.size_px:3d}x{spec.size_px:<3d} @ {spec.m_per_px:4.2f} m/px "
            f"render:        {ms:6.3f} ms"
        )
    print(
        f"  vehicles_array (N, 5) from the live env:        "
        f"{statistics.median(t_extract) * 1e3:6.3f} ms"
    )
    print(
        f"  stock Kinematics observe():                     "
        f"{statistics.median(t_kin) * 1e3:6.3f} ms"
    )
    print("once per episode, RoadRaster.from_network at 0.4 m/cell:")
    print(f"  all of the 10-km lanes:     {t_full * 1e3:7.1f} ms")
    print(f"  bounds x in [x0-100, x0+1500] m: {t_bounded * 1e3:7.1f} ms")
    print(f"saved {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
