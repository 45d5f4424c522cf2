"""``TwoTanks-Fault-v1``: the two-tank hybrid system of messai2005 (benchmark AS193)."""

from __future__ import annotations

from fdi_gym.faults.two_tanks import PAPER_SCENARIOS, two_tanks_catalogue
from fdi_gym.metrics import BenchmarkZone
from fdi_gym.plants.two_tanks import (
    TwoTanksParameters,
    TwoTanksPlant,
    advance,
    control,
    draw_block,
    measure,
)
from fdi_gym.simulation import plant_kernels
from fdi_gym.specs.base import EnvDocs, PlantSpec

compiled_step, compiled_refill = plant_kernels("two_tanks", measure, control, advance, draw_block)

SPEC = PlantSpec(
    env_id="TwoTanks-Fault-v1",
    name="two_tanks",
    plant_type=TwoTanksPlant,
    parameters_type=TwoTanksParameters,
    catalogue_factory=two_tanks_catalogue,
    paper_scenarios=PAPER_SCENARIOS,
    detection_window_steps=500,
    benchmark_zone=BenchmarkZone(t_on=100, t_hor=4999),
    episode_steps=5000,
    signals={
        "level1_m": ("m", "tank-1 level as reported by its sensor"),
        "level2_m": ("m", "tank-2 level as reported by its sensor"),
        "P1": ("0/1", "pump P1 as commanded"),
        "P2": ("0/1", "pump P2 (PRBS disturbance)"),
        "V1": ("0/1", "valve V1 as commanded"),
        "V2": ("0/1", "valve V2 (PRBS disturbance)"),
        "V3": ("0/1", "valve V3 as commanded"),
        "V4": ("0/1", "valve V4 as commanded"),
    },
    step=compiled_step,
    refill=compiled_refill,
    # So that every reference row's standard error is at most 0.01 (leaderboard/README.md,
    # "Splits": scripts/measure_split_size.py on the public test split).
    test_episodes=768,
    # Measured per class, docs/class_windows.md (python -m baselines.reference.oracle.windows).
    class_windows={"V4_stuck_at_1": 1000, "level1_drift": 1400, "level2_drift": 1400},
    # Measured, docs/confusable_pairs.md (python -m baselines.reference.oracle.confusion).
    confusable_pairs=(
        ("level1_bias", "level1_drift"),
        ("level2_bias", "level2_drift"),
        ("P1_stuck_at_1", "V1_stuck_at_0"),
        ("V3_stuck_at_0", "V4_stuck_at_0"),
        ("V3_stuck_at_1", "V4_stuck_at_1"),
    ),
    source="Messai et al. 2005",
    ranked_dataset_draws="onset, magnitude, parameter spread, disturbances, start",
    step_unit="s",
    # v0's plant is the paper mode: its recorded streams replay bit for bit (tests/goldens.py).
    earlier_ids={"TwoTanks-Fault-v0": ""},
    docs=EnvDocs(
        description="""\
The two-tank hybrid hydraulic system of Messai et al. (2005), benchmark AS193 of the CNRS /
GDR MACS: two cylindrical tanks (section S = 0.0154 m^2, 1 m tall) joined by a bottom pipe
C1 (valve V3) and a pipe C2 at 0.5 m (valve V4), fed by on/off pumps P1, P2 (D = 1e-4
m^3/s) and drained by on/off valves V1, V2, simulated by the Torricelli model, eqs. (2)-(7),
with RK4 sub-steps (see :mod:`fdi_gym.plants.two_tanks`). The supervisory controller of the
paper's Table 1 drives P1, V1, V3, V4 toward the bands 0.4 <= h1 <= 0.6 m and
0.2 <= h2 <= 0.75 m (with the middle row's outer cells swapped, a documented reading of the
garbled table), but it does not keep h1 in its band: over 64 fault-free episodes the true h1
is outside it 44 % of the time in realistic mode (35-49 % per episode) and 42 % in paper mode
(38-48 %), while h2 is inside its band 97 % and 98 % of the time
(`scripts/measure_plant_variation.py`; why: docs/two_tanks.md, section 3);
P2 and V2 are disturbances switched by PRBS with run lengths in [10, 30] s and [30, 50] s.
Switching actuators give the plant many modes (the paper counts up to 44). The supervisor
also runs a valve function test: V1 is commanded closed for 20 s every 400 s (realistic
mode; the phase is drawn per episode), so that a drain valve blocked open shows.""",
        observation="""\
Level readings carry Gaussian noise (sigma = 0.01 m, 1 % of the span) and are clipped to
the transducer span [-0.2, 1.2] m. Actuator signals are the commands (the controller's for
P1, V1, V3, V4, the PRBS for P2, V2): a blocked actuator shows only through the levels.
The pumps' true flows, the orifices' sections and the disturbances are not observed.""",
        starting_state="""\
Steady operation (realistic mode): levels drawn uniformly in the control bands and random
commands, then 1000 s of fault-free closed loop with the episode's own parameters, noise and
disturbances before step 0 (`warm_up_s`), so no onset lands in a start-up mode. Paper mode:
both levels at 0.5 m (messai2005's fault runs) with the controlled actuators closed (the
paper does not give the initial commands; this start-up mode lasts a median 268 s).
`reset(options={"initial_level_m": (h1, h2)})` starts at those levels with the actuators
closed and no warm-up, in either mode. PRBS phases are random.""",
        named_scenarios="""\
the 40 cells of messai2005 Tables 2-7
(`level1_bias_0.5sigma_t1000`, ..., `V4_stuck_at_1_t500`; see
`fdi_gym.faults.two_tanks.PAPER_SCENARIOS`) and a few of ours (`level1_drift_1sigma_t1000`,
`level2_frozen_t1000`, `tank1_leak_0.3A_t1000`, ...)""",
        faults="""\
Classes 1-10 are messai2005's; 11-15 are beyond the paper. Sensor faults also reach the
controller, which acts on the reported levels (as in a real closed loop).""",
        zone="""\
the first 100 s let windowed detectors fill up; onsets of drawn scenarios lie in
600..3600 (realistic; paper mode 300..3000), so every faulty episode has at least 500 s
of scored fault-free commissioning data, several fill/drain cycles and a valve test, to
calibrate on""",
        metrics="",
        detection_window="the papers report detection times up to about 400 s",
        parameter_examples="""\
`pipe_section_m2=2.3e-5` (the nominal effective pipe section A, not given in the paper),
`section_spread=0.1`, `pump_flow_wander_std=0.02`, `level_noise_std_m=0.01`, `n_substeps=4`""",
        variation="""\
`variation="realistic"` (the default; `docs/two_tanks.md` gives every range and its
source), per episode from `np_random`: each pump's flow D within +-5 % and each orifice's
section (V1, V2 outlets, pipes C1, C2) within +-10 % of the nominal, uniformly; a slowly
wandering flow factor on each pump (Ornstein-Uhlenbeck, 2 % std, 300 s correlation time) and
a random inflow of 1.5e-6 m^3/s std into each tank, both redrawn every 10 s; the warm start
above; fault sizes drawn from each class's range. `variation="paper"`
(`TwoTanks-Fault-Paper-v1`): messai2005's setting -- one section A and one flow D, no process
disturbance, the 0.5 m start, no valve test; its observations are `TwoTanks-Fault-v0`'s bit
for bit, and `V1_stuck_at_1` is unobservable there (the controller never commands V1
closed).""",
        version_history="""\
* v1: realistic per-episode variation (parameter bands, pump-flow wander, inflow
  disturbance), warm start from steady operation, the V1 function test, onsets 600..3600;
  v0's plant is the paper mode (`TwoTanks-Fault-Paper-v1`). See CHANGELOG.md.
* v0: the nominal plant only, from (0.5, 0.5) m with the actuators closed. The id
  `TwoTanks-Fault-v0` is registered as the paper mode (the same env as
  `TwoTanks-Fault-Paper-v1`), which gives v0's observations bit for bit (tested against
  v0's recorded streams); the reward and the info are v1's. It is not ranked.""",
    ),
)
