"""The detector contract (``fdi_gym.detectors.Detector``) and the batch base
(``fdi_gym.detectors.BatchDetector``): every reference row's detector fulfils the contract, and
the base resets exactly the rows whose episode starts and refuses bad inputs with the shared
errors."""

from __future__ import annotations

import importlib
import inspect
import textwrap

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.seeding import np_random

import fdi_gym
from fdi_gym.benchmark.privileged import episode_parameters
from fdi_gym.detectors import BatchDetector, Detector
from fdi_gym.simulation import BatchSimulation
from leaderboard.references import REFERENCES

PREDICT_PARAMETERS = [
    ("observation", inspect.Parameter.empty),
    ("state", None),
    ("episode_start", None),
    ("deterministic", True),
]


def _reference_detectors() -> list[tuple[str, str]]:
    return [(r.name, env_id) for r in REFERENCES for env_id in (r.envs or fdi_gym.SPECS)]


def _build(name: str, env_id: str):
    ref = next(r for r in REFERENCES if r.name == name)
    module, factory = ref.spec.split(":")
    env = gym.make(env_id).unwrapped
    arguments = dict(
        env_id=env_id, observation_space=env.observation_space, action_space=env.action_space
    )
    if ref.privileged:
        sim = BatchSimulation(env.plant_spec, 2, env.plant, env.catalogue)
        arguments["plant_parameters"] = episode_parameters(env.plant, sim.parameters)
    return getattr(importlib.import_module(module), factory)(**arguments), env


@pytest.mark.parametrize("name, env_id", _reference_detectors())
def test_every_reference_detector_fulfils_the_protocol(name: str, env_id: str) -> None:
    detector, env = _build(name, env_id)
    assert isinstance(detector, Detector)
    # runtime_checkable looks for a predict only; the signature is SB3's, names and defaults.
    parameters = inspect.signature(detector.predict).parameters
    assert [(p.name, p.default) for p in parameters.values()] == PREDICT_PARAMETERS
    # And it answers the evaluator's call as the evaluator checks it (leaderboard/child.py).
    observation = np.stack([env.observation_space.sample()] * 2).astype(np.float32)
    actions, _ = detector.predict(
        observation, state=None, episode_start=np.ones(2, bool), deterministic=True
    )
    assert isinstance(actions, np.ndarray) and actions.dtype.kind in "iu"
    assert actions.shape == (2,) and ((actions >= 0) & (actions < env.action_space.n)).all()


def test_the_numpy_references_all_use_the_batch_base() -> None:
    # The SB3 wrapper is left to its own module (its history handling is being changed).
    for name, env_id in _reference_detectors():
        if not name.startswith("sb3-"):
            assert isinstance(_build(name, env_id)[0], BatchDetector), (name, env_id)


class Recorder(BatchDetector):
    """A toy: per row, the steps since its episode started; it records the base's calls."""

    n_signals = 3

    def __init__(self) -> None:
        self.calls: list[tuple[str, list[int]]] = []

    def start_batch(self, n_rows: int) -> None:
        self.calls.append(("start_batch", [n_rows]))
        self.steps = np.full(n_rows, -99, dtype=np.int64)  # garbage until reset

    def reset_rows(self, rows: np.ndarray) -> None:
        self.calls.append(("reset_rows", rows.tolist()))
        self.steps[rows] = 0

    def update(self, samples: np.ndarray) -> np.ndarray:
        self.calls.append(("update", [len(samples)]))
        self.last_samples = samples
        self.steps += 1
        return self.steps


def test_the_base_resets_exactly_the_starting_rows() -> None:
    detector = Recorder()
    obs = np.zeros((4, 3), dtype=np.float32)
    actions, _ = detector.predict(obs, episode_start=np.array([True] * 4))
    assert detector.calls == [("start_batch", [4]), ("reset_rows", [0, 1, 2, 3]), ("update", [4])]
    np.testing.assert_array_equal(actions, [1, 1, 1, 1])
    detector.calls.clear()
    actions, _ = detector.predict(obs, episode_start=np.zeros(4, bool))
    assert detector.calls == [("update", [4])]  # no row starts: no reset at all
    np.testing.assert_array_equal(actions, [2, 2, 2, 2])
    detector.calls.clear()
    actions, _ = detector.predict(obs, episode_start=np.array([False, True, False, True]))
    assert detector.calls == [("reset_rows", [1, 3]), ("update", [4])]
    np.testing.assert_array_equal(actions, [3, 1, 3, 1])
    detector.calls.clear()
    actions, _ = detector.predict(obs, episode_start=None)  # None: no row starts
    assert detector.calls == [("update", [4])]
    np.testing.assert_array_equal(actions, [4, 2, 4, 2])


def test_a_new_batch_size_starts_every_row_whatever_episode_start_says() -> None:
    detector = Recorder()
    detector.predict(np.zeros((4, 3)), episode_start=np.ones(4, bool))
    detector.calls.clear()
    actions, _ = detector.predict(np.zeros((2, 3)), episode_start=np.zeros(2, bool))
    assert detector.calls == [("start_batch", [2]), ("reset_rows", [0, 1]), ("update", [2])]
    np.testing.assert_array_equal(actions, [1, 1])
    # The very first call too, without an episode_start.
    fresh = Recorder()
    np.testing.assert_array_equal(fresh.predict(np.zeros((2, 3)))[0], [1, 1])


def test_the_base_hands_update_the_newest_sample_and_copies_the_actions() -> None:
    detector = Recorder()
    window = np.arange(12, dtype=np.float32).reshape(2, 6)  # history 2 of 3 signals
    actions, state = detector.predict(window, state="kept", episode_start=np.ones(2, bool))
    np.testing.assert_array_equal(detector.last_samples, [[3, 4, 5], [9, 10, 11]])
    assert detector.last_samples.dtype == np.float64
    assert state == "kept"  # the state lives in the detector: the caller's is handed back
    assert actions.dtype == np.int64 and actions is not detector.steps
    detector.predict(window)
    np.testing.assert_array_equal(actions, [1, 1])  # not moved on with the held array
    single, _ = detector.predict(np.zeros(3), episode_start=np.array([True]))
    assert np.shape(single) == () and single == 1  # one 1-D observation: one scalar action


def test_wrong_shapes_get_the_shared_errors() -> None:
    detector = Recorder()
    with pytest.raises(
        ValueError,
        match=r"observation must be \(n_envs, 3 \* history\) or "
        r"\(3 \* history,\), got shape \(2, 7\)",
    ):
        detector.predict(np.zeros((2, 7)))
    with pytest.raises(ValueError, match=r"observation must be .* got shape \(2, 3, 1\)"):
        detector.predict(np.zeros((2, 3, 1)))
    with pytest.raises(ValueError, match=r"episode_start must have shape \(2,\), got \(3,\)"):
        detector.predict(np.zeros((2, 3)), episode_start=np.ones(3, bool))
    assert detector.calls == []  # refused before any state was touched

    class Floats(Recorder):
        def update(self, samples: np.ndarray) -> np.ndarray:
            return np.zeros(len(samples))

    class Short(Recorder):
        def update(self, samples: np.ndarray) -> np.ndarray:
            return np.zeros(len(samples) - 1, dtype=np.int64)

    with pytest.raises(TypeError, match=r"Floats\.update must return integer actions"):
        Floats().predict(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"Short\.update must return actions of shape \(2,\)"):
        Short().predict(np.zeros((2, 3)))


def test_n_signals_none_takes_the_rows_whole() -> None:
    class Whole(Recorder):
        n_signals = None

    detector = Whole()
    detector.predict(np.ones((2, 7)))
    assert detector.last_samples.shape == (2, 7)
    with pytest.raises(ValueError, match=r"observation must be \(n_envs, obs_dim\)"):
        detector.predict(np.ones((2, 0)))


class Carried(Recorder):
    """The toy with its state in ``state`` (SB3's recurrent style)."""

    def resumes(self, state, n_rows: int) -> bool:
        if state is None:
            return False
        self.steps = np.array(state)
        return True

    def update(self, samples: np.ndarray) -> np.ndarray:
        self.steps = self.steps + 1  # a new array: the returned state stays as it was
        return self.steps

    def next_state(self, state):
        return self.steps


def test_a_detector_can_carry_its_state_in_state() -> None:
    detector = Carried()
    _, state = detector.predict(np.zeros((2, 3)))
    actions, after = detector.predict(
        np.zeros((2, 3)), state, episode_start=np.array([False, True])
    )
    np.testing.assert_array_equal(actions, [2, 1])
    np.testing.assert_array_equal(state, [1, 1])  # the input state is not modified
    # The same state again gives the same step (the state, not the object, is the memory).
    again, _ = detector.predict(np.zeros((2, 3)), state, episode_start=np.array([False, True]))
    np.testing.assert_array_equal(again, actions)
    np.testing.assert_array_equal(after, [2, 1])


def test_a_reference_row_restarted_alone_decides_as_a_fresh_detector() -> None:
    # The CUSUM keeps its state in itself: row 1 restarting at a later step must decide as
    # a new detector on that episode, while row 0 runs on undisturbed.
    from baselines.reference.cusum import cusum

    env = gym.make("TwoTanks-Fault-v1").unwrapped
    steps, switch = 1200, 500
    sim = BatchSimulation(env.plant_spec, 2, env.plant, env.catalogue)
    scenarios = [
        env.catalogue.scenario("P1_stuck_at_1_t300"),
        env.catalogue.scenario("P1_stuck_at_0_t300"),
    ]
    sim.reset_rows(np.arange(2), [np_random(s)[0] for s in (3, 4)], scenarios)
    episodes = np.stack([sim.tick().astype(np.float32) for _ in range(steps)])  # (T, 2, 8)

    def make():
        return cusum(
            env_id="TwoTanks-Fault-v1",
            observation_space=env.observation_space,
            action_space=env.action_space,
        )

    alone = [
        np.array(
            [
                d.predict(episodes[k, [r]], episode_start=np.array([k == 0]))[0][0]
                for k in range(steps)
            ]
        )
        for r, d in ((0, make()), (1, make()))
    ]
    both, detector = [], make()
    for k in range(steps):
        row1 = episodes[k, 0] if k < switch else episodes[k - switch, 1]
        actions, _ = detector.predict(
            np.stack([episodes[k, 0], row1]), episode_start=np.array([k == 0, k in (0, switch)])
        )
        both.append(actions)
    both = np.array(both)
    np.testing.assert_array_equal(both[:, 0], alone[0])
    np.testing.assert_array_equal(both[switch:, 1], alone[1][: steps - switch])
    assert (alone[0] != 0).any() and (alone[1][: steps - switch] != 0).any()  # alarms compared


def test_the_protocols_example_detector_runs_as_documented() -> None:
    # The example in Detector's docstring is the one a new detector starts from: run it.
    doc = Detector.__doc__ or ""
    code = doc.split("```python\n")[2].split("```")[0]
    namespace: dict = {}
    exec(compile(textwrap.dedent(code), "example", "exec"), namespace)
    env = gym.make("TwoTanks-Fault-v1").unwrapped
    detector = namespace["factory"](
        env_id="TwoTanks-Fault-v1",
        observation_space=env.observation_space,
        action_space=env.action_space,
    )
    assert isinstance(detector, Detector) and isinstance(detector, BatchDetector)
    calm, negative = np.full((3, 8), 0.5, np.float32), np.full((3, 8), 0.5, np.float32)
    negative[1, 0] = -0.01
    steps = [
        (calm, [True] * 3, [0, 0, 0]),
        (negative, [False] * 3, [0, 1, 0]),
        (calm, [False] * 3, [0, 1, 0]),  # held
        (calm, [False, True, False], [0, 0, 0]),
    ]  # forgotten at its episode's start
    for observation, start, expected in steps:
        actions, _ = detector.predict(observation, episode_start=np.array(start))
        np.testing.assert_array_equal(actions, expected)
