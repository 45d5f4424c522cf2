"""Training datasets for the fdi-gym plants: seeded, versioned, byte-reproducible.

The papers train their models on data this package regenerates from the simulators:

| dataset | what | source |
|---------|------|--------|
| `two_tanks_identification` | fault-free, 5000 s from h1 = h2 = 0 m | messai2005 §IV |
| `two_tanks_validation` | fault-free, 5000 s from h1 = h2 = 1 m | messai2005 §IV |
| `two_tanks_faults` | every named TwoTanks scenario, 5000 s each | messai2005 T. 2-7 |
| `dc_motor_open_loop` | eq. (27): steps 0-999 learning, 1000-1999 testing | patan2007 §6.1 |
| `dc_motor_closed_loop` | fault-free PI loop at 2000 rpm, 20 x 5000 steps | patan2007 §6 |
| `dc_motor_faults` | every named DCMotor scenario, 5000 steps each | patan2007 T. 2 |
| `three_tanks_fault_free` | fault-free PI loops, 20 x 5000 s, one rig per episode | DTS200 |
| `three_tanks_faults` | every named ThreeTanks scenario, 5000 s each | ours |
| `<plant>_ranked` | every plant's: every class drawn like the splits | ours |

The two-tank sets carry the plant's level noise (sigma = 0.01 m, messai2005); the fault sets run
every named scenario of the env's catalogue, ``nominal`` first (the DC motor's f11-f24 start at
step 2000). The ``*_ranked`` sets are the ranked envs' training data (realistic plants; each
episode's onset and magnitude drawn as the official splits draw theirs, on the dataset's own
seeds; ``--episodes-per-scenario`` is then the episodes per class).

Command line (``python -m fdi_gym.datasets --help``)::

    python -m fdi_gym.datasets list
    python -m fdi_gym.datasets make dc_motor_faults --seed 0 --out data/
    python -m fdi_gym.datasets make two_tanks_faults --episodes-per-scenario 5 --out data/
    python -m fdi_gym.datasets export-minari two_tanks_faults   # a Minari data set

or from Python (``tests/test_datasets.py`` runs this block)::

    from fdi_gym.datasets import generate, load, save

    npz_path, json_path = save(generate("dc_motor_open_loop", seed=0), "data/")
    data = load(npz_path)  # a Dataset: .arrays (name -> numpy array) and .metadata (dict)
    observations = data.arrays["observations"]  # (n_episodes, n_steps, n_signals), float64
    truth = data.arrays["active_fault_class"]  # (n_episodes, n_steps), the true class
    names = [signal["name"] for signal in data.metadata["signals"]]  # the observation columns
    learning = observations[:, slice(*data.metadata["splits"]["learning"])]  # named step range

``Dataset.arrays`` holds every array of the format below by its name; ``Dataset.metadata`` is
the ``.json`` sidecar.

Format (``FORMAT_VERSION = 1``). ``<name>-v<version>.npz`` holds

* ``observations`` float64 ``(n_episodes, n_steps, n_signals)``: the env's observation
  stream with ``history=1`` (sensors as reported, actuators as commanded), in float64;
* ``active_fault_class`` int64 ``(n_episodes, n_steps)``: the true class at each step;
* ``fault_class``, ``onset_step`` (-1 if nominal), ``magnitude``, ``episode_seed``: one per
  episode;

and ``<name>-v<version>.json`` holds the metadata: recipe name and version, description and
paper source, the generating command, package versions, the base seed, the env id and the plant
class with every parameter, sample period, reset options, named step ``splits``, the signals
with units, the class names, each episode's scenario name, array shapes/dtypes and the npz's
``sha256``. The npz is written with fixed zip timestamps, so the same command gives the same
bytes (``tests/test_datasets.py``). Episode ``e`` is exactly the env episode
``env.reset(seed=episode_seed[e], options={"scenario": scenario[e], **reset_options})``
(float32 in the env). The version in the file name is the recipe's: it changes when what a
recipe generates changes.

Minari. The native format above stays the default: the papers' data sets have no agent
(identification runs are the plant's own closed loop or the eq. (27) input), it needs nothing
beyond numpy, and its files are regenerated from a command. For Farama's offline-RL tooling,
``python -m fdi_gym.datasets export-minari NAME`` (the ``minari`` extra, Python >= 3.11;
:mod:`fdi_gym.datasets.minari_export`) writes the same episodes as a Minari data set that
``minari.load_dataset("fdi-gym/NAME-v<version>")`` loads: each episode run in the env with the
right decision at every step as the action, the env's reward and its ground-truth infos
(round trip byte for byte: ``tests/test_minari_export.py``).
"""

from fdi_gym.datasets.generate import (
    FORMAT_NAME,
    FORMAT_VERSION,
    Dataset,
    EpisodePlan,
    command_line,
    generate,
    load,
    plan,
    recipe,
    save,
)
from fdi_gym.datasets.recipes import PLANTS, RECIPES, Recipe

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "PLANTS",
    "RECIPES",
    "Dataset",
    "EpisodePlan",
    "Recipe",
    "command_line",
    "generate",
    "load",
    "plan",
    "recipe",
    "save",
]
