"""How the envs are found: ``import fdi_gym`` registers them, and without the import
Gymnasium's module prefix (``"fdi_gym:ENV_ID"``) imports the package first (issue 20, point 2).
The pinned Gymnasium (1.x) reads no plugin entry points, so there is none to declare."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import gymnasium
import pytest

CHILD = textwrap.dedent("""
    import sys
    import gymnasium as gym

    assert "fdi_gym" not in sys.modules
    try:
        gym.make("TwoTanks-Fault-v1")
    except gym.error.NameNotFound:
        print("bare id: NameNotFound")
    for env_id in ("fdi_gym:TwoTanks-Fault-v1", "fdi_gym:DCMotor-Fault-v1",
                   "fdi_gym:ThreeTanks-Fault-v0", "fdi_gym:TwoTanks-Fault-v0"):
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(0)
        print("made", env.spec.id)
    # Once imported, the bare ids work too.
    gym.make("TwoTanks-Fault-Paper-v1")
    print("bare id after the prefix: ok")
""")


def test_the_module_prefix_makes_the_envs_without_import_fdi_gym():
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert out.stdout.splitlines() == [
        "bare id: NameNotFound",
        "made TwoTanks-Fault-v1",
        "made DCMotor-Fault-v1",
        "made ThreeTanks-Fault-v0",
        "made TwoTanks-Fault-v0",
        "bare id after the prefix: ok",
    ]


def test_the_pinned_gymnasium_has_no_plugin_entry_points():
    # Gymnasium 0.26-0.29 loaded the "gymnasium.envs" entry-point group (load_plugin_envs);
    # 1.x removed it. If a future pin brings it back, declare fdi-gym's registration there
    # (pyproject.toml [project.entry-points."gymnasium.envs"]) and extend the test above.
    from gymnasium.envs import registration

    assert int(gymnasium.__version__.split(".")[0]) >= 1
    assert not hasattr(registration, "load_plugin_envs")


def test_an_earlier_id_must_be_an_earlier_version_of_the_same_name():
    import fdi_gym

    spec = fdi_gym.SPECS["TwoTanks-Fault-v1"]
    for bad in ("DCMotor-Fault-v0", "TwoTanks-Fault-v1", "TwoTanks-Fault-v2", "TwoTanks-v0"):
        with pytest.raises(
            ValueError,
            match=r"earlier_ids must be earlier versions of the same "
            r"name \('TwoTanks-Fault-v0' \.\. v0\)",
        ):
            dataclasses.replace(spec, earlier_ids={bad: ""})
    three_tanks = fdi_gym.SPECS["ThreeTanks-Fault-v0"]  # no paper variant to alias
    with pytest.raises(ValueError, match="of a plant with a paper-faithful variant"):
        dataclasses.replace(
            three_tanks, env_id="ThreeTanks-Fault-v1", earlier_ids={"ThreeTanks-Fault-v0": ""}
        )
