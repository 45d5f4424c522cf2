"""Compiled code comes from numba's disk cache in a fresh process, and an edit anywhere in the
package invalidates it (a plant's compiled step inlines code from other files)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

import fdi_gym
from fdi_gym import _jit

pytestmark = pytest.mark.skipif(not _jit.HAVE_NUMBA, reason="needs numba")

FIRST_STEP = """
import json, time
start = time.perf_counter()
import gymnasium as gym, fdi_gym
imported = time.perf_counter()
out = {}
for env_id, spec in fdi_gym.SPECS.items():
    env = gym.make(env_id)
    env.reset(seed=0)
    env.step(0)
    stats = spec.step.stats
    out[env_id] = {"hits": len(stats.cache_hits), "misses": len(stats.cache_misses),
                   "locator": type(spec.step._cache._impl._locator).__name__}
out["import_s"] = imported - start
out["first_steps_s"] = time.perf_counter() - imported
print(json.dumps(out))
"""


def fresh_process() -> dict:
    done = subprocess.run(
        [sys.executable, "-c", FIRST_STEP], capture_output=True, text=True, check=True, timeout=600
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_fresh_process_loads_every_compiled_step_from_the_cache():
    fresh_process()  # warm (compiles only if the cache is cold or stale)
    result = fresh_process()
    for env_id in fdi_gym.SPECS:
        assert result[env_id] == {"hits": 1, "misses": 0, "locator": "FdiGymInTreeCacheLocator"}


def test_the_source_stamp_covers_the_compiled_code_and_only_it(tmp_path: Path):
    (tmp_path / "plants").mkdir()
    (tmp_path / "plants" / "physics.py").write_text("x = 1\n")
    (tmp_path / "simulation.py").write_text("y = 2\n")
    (tmp_path / "metrics.py").write_text("z = 3\n")
    before = _jit.package_source_stamp(tmp_path)
    (tmp_path / "metrics.py").write_text("z = 4\n")
    assert _jit.package_source_stamp(tmp_path) == before
    for edited in ("plants/physics.py", "simulation.py"):
        (tmp_path / edited).write_text("changed = True\n")
        assert _jit.package_source_stamp(tmp_path) != before
        before = _jit.package_source_stamp(tmp_path)


def test_every_module_with_compiled_code_is_covered_by_the_stamp():
    covered = set(_jit._source_files(_jit.PACKAGE_ROOT))
    compiled = {
        path
        for path in _jit.PACKAGE_ROOT.rglob("*.py")
        if "@jit" in path.read_text(encoding="utf-8")
    }
    assert compiled <= covered, sorted(str(p) for p in compiled - covered)


# What a model-based detector does in the leaderboard: the trusted worker compiles the plants'
# public kernels into the tree's cache (Plant.compile_kernels, leaderboard/evaluate.run_chunk),
# then the sandboxed detector starts from a copy of that cache (leaderboard/child.py) and calls
# the plant equations with whatever arrays it has: read-only broadcasts, one row or seven,
# Fortran order, lists, scalars. None of that may compile anything (seconds per chunk).
DETECTOR_CALLS = """
import json, os, tempfile
os.environ["NUMBA_CACHE_DIR"] = os.path.join(tempfile.mkdtemp(), "numba-cache")
from leaderboard.child import seed_numba_cache
seed_numba_cache("process")
import numpy as np
from fdi_gym.plants import dc_motor, three_tanks, two_tanks

tt = two_tanks.TwoTanksPlant()
q = tt.nominal_parameter_values
tt.level_rate(np.full((1, 2), 0.5), np.zeros(6), q)
tt.level_rate(np.asfortranarray(np.full((7, 2), 0.4)), np.broadcast_to(np.ones(6), (7, 6)),
              np.broadcast_to(q, (7, len(q))))
tt.integrate([[0.3, 0.2]], np.ones((1, 6)), q[None, :])
tt.integrate(np.full((7, 2), 0.6)[::-1], np.broadcast_to(np.zeros(6), (7, 6)),
             np.broadcast_to(q, (7, len(q))), duration_s=3.0)
tt.control(np.full(3, 0.4), 0.5, np.zeros((3, 4)))
tt.control(0.4, np.broadcast_to(0.5, (2,)), np.asfortranarray(np.ones((2, 4))))

three = three_tanks.ThreeTanksPlant()
q = three.nominal_parameter_values
three.level_rate(np.full((1, 3), 0.3), np.zeros(2), q)
three.integrate(np.full((5, 3), 0.3), np.broadcast_to(np.full(2, 1e-5), (5, 2)),
                np.broadcast_to(q, (5, len(q))))
three.integrate([[0.2, 0.1, 0.15]], np.ones((1, 2)) * 1e-5, q[None, :])

dc = dc_motor.DCMotorPlant()
q = dc.nominal_parameter_values
dc.friction_torque(np.broadcast_to(10.0, (5,)), q)
dc.friction_torque(np.array([[1.0, 2.0], [3.0, 4.0]]).T)
dc.integrate([100.0, 120.0], 1.5, np.broadcast_to(q, (2, len(q))), brake_current_a=0.1)
dc.integrate(np.array([50.0]), np.array([0.5]), q[None, :])
dc.reference_rpm(np.arange(4))
dc.reference_rpm(np.broadcast_to(np.int32(7), (3,)))

compiled = {}
for module in (two_tanks, three_tanks, dc_motor):
    for name, value in vars(module).items():
        stats = getattr(value, "stats", None)
        if hasattr(value, "py_func") and stats is not None and (stats.cache_hits
                                                                 or stats.cache_misses):
            compiled[f"{module.__name__}.{name}"] = len(stats.cache_misses)
print(json.dumps(compiled))
"""


def test_a_sandboxed_detector_calling_the_plant_equations_compiles_nothing():
    from fdi_gym.plants.dc_motor import DCMotorPlant
    from fdi_gym.plants.three_tanks import ThreeTanksPlant
    from fdi_gym.plants.two_tanks import TwoTanksPlant

    for plant in (TwoTanksPlant(), ThreeTanksPlant(), DCMotorPlant()):
        plant.compile_kernels()  # the trusted worker's part
    done = subprocess.run(
        [sys.executable, "-c", DETECTOR_CALLS],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=Path(fdi_gym.__file__).parent.parent,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    compiled = json.loads(done.stdout.strip().splitlines()[-1])
    # Every public kernel was called (a method that stops calling one would hide here) ...
    assert {
        "fdi_gym.plants.two_tanks._integrate_kernel",
        "fdi_gym.plants.two_tanks._level_rate_kernel",
        "fdi_gym.plants.two_tanks._control_kernel",
        "fdi_gym.plants.three_tanks._integrate_columns",
        "fdi_gym.plants.three_tanks._level_rate_kernel",
        "fdi_gym.plants.dc_motor._friction_kernel",
        "fdi_gym.plants.dc_motor._integrate_rows",
        "fdi_gym.plants.dc_motor._reference_kernel",
    } <= set(compiled)
    # ... and each came from the copied cache: no compile in the detector's process.
    assert {name: misses for name, misses in compiled.items() if misses} == {}


def test_a_plant_kernels_name_binds_one_plants_functions():
    # The name keys the kernels' cache entries (fdi_gym.simulation.plant_kernels): the same
    # name over other functions would load the other plant's compiled code.
    from fdi_gym.plants import dc_motor
    from fdi_gym.simulation import plant_kernels

    with pytest.raises(ValueError, match="already bind"):
        plant_kernels(
            "two_tanks", dc_motor.measure, dc_motor.control, dc_motor.advance, dc_motor.draw_block
        )
    assert fdi_gym.SPECS["TwoTanks-Fault-v1"].step.__name__ == "two_tanks_step"
