"""``pip install .`` (a wheel, not editable) runs the references: the wheel carries every
committed non-Python file of the packages (weights, SB3 models, training logs, the committed
reports), and a reference detector runs from the installed wheel outside the checkout
(issue 20, point 5).

The wheel is built from a copy of the checkout's files (the build writes ``build/`` and an
``.egg-info`` next to the sources), without build isolation where the environment's setuptools
is new enough (no download; else pip fetches pyproject's build requirements), installed with
``--target`` into a scratch folder and put first on ``PYTHONPATH``, so the environment's
dependencies (numpy, torch, SB3) serve it and the checkout's editable install is shadowed; the
run asserts that every package came from the scratch folder. About 30-60 s (62 s with the
machine's load average at 8), most of it the build and the SB3 detector's evaluation. Skipped
without pip or git locally, a failure under CI (``CI`` set, as ``.ci/run`` does).
"""

from __future__ import annotations

import importlib.util
import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

import fdi_gym

pytestmark = [pytest.mark.slow, pytest.mark.extras]

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("fdi_gym", "baselines", "leaderboard")


def _require(module: str) -> None:
    if importlib.util.find_spec(module) is None:
        problem = f"{module} is not installed (needed to build and install the wheel)"
        if os.environ.get("CI"):
            pytest.fail(f"CI: {problem}")
        pytest.skip(problem)


def _checkout_files() -> list[str]:
    """The checkout's files as a clone would have them (tracked and new, not ignored)."""
    if shutil.which("git") is None or not (REPO / ".git").exists():
        problem = "not a git checkout (or no git): cannot tell the committed files"
        if os.environ.get("CI"):
            pytest.fail(f"CI: {problem}")
        pytest.skip(problem)
    listed = subprocess.run(
        ["git", "-C", str(REPO), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        check=True,
        capture_output=True,
    ).stdout.decode()
    return [name for name in listed.split("\0") if name and (REPO / name).is_file()]


def _isolation_args() -> list[str]:
    """``--no-build-isolation`` where this environment's setuptools can build the project
    (pyproject's ``setuptools>=77``: no download); else pip fetches the build requirements."""
    from importlib import metadata

    try:
        major = int(metadata.version("setuptools").split(".")[0])
    except (metadata.PackageNotFoundError, ValueError):
        return []
    return ["--no-build-isolation"] if major >= 77 else []


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> tuple[Path, Path]:
    """(the built wheel, the folder it is installed into)."""
    _require("pip")
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    for name in _checkout_files():
        target = source / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "wheel", "--no-deps", *_isolation_args(), "-w", str(tmp / "dist"), str(source)],
        check=True,
        cwd=tmp,
    )
    (wheel,) = (tmp / "dist").glob("fdi_gym-*.whl")
    site = tmp / "site"
    subprocess.run(
        [*pip, "install", "--no-deps", "--no-compile", "--target", str(site), str(wheel)],
        check=True,
        cwd=tmp,
    )
    return wheel, site


def test_the_wheel_has_every_committed_data_file_and_the_version(installed):
    wheel, _ = installed
    committed = {
        name
        for name in _checkout_files()
        if name.split("/", 1)[0] in PACKAGES and not name.endswith(".py")
    }
    assert len([n for n in committed if n.endswith((".safetensors", ".zip"))]) >= 9
    with zipfile.ZipFile(wheel) as archive:
        names = set(archive.namelist())
        metadata = archive.read(f"fdi_gym-{fdi_gym.__version__}.dist-info/METADATA").decode()
    assert sorted(committed - names) == []
    assert f"\nVersion: {fdi_gym.__version__}\n" in metadata
    assert f"fdi_gym-{fdi_gym.__version__}.dist-info/licenses/LICENSE" in names


RUN = textwrap.dedent("""
    import importlib, json, sys
    from pathlib import Path

    import gymnasium as gym

    import baselines, fdi_gym, leaderboard
    from leaderboard.references import REFERENCES, provenance_markdown

    site = Path(sys.argv[1])
    origins = {m.__name__: m.__file__ for m in (fdi_gym, baselines, leaderboard)}
    assert all(site in Path(f).parents for f in origins.values()), origins
    # Every reference factory loads what it needs (every weight file and model of the
    # references) from the installed package, for every env it supports.
    built = []
    for reference in REFERENCES:
        if reference.privileged:
            continue
        module, name = reference.spec.split(":")
        factory = getattr(importlib.import_module(module), name)
        for env_id in reference.envs or tuple(fdi_gym.SPECS):
            env = gym.make(env_id)
            factory(env_id=env_id, observation_space=env.observation_space,
                    action_space=env.action_space)
            built.append(f"{reference.name} {env_id}")
    provenance = provenance_markdown()  # reads the references' training logs
    print(json.dumps({"origins": origins, "built": built, "provenance": provenance}))
""")


def test_a_reference_runs_from_the_installed_wheel_outside_the_checkout(installed, tmp_path):
    _, site = installed
    # The compiled physics runs as Python (NUMBA_DISABLE_JIT: the same numbers, no cold
    # compile of the wheel's fresh cache): this test is about the files, not the speed.
    env = {**os.environ, "PYTHONPATH": str(site), "NUMBA_DISABLE_JIT": "1"}
    env.pop("PYTHONSAFEPATH", None)
    out = subprocess.run(
        [sys.executable, "-c", RUN, str(site)],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    result = json.loads(out.stdout.splitlines()[-1])
    assert {
        "sb3-dqn TwoTanks-Fault-v1",
        "sb3-ppo ThreeTanks-Fault-v0",
        "nnarx-messai2005 TwoTanks-Fault-v1",
        "dynamic-nn-patan2007 DCMotor-Fault-v1",
    } <= set(result["built"])
    assert "python -m baselines.sb3.train" in result["provenance"]

    # The documented way: the CLI evaluation of a committed SB3 model (the issue's
    # FileNotFoundError), with a store in a folder of its own.
    (tmp_path / "store").mkdir()
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "leaderboard",
            "evaluate",
            "baselines.sb3.submission:dqn",
            "--env",
            "TwoTanks-Fault-v1",
            "--episodes",
            "1",
            "--episode-steps",
            "700",
            "--store",
            str(tmp_path / "store" / "runs.sqlite"),
            "--tier",
            "process",
            "--jobs",
            "1",
            "--no-progress",
            "--json",
            str(tmp_path / "run.json"),
        ],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    assert "recorded as run 1" in out.stdout
    records = json.loads((tmp_path / "run.json").read_text())
    assert records
