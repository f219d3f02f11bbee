"""DVC stage ``scenario@NAME``: a scenario's reference figures -> ``data/scenarios/NAME/``.

Writes ``bev_channels.png`` (the five observation channels of one step),
``summary.json`` (route length, time limit, traffic settings, and how the reference
drivers fare over ``scenarios.reference_episodes`` seeds: the privileged careful driver,
the reachable ceiling; the same driver on a learner's information, the "sighted" one;
and the simple pure-pursuit follower; success rate, completion, return, terminations,
failed seeds; the careful and sighted drivers on the evaluation seeds too) and,
unless ``recording.enabled`` is false, ``recordings/``: the same scripted episodes
driven again and recorded (MCAP and Rerun, with ``index.parquet``), so that the timing
in ``summary.json`` stays the simulator's own.
"""

from __future__ import annotations

import sys
from pathlib import Path

from taec.envs.preview import scripted_driver_stats, scripted_episode
from taec.envs.scenarios import ScenarioEnv, make_scenario
from taec.envs.tasks import task
from taec.io import staged_dir, write_json
from taec.layout import DataLayout, stage_parser
from taec.methods.evaluate import eval_seeds
from taec.params import Params, load_params_or_exit, params_hash
from taec.recording.session import RunRecordings


def record_previews(env: ScenarioEnv, params: Params, directory: Path) -> None:
    """Drive the scripted episodes again, recorded, into ``directory``."""
    meta = {
        "scenario": env.name,
        "method": "scripted",
        "seed": -1,
        "params_hash": params_hash(params, {"vehicle", "scenarios", "reward", "bev"}),
    }
    recs = RunRecordings(directory, params.recording, meta)
    recorded = recs.wrap_preview(env)
    for seed in range(params.scenarios.preview_episodes):
        scripted_episode(recorded, env, seed, task(env.name).follower_cruise_mps)
    recs.writer.flush_index()


def main(argv: list[str] | None = None) -> int:
    """Run the stage for one scenario; returns the exit code (2 for invalid params)."""
    ap = stage_parser(__doc__)
    ap.add_argument("--name", required=True)
    args = ap.parse_args(argv)
    params = load_params_or_exit(args.params)
    if args.name not in params.scenarios.names:
        print(
            f"error: --name {args.name!r} is not in scenarios.names {params.scenarios.names}",
            file=sys.stderr,
        )
        return 2
    out = DataLayout(args.data).scenario(args.name)
    env = make_scenario(args.name, params)
    with staged_dir(out) as tmp:
        summary = scripted_driver_stats(
            env,
            params.scenarios.preview_episodes,
            tmp / "bev_channels.png",
            reference_episodes=params.scenarios.reference_episodes,
            eval_seeds=eval_seeds(params.train.eval_episodes),
        )
        write_json(summary, tmp / "summary.json")
        if params.recording.enabled:
            record_previews(env, params, tmp / "recordings")
    env.close()
    ref = summary["reference_drivers"]
    print(
        f"scenario {args.name}: careful driver success {ref['careful']['success_rate']:.0%}, "
        f"sighted {ref['sighted']['success_rate']:.0%}, "
        f"follower {ref['follower']['success_rate']:.0%} "
        f"({params.scenarios.reference_episodes} seeds; careful "
        f"{ref['careful_on_eval_seeds']['success_rate']:.0%}, sighted "
        f"{ref['sighted_on_eval_seeds']['success_rate']:.0%} on the "
        f"{params.train.eval_episodes} evaluation seeds), "
        f"{summary['env_steps_per_s']:.0f} env steps/s -> {out}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
