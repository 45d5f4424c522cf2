"""Official splits: which episodes a detector is scored on, in which order, and their seeds.

Nothing about a split that a detector could read is structure: only the physics.

* **Seeds.** Episode ``i`` of a split has a seed ``s_i`` (63 bits): first 8 bytes of
  HMAC-SHA-256(key, ``"fdi-gym/<split>/<env_id>/<i>"``). The dev key is public (empty: plain
  SHA-256); the test key is the secret from ``FDI_LEADERBOARD_SECRET`` or the file named by
  ``FDI_LEADERBOARD_SECRET_FILE`` (which must lie outside the repository). Without a secret
  the test split refuses to run unless ``public_test`` is set; the key is then the public
  string ``"public"`` and the plan is marked public. The published ``commitment`` is
  SHA-256 of the JSON ``{"env_id", "split", "seeds"}``: whoever holds the secret can later
  prove which seeds were used.
* **Classes.** Stratified: every class (fault-free included) has ``N // (n + 1)`` episodes,
  and ``N mod (n + 1)`` classes chosen by the key one more. Which episode gets which class is
  a keyed permutation (episodes sorted by HMAC(key, ``".../class/<i>"``)), not ``i mod
  (n + 1)``. The onset and magnitude of a faulty episode come from ``default_rng([s_i, 1])``
  (onset uniform in the catalogue's ``onset_range``, magnitude uniform in the class's range);
  noise and disturbances from ``gymnasium.utils.seeding.np_random(s_i)``, exactly as
  ``env.reset(seed=s_i, options={"scenario": scenario})``, so every dev episode replays in the
  plain env.
* **Rows.** :attr:`SplitPlan.row_order` is the order in which the evaluator puts episodes into
  batch rows: another keyed permutation (HMAC(key, ``".../row/<i>"``)). Results are mapped back
  to episode indices, so records and scores do not depend on it.
* **Shapes.** Every official split has a multiple of :data:`CHUNK_EPISODES` episodes and runs
  in batches of exactly that many, for every env and split: a detector cannot tell dev from
  test, or one chunk from another, by its batch.

Dev plans are public (for self-checking: a detector that recomputes the dev plan is an oracle
on dev), so only secret-key test runs are ranked.

Named suites replace the drawn scenarios by fixed ones (noise still from the split's seeds):
``named`` runs every named scenario of the catalogue once; ``paper`` runs the paper's table
cells, whose names the caller passes (``paper_scenarios``).
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fdi_gym.faults.catalogue import FaultCatalogue, Scenario, seeded_scenario
from fdi_gym.specs import PAPER_SPECS, SPECS

SPLITS = ("dev", "test")
#: Episodes per batch (and per detector process) of every official split.
CHUNK_EPISODES = 128
#: Official episodes of each split by default, multiples of :data:`CHUNK_EPISODES`; an env's
#: spec sets its own test size (``PlantSpec.test_episodes``, see :func:`official_episodes`
#: and leaderboard/README.md, "Splits", for how it is chosen).
OFFICIAL_EPISODES = {"dev": 128, "test": 512}
SECRET_ENV = "FDI_LEADERBOARD_SECRET"
SECRET_FILE_ENV = "FDI_LEADERBOARD_SECRET_FILE"
PUBLIC_SECRET = b"public"
#: The public dev key (plain SHA-256 of the messages).
DEV_KEY = b""
REPO_ROOT = Path(__file__).resolve().parents[2]
SUITES = ("drawn", "named", "paper")


class SplitError(ValueError):
    """A split that cannot be run as asked (unknown name, no secret, ...)."""


class NoSecretError(SplitError):
    """The test split was asked for without a secret and without ``public_test``: what every
    user but the operator meets (``submit`` skips the split by design, its own exit code)."""


@dataclass(frozen=True)
class Episode:
    """One episode of a split: its index, seed and scenario."""

    index: int
    seed: int
    scenario: Scenario


@dataclass(frozen=True)
class SplitPlan:
    """The episodes of one run and what may be published about them.

    Attributes:
        split: ``"dev"`` or ``"test"``.
        suite: ``"drawn"`` (official), or a named suite.
        episodes: the episodes, in index order (``episodes[i].index == i``).
        row_order: episode indices in batch-row order (a keyed permutation).
        commitment: SHA-256 of the JSON seed list.
        public: True for dev, and for a test split run without a secret.
        official: the split's official episode count and drawn scenarios.
    """

    split: str
    suite: str
    episodes: tuple[Episode, ...]
    row_order: tuple[int, ...]
    commitment: str
    public: bool
    official: bool

    @property
    def seeds(self) -> list[int]:
        return [e.seed for e in self.episodes]


def _digest(key: bytes, message: str) -> bytes:
    if key:
        return hmac.new(key, message.encode(), hashlib.sha256).digest()
    return hashlib.sha256(message.encode()).digest()


def _seed(key: bytes, message: str) -> int:
    return int.from_bytes(_digest(key, message)[:8], "little") >> 1


def keyed_order(key: bytes, prefix: str, count: int) -> list[int]:
    """``range(count)`` sorted by HMAC(key, ``"<prefix>/<i>"``): a permutation nobody without
    the key can predict, the same on every platform and library version."""
    return sorted(range(count), key=lambda i: _digest(key, f"{prefix}/{i}"))


def read_secret(public_test: bool) -> tuple[bytes, bool]:
    """``(secret, public)`` for the test split; raises if there is none and not public_test."""
    value = os.environ.get(SECRET_ENV)
    if value:
        return value.encode(), False
    path = os.environ.get(SECRET_FILE_ENV)
    if path:
        resolved = Path(path).resolve()
        if resolved.is_relative_to(REPO_ROOT):
            raise SplitError(
                f"{SECRET_FILE_ENV}={path} lies inside the repository "
                f"{REPO_ROOT}; keep the test secret outside it"
            )
        secret = resolved.read_bytes().strip()
        if not secret:
            raise SplitError(f"the secret file {path} is empty")
        return secret, False
    if public_test:
        return PUBLIC_SECRET, True
    raise NoSecretError(
        f"the test split needs a secret: set {SECRET_ENV} or {SECRET_FILE_ENV} (a file outside "
        "the repository), or pass --public-test to run it with public seeds (rows are then "
        "marked public)"
    )


def secret_paths() -> list[str]:
    """Files the detector process must not see (the secret file, if configured)."""
    path = os.environ.get(SECRET_FILE_ENV)
    return [str(Path(path).resolve())] if path else []


def commitment(env_id: str, split: str, seeds: list[int]) -> str:
    body = json.dumps({"env_id": env_id, "split": split, "seeds": seeds}, sort_keys=True)
    return hashlib.sha256(body.encode()).hexdigest()


def draw_scenario(catalogue: FaultCatalogue, seed: int, fault_class: int) -> Scenario:
    """The scenario of an episode of class ``fault_class`` with seed ``seed``
    (:func:`fdi_gym.faults.catalogue.seeded_scenario`, the one statement of the rule)."""
    return seeded_scenario(catalogue, seed, fault_class)


def class_schedule(key: bytes, prefix: str, n_classes: int, count: int) -> list[int]:
    """The class of each of ``count`` episodes: stratified over ``0..n_classes`` (counts differ
    by at most one; the classes with one more are chosen by the key) and assigned to episodes
    by a keyed permutation."""
    n_total = n_classes + 1
    base, extra = divmod(count, n_total)
    with_extra = set(keyed_order(key, f"{prefix}/extra", n_total)[:extra])
    pool = [c for c in range(n_total) for _ in range(base + (c in with_extra))]
    schedule = [0] * count
    for slot, episode in enumerate(keyed_order(key, f"{prefix}/class", count)):
        schedule[episode] = pool[slot]
    return schedule


def suite_scenarios(
    env_id: str, catalogue: FaultCatalogue, suite: str, paper_scenarios: Sequence[str] | None = None
) -> list[Scenario]:
    """The scenarios of a named suite (see the module docstring)."""
    if suite == "named":
        return [catalogue.scenarios[name] for name in sorted(catalogue.scenarios)]
    if suite == "paper":
        if paper_scenarios is None:
            raise SplitError(
                f"{env_id} has no paper suite (no paper scenarios are known for "
                "it); use suite 'named' or 'drawn'"
            )
        return [catalogue.scenario(name) for name in paper_scenarios]
    raise SplitError(f"unknown suite {suite!r}; allowed: {', '.join(SUITES)}")


def official_episodes(env_id: str, split: str) -> int:
    """The official episode count of ``split`` for ``env_id``: 128 on dev; on test the env's
    ``PlantSpec.test_episodes`` (:data:`OFFICIAL_EPISODES` for an id the suite does not
    know)."""
    if split == "test":
        spec = SPECS.get(env_id) or PAPER_SPECS.get(env_id)
        if spec is not None:
            return spec.test_episodes
    return OFFICIAL_EPISODES[split]


def plan_split(
    env_id: str,
    catalogue: FaultCatalogue,
    split: str,
    *,
    suite: str = "drawn",
    n_episodes: int | None = None,
    public_test: bool = False,
    paper_scenarios: Sequence[str] | None = None,
) -> SplitPlan:
    """The episodes of ``split`` of ``env_id`` (see the module docstring).

    Args:
        env_id: names the messages the seeds and permutations are derived from.
        catalogue: the env's fault catalogue (classes, onset range, named scenarios); a
            shortened, unofficial run passes one with a clipped ``onset_range``.
        split: ``"dev"`` or ``"test"``.
        suite: ``"drawn"`` (official), ``"named"`` or ``"paper"``.
        n_episodes: episodes to plan (``None``: the official count of a drawn split, one per
            scenario of a named suite).
        public_test: allow the test split without a secret (the plan is then public).
        paper_scenarios: the paper's scenario names for the ``paper`` suite (``None``: the
            env has none).
    """
    if split not in SPLITS:
        raise SplitError(f"unknown split {split!r}; allowed: {SPLITS}")
    if suite not in SUITES:
        raise SplitError(f"unknown suite {suite!r}; allowed: {', '.join(SUITES)}")
    if split == "test":
        key, public = read_secret(public_test)
    else:
        key, public = DEV_KEY, True
    if suite == "drawn":
        official_count = official_episodes(env_id, split)
        fixed = None
    else:
        fixed = suite_scenarios(env_id, catalogue, suite, paper_scenarios)
        official_count = len(fixed)
    count = official_count if n_episodes is None else n_episodes
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise SplitError(f"n_episodes must be an int >= 1, got {n_episodes!r}")
    count = int(count)
    prefix = f"fdi-gym/{split}/{env_id}"
    seeds = [_seed(key, f"{prefix}/{index}") for index in range(count)]
    if fixed is None:
        classes = class_schedule(key, prefix, catalogue.n_classes, count)
        scenarios = [
            draw_scenario(catalogue, seed, c) for seed, c in zip(seeds, classes, strict=True)
        ]
    else:
        scenarios = [fixed[index % len(fixed)] for index in range(count)]
    episodes = tuple(
        Episode(i, s, scenario)
        for i, (s, scenario) in enumerate(zip(seeds, scenarios, strict=True))
    )
    return SplitPlan(
        split,
        suite,
        episodes,
        tuple(keyed_order(key, f"{prefix}/row", count)),
        commitment(env_id, split, seeds),
        public,
        official=suite == "drawn" and count == official_count,
    )
