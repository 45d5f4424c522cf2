"""Command line: ``python -m fdi_gym.datasets {list, make, export-minari}``; see
:mod:`fdi_gym.datasets` and :mod:`fdi_gym.datasets.minari_export`."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import gymnasium as gym

from fdi_gym.datasets.generate import generate, save
from fdi_gym.datasets.recipes import RECIPES
from fdi_gym.datasets.shards import BACKENDS, RAY_SHARD_EPISODES


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m fdi_gym.datasets",
        description="Generate the fdi-gym training datasets (seeded, byte-reproducible).",
    )
    commands = parser.add_subparsers(dest="command", required=True)
    commands.add_parser("list", help="list the datasets")
    make = commands.add_parser("make", help="generate one dataset (.npz + .json sidecar)")
    make.add_argument("name", choices=sorted(RECIPES), help="dataset name")
    make.add_argument("--seed", type=int, default=0, help="base seed, int >= 0 (default 0)")
    make.add_argument("--out", default="datasets", help="output directory (default: datasets)")
    make.add_argument(
        "--episodes-per-scenario",
        type=int,
        default=None,
        help="episodes of each scenario (the *_faults datasets; default: the recipe's)",
    )
    make.add_argument(
        "--n-steps", type=int, default=None, help="episode length (default: the recipe's)"
    )
    make.add_argument(
        "--n-substeps",
        type=int,
        default=None,
        help="integrator sub-steps per sample (default: the env's own; 1 is faster and "
        "coarser, see fdi_gym.datasets.generate)",
    )
    make.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    make.add_argument(
        "--backend",
        choices=BACKENDS,
        default="local",
        help="where the shards are simulated: this process, or Ray tasks "
        "(--ray-address); the bytes do not depend on it",
    )
    make.add_argument(
        "--shard-episodes",
        type=int,
        default=None,
        help=f"episodes per shard (default: one shard locally, {RAY_SHARD_EPISODES} per Ray task)",
    )
    make.add_argument(
        "--ray-address",
        default=None,
        help="Ray cluster for --backend ray (default: $RAY_ADDRESS, else a local instance)",
    )
    export = commands.add_parser(
        "export-minari",
        help="write one dataset as a Minari data set (the [minari] extra): the env's "
        "observations, the right decision at each step as the action, the env's reward "
        "and its ground-truth infos",
    )
    export.add_argument("name", choices=sorted(RECIPES), help="dataset name")
    export.add_argument("--seed", type=int, default=0, help="base seed, int >= 0 (default 0)")
    export.add_argument(
        "--out",
        default=None,
        help="Minari's datasets root (default: $MINARI_DATASETS_PATH or "
        "~/.minari/datasets); load with MINARI_DATASETS_PATH=OUT",
    )
    export.add_argument(
        "--dataset-id", default=None, help="Minari id (default: fdi-gym/<name>-v<recipe version>)"
    )
    export.add_argument(
        "--episodes-per-scenario",
        type=int,
        default=None,
        help="episodes of each scenario (the *_faults datasets)",
    )
    export.add_argument(
        "--n-steps",
        type=int,
        default=None,
        help="episode length (default: the recipe's; at most the env's)",
    )
    export.add_argument("--no-progress", action="store_true", help="hide the progress bar")
    return parser


def export(args: argparse.Namespace) -> int:
    from fdi_gym.datasets.minari_export import export_minari

    try:
        dataset = export_minari(
            args.name,
            args.seed,
            dataset_id=args.dataset_id,
            episodes_per_scenario=args.episodes_per_scenario,
            n_steps=args.n_steps,
            datasets_path=args.out,
            progress=not args.no_progress,
        )
    except (ValueError, gym.error.DependencyNotInstalled) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    dataset_id = dataset.spec.dataset_id
    where = f"MINARI_DATASETS_PATH={args.out} " if args.out else ""
    print(
        f"wrote Minari data set {dataset_id} ({dataset.total_episodes} episodes, "
        f"{dataset.total_steps} steps) in {dataset.storage.data_path}"
    )
    print(f"load it: {where}python -c \"import minari; minari.load_dataset('{dataset_id}')\"")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "export-minari":
        return export(args)
    if args.command == "list":
        for name, spec in RECIPES.items():
            print(f"{name} (v{spec.version}, {spec.plant}): {spec.description}")
        return 0
    try:
        dataset = generate(
            args.name,
            args.seed,
            episodes_per_scenario=args.episodes_per_scenario,
            n_steps=args.n_steps,
            progress=not args.no_progress,
            backend=args.backend,
            shard_episodes=args.shard_episodes,
            ray_address=args.ray_address,
            n_substeps=args.n_substeps,
        )
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    npz_path, json_path = save(dataset, args.out)
    shape = dataset.arrays["observations"].shape
    print(f"wrote {npz_path} ({shape[0]} episodes x {shape[1]} steps x {shape[2]} signals)")
    print(f"wrote {json_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
