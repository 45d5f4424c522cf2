"""Export a dataset recipe as a `Minari <https://minari.farama.org>`_ data set (the ``minari``
extra; Minari 0.5 needs Python >= 3.11). The native ``.npz`` format stays the default.

    python -m fdi_gym.datasets export-minari two_tanks_faults [--seed S] [--out DIR]

then ``minari.load_dataset("fdi-gym/two_tanks_faults-v1")`` (with ``MINARI_DATASETS_PATH=DIR``
if ``--out`` was given).

What an episode holds. The recipe's episodes (:class:`~fdi_gym.datasets.generate.EpisodePlan`:
the same scenarios, seeds and reset options as the ``.npz``), each *run in the env*
(``gym.make(env_id)``) for the recipe's ``n_steps`` steps, acting at every step with the
decision that is right at that step -- the true class ``info["active_fault_class"]`` of the
observation being decided (0 before the onset, the fault's class from it on). So:

* ``observations`` ``(n_steps + 1, obs_dim)`` float32: the env's observations (``history=1``);
  the first ``n_steps`` equal the ``.npz``'s ``observations`` cast to float32 (tested);
* ``actions`` ``(n_steps,)`` int64: the right decisions;
* ``rewards`` ``(n_steps,)`` float64: what the env's ``step`` returned for them (whatever the
  env's reward is, not a formula of this module);
* ``terminations`` all False (no terminal state); ``truncations`` True at the last step (the
  env's ``TimeLimit`` when ``n_steps`` is the env's episode length, the recipe's end otherwise);
* ``infos``: the env's ground truth at each observation (``scenario``, ``fault_class``,
  ``fault_name``, ``onset_step``, ``magnitude``, ``step``, ``active_fault_class``);
* per episode its ``seed`` and ``options`` (``{"scenario": ..., **reset options}``): the
  episode replays with ``env.reset(seed=seed, options=options)``.

The data set's metadata carries ``fdi_gym``: the recipe, its version and source, the base
seed, the generating command, the signals with units and the class names.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import fdi_gym
from fdi_gym.datasets.generate import EpisodePlan, plan

#: Where the data sets go: Minari's namespace for fdi-gym.
NAMESPACE = "fdi-gym"
#: Minari's storage backend used (its default; h5py is in the ``minari`` extra).
DATA_FORMAT = "hdf5"


def default_dataset_id(name: str, version: int) -> str:
    """``fdi-gym/<recipe>-v<recipe version>``."""
    return f"{NAMESPACE}/{name}-v{version}"


def _minari() -> Any:
    try:
        import minari
    except ImportError as exc:
        raise gym.error.DependencyNotInstalled(
            'the Minari export needs Minari: pip install "fdi-gym[minari]" (Python >= 3.11)'
        ) from exc
    return minari


@contextlib.contextmanager
def _datasets_path(path: str | Path | None) -> Iterator[None]:
    """Minari's root directory for the block: ``MINARI_DATASETS_PATH`` is its only setting."""
    if path is None:
        yield
        return
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(Path(path).resolve())
    try:
        yield
    finally:
        if old is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def run_episode(env: gym.Env, episodes: EpisodePlan, episode: int) -> dict[str, Any]:
    """Episode ``episode`` of the plan in ``env``, acting with the right decision at every step:
    the arrays of a Minari episode (see the module docstring)."""
    steps = episodes.n_steps
    options = episodes.reset_options(episode)
    observation, info = env.reset(seed=int(episodes.seeds[episode]), options=options)
    observations = np.empty((steps + 1, *observation.shape), dtype=observation.dtype)
    observations[0] = observation
    actions = np.empty(steps, dtype=np.int64)
    rewards = np.empty(steps, dtype=np.float64)
    terminations = np.zeros(steps, dtype=bool)
    truncations = np.zeros(steps, dtype=bool)
    infos: dict[str, list[Any]] = {key: [value] for key, value in info.items()}
    for step in range(steps):
        actions[step] = info["active_fault_class"]
        observation, reward, terminated, truncated, info = env.step(int(actions[step]))
        observations[step + 1] = observation
        rewards[step], terminations[step], truncations[step] = reward, terminated, truncated
        for key, value in info.items():
            infos[key].append(value)
    truncations[-1] = True  # the episode ends here: the env's TimeLimit or the recipe's length
    return {
        "seed": int(episodes.seeds[episode]),
        "options": options,
        "observations": observations,
        "actions": actions,
        "rewards": rewards,
        "terminations": terminations,
        "truncations": truncations,
        # Strings as Python str (what HDF5 stores as UTF-8), the rest as arrays.
        "infos": {
            key: values if isinstance(values[0], str) else np.asarray(values)
            for key, values in infos.items()
        },
    }


def export_minari(
    name: str,
    seed: int = 0,
    *,
    dataset_id: str | None = None,
    episodes_per_scenario: int | None = None,
    n_steps: int | None = None,
    datasets_path: str | Path | None = None,
    progress: bool = True,
) -> Any:
    """Write dataset ``name`` as the Minari data set ``dataset_id`` (default
    :func:`default_dataset_id`) under Minari's root (``datasets_path`` or Minari's own:
    ``$MINARI_DATASETS_PATH`` or ``~/.minari/datasets``); returns the ``MinariDataset``.

    Arguments as :func:`fdi_gym.datasets.generate`'s; ``n_steps`` may not exceed the env's
    episode length (Minari episodes are env episodes). An existing data set of that id is
    refused (Minari never overwrites one)."""
    minari = _minari()
    from minari.data_collector import EpisodeBuffer

    episodes = plan(name, seed, episodes_per_scenario=episodes_per_scenario, n_steps=n_steps)
    recipe = episodes.recipe
    # The recipe's plant mode (the papers' data sets: the paper-faithful variant).
    env_id = episodes.plant_spec.registration_id(recipe.variation)
    limit = episodes.plant_spec.episode_steps
    if episodes.n_steps > limit:
        raise ValueError(
            f"n_steps={episodes.n_steps} is longer than an episode of {env_id} "
            f"({limit} steps): a Minari episode is an env episode"
        )
    dataset_id = dataset_id or default_dataset_id(recipe.name, recipe.version)
    env = gym.make(env_id)
    iterator = range(episodes.n_episodes)
    if progress:
        from tqdm import tqdm

        iterator = tqdm(iterator, desc=f"{name} -> Minari", unit="episode", leave=False)
    buffers = [EpisodeBuffer(id=e, **run_episode(env, episodes, e)) for e in iterator]
    plant = episodes.plant_spec.make_plant(**episodes.plant_spec.variation_kwargs(recipe.variation))
    command = ["python -m fdi_gym.datasets export-minari", name, f"--seed {seed}"]
    if episodes_per_scenario is not None:
        command.append(f"--episodes-per-scenario {episodes_per_scenario}")
    if n_steps is not None:
        command.append(f"--n-steps {n_steps}")
    with _datasets_path(datasets_path):
        existing = minari.storage.get_dataset_path(dataset_id)
        if existing.exists():
            raise ValueError(
                f"a Minari data set {dataset_id!r} exists already at {existing}: "
                "choose another dataset_id, or delete it first (minari delete "
                f"{dataset_id})"
            )
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message="`author_email` is set to None")
                dataset = minari.create_dataset_from_buffers(
                    dataset_id,
                    buffers,
                    env=env_id,
                    eval_env=env_id,
                    data_format=DATA_FORMAT,
                    algorithm_name="ground truth: the right decision at each step "
                    "(info['active_fault_class'])",
                    author={"fdi-gym"},
                    code_permalink="fdi_gym/datasets/minari_export.py",
                    requirements=[f"fdi-gym=={fdi_gym.__version__}"],
                    description=f"{recipe.description} ({recipe.source}). Actions are the "
                    "right decisions, rewards the env's, infos the env's ground "
                    "truth.",
                )
        except BaseException:
            shutil.rmtree(existing, ignore_errors=True)  # no half-written data set stays
            raise
        dataset.storage.update_metadata(
            {
                "fdi_gym": {
                    "recipe": recipe.name,
                    "recipe_version": recipe.version,
                    "source": recipe.source,
                    "seed": int(seed),
                    "command": " ".join(command),
                    "env_id": env_id,
                    "n_steps": episodes.n_steps,
                    "signals": [
                        {"name": signal, "unit": episodes.plant_spec.signals[signal][0]}
                        for signal in plant.observation_names
                    ],
                    "class_names": list(episodes.plant_spec.catalogue(plant).class_names),
                }
            }
        )
    return dataset
