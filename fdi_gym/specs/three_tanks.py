"""``ThreeTanks-Fault-v0``: the AMIRA DTS200 three-tank benchmark under two PI level loops."""

from __future__ import annotations

from fdi_gym.faults.three_tanks import three_tanks_catalogue
from fdi_gym.metrics import BenchmarkZone
from fdi_gym.plants.three_tanks import (
    ThreeTanksParameters,
    ThreeTanksPlant,
    advance,
    control,
    draw_block,
    measure,
)
from fdi_gym.simulation import plant_kernels
from fdi_gym.specs.base import EnvDocs, PlantSpec

compiled_step, compiled_refill = plant_kernels("three_tanks", measure, control, advance, draw_block)

SPEC = PlantSpec(
    env_id="ThreeTanks-Fault-v0",
    name="three_tanks",
    plant_type=ThreeTanksPlant,
    parameters_type=ThreeTanksParameters,
    catalogue_factory=three_tanks_catalogue,
    paper_scenarios=(),
    detection_window_steps=500,
    benchmark_zone=BenchmarkZone(t_on=200, t_hor=4999),
    episode_steps=5000,
    signals={
        "level1_m": ("m", "tank-1 level as reported by its sensor (loop 1)"),
        "level2_m": ("m", "tank-2 level as reported by its sensor (loop 2)"),
        "level3_m": ("m", "tank-3 (middle tank) level as reported by its sensor"),
        "pump1_flow_m3_s": ("m^3/s", "pump-1 flow as commanded by the PI of loop 1"),
        "pump2_flow_m3_s": ("m^3/s", "pump-2 flow as commanded by the PI of loop 2"),
    },
    step=compiled_step,
    refill=compiled_refill,
    source="AMIRA DTS200 (Heiming and Lunze 1999; Ding 2008)",
    ranked_dataset_draws="onset, magnitude, the rig's spread",
    step_unit="s",
    # Measured, docs/confusable_pairs.md (python -m baselines.reference.oracle.confusion).
    confusable_pairs=(("tank1_leak", "pump1_degradation"), ("tank2_leak", "pump2_degradation")),
    docs=EnvDocs(
        description="""\
The AMIRA DTS200 three-tank laboratory system, the classic FDI benchmark: three cylindrical
tanks T1, T3, T2 in a row (section 0.0154 m^2, 0.62 m tall), joined at the bottom by pipes
of section S_n = 5e-5 m^2 (T1 -> T3 -> T2), pump 1 feeding T1 and pump 2 feeding T2
(0..1e-4 m^3/s each), the nominal outflow leaving T2; Torricelli flows with outflow
coefficients az_13 = 0.46, az_32 = 0.45, az_20 = 0.60, integrated by RK4 (see
`fdi_gym.plants.three_tanks` and `docs/three_tanks.md` for every number and its source).
Two decentralized PI controllers hold h1 at 0.50 m and h2 at 0.20 m (h3 settles near
0.35 m), with saturation to the pump range and conditional-integration anti-windup. Every
episode is a slightly different rig: its outflow coefficients (+-5 %), pump gains (+-3 %)
and tank sections (+-1 %) are drawn at reset; the pumps' flows carry a small coloured ripple
(4e-7 m^3/s, 20 s correlation time).""",
        observation="""\
Level readings carry Gaussian noise (sigma = 0.002 m) and are clipped to the transducer span
[-0.05, 0.70] m. Pump flows are the PI commands (saturated to [0, 1e-4] m^3/s): a worn pump
shows as a command that has to rise to hold the level.""",
        starting_state="""\
Near the episode's own controlled steady state: h1 and h2 at the set points and h3 where the
flows T1 -> T3 and T3 -> T2 balance, each level moved by up to +-0.01 m, the PI integrators at
the steady-state pump flows (a bumpless start; the loops settle within about 200 s).
`reset(options={"initial_level_m": (h1, h2, h3)})` starts from given levels instead.""",
        named_scenarios="""\
one or two sizes of every class with onset at step 2000 (`tank1_leak_0.03Sn_t2000`,
`pipe13_clog_30pct_t2000`, `pump1_degradation_15pct_t2000`, `level1_bias_1cm_t2000`,
`level3_drift_2cm_t2000`, `level2_frozen_t2000`, ...; there is no paper table for this env, so
no `paper` suite)""",
        faults="""\
Sensor faults of levels 1 and 2 reach the controllers, which act on the reported levels (a
biased level-1 reading moves the true h1 by the bias); level 3 is not in a loop. At a fixed
operating point a leak in T1 and a gain loss of pump 1 (likewise T2 and pump 2) change the
flow balance alike: telling them apart needs their different dependence on level and
command.""",
        zone="the loops settle from the start within about 200 s, and the first fault-free 800 "
        "scored steps leave room for commissioning (estimating the episode's rig)",
        metrics="",
        detection_window="leaks, clogs and pump faults settle through the PI loops within one "
        "to two open-loop time constants of about 60-120 s; drifts grow for "
        "1000 s",
        parameter_examples="""\
`outflow_coefficient_20=0.6`, `level_noise_std_m=0.002`, `coefficient_spread=0.0` (every
episode the nominal rig), `setpoint_level1_m=0.5`, `n_substeps=2`""",
    ),
)
