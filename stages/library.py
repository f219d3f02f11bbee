"""DVC stage ``library@T``: slice, ego-frame and 5-D filter raw trajectories -> skills.

Writes ``data/library/T{T}/``: ``skills.parquet`` (skill_id, step, t, x, y, heading, v,
s, source_traj, source_step), ``metrics.json``, ``endpoints.csv`` (a dvc plot) and the
Fig. 3 PNGs (``fig3a_paths.png``, ``fig3b_speed.png``, ``fig3c_occupancy.png``) and the
diversity check (``fig_diversity.png``; ``metrics.json["diversity"]``: the share of the
smooth feasible manoeuvres the library covers at each v0, :mod:`taec.skills.diversity`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from taec.figures import subsample
from taec.inputs import InputError, exit_on_input_error
from taec.io import staged_dir, write_csv, write_json, write_parquet
from taec.layout import DataLayout, stage_parser
from taec.params import load_params_or_exit
from taec.skills import diversity, figures
from taec.skills.compose import RawTrajectories, raw_from_parquet
from taec.skills.library import build_library, skills_to_frame


def read_raw_input(path: Path, rebuild: str) -> RawTrajectories:
    """The raw trajectories at ``path`` (:func:`raw_from_parquet`: float32 states);
    InputError naming ``rebuild`` when the file is missing or unreadable, in the words
    of :func:`taec.inputs.read_parquet_input` (which would read it into pandas)."""
    if not path.is_file():
        raise InputError(f"{path}: no such file (build it: {rebuild})")
    try:
        return raw_from_parquet(path, with_course=False)
    except Exception as e:  # pyarrow raises several types (ArrowInvalid, OSError, ...)
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InputError(f"{path}: unreadable ({first}); rebuild it: {rebuild}") from e


def main(argv: list[str] | None = None) -> int:
    """Run the stage for one horizon; returns the exit code (2 for invalid params)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--horizon", type=int, required=True, help="skill horizon T [steps]")
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    if args.horizon not in params.library.horizons:
        print(
            f"error: --horizon {args.horizon} is not in library.horizons {params.library.horizons}",
            file=sys.stderr,
        )
        return 2
    layout = DataLayout(args.data)
    out = layout.library(args.horizon)
    horizon = args.horizon
    v_max = params.vehicle.speed_max_mps

    try:
        raw = read_raw_input(layout.raw_trajectories, "dvc repro generate")
    except InputError as e:
        return exit_on_input_error(e)
    bar = tqdm(total=6, desc=f"library T={horizon}", unit="step")
    bar.update()
    occupancy, kept, metrics = build_library(raw, horizon, params.library.bins)
    bar.update()
    div_rows, div_sets = diversity.diversity_rows(params.vehicle, params.diversity, kept)
    metrics["diversity"] = diversity.diversity_metrics(params.diversity, div_rows)
    bar.update()
    with staged_dir(out) as tmp:
        write_parquet(skills_to_frame(kept), tmp / "skills.parquet")
        write_json(metrics, tmp / "metrics.json")
        shown = subsample(kept.n, 5000)  # keeps `dvc plots show` light
        write_csv(
            pd.DataFrame(
                {"x_m": kept.x[shown, -1], "y_m": kept.y[shown, -1], "v_mps": kept.v[shown, -1]}
            ),
            tmp / "endpoints.csv",
        )
        bar.update()
        figures.plot_path_fan(
            (raw.x, raw.y, raw.v[:, 0]),
            (kept.x, kept.y, kept.v[:, 0]),
            v_max,
            horizon,
            tmp / "fig3a_paths.png",
        )
        figures.plot_speed_fan(
            (raw.t, raw.v),
            (np.arange(horizon + 1) * kept.dt_s, kept.v),
            v_max,
            horizon,
            tmp / "fig3b_speed.png",
        )
        bar.update()
        figures.plot_endpoint_occupancy(
            occupancy,
            np.stack([kept.x[:, -1], kept.y[:, -1]], axis=1),
            horizon,
            tmp / "fig3c_occupancy.png",
        )
        figures.plot_diversity(div_rows, div_sets, horizon, tmp / "fig_diversity.png")
        bar.update()
    bar.close()
    print(
        f"library T={horizon}: {metrics['sliced']} windows -> {metrics['kept']} skills "
        f"({metrics['occupancy']['keys']} keys); covers "
        + ", ".join(f"{r['library_covers_reference']:.1%}" for r in div_rows)
        + f" of the reference at v0 = {params.diversity.v0_mps} m/s -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
