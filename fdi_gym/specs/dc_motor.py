"""``DCMotor-Fault-v1``: the AMIRA DR300 DC motor rig of patan2007 in a PI speed loop."""

from __future__ import annotations

from fdi_gym.faults.dc_motor import PAPER_SCENARIOS, dc_motor_catalogue
from fdi_gym.metrics import BenchmarkZone
from fdi_gym.plants.dc_motor import (
    DCMotorParameters,
    DCMotorPlant,
    advance,
    control,
    draw_block,
    measure,
)
from fdi_gym.simulation import plant_kernels
from fdi_gym.specs.base import EnvDocs, PlantSpec

compiled_step, compiled_refill = plant_kernels("dc_motor", measure, control, advance, draw_block)

SPEC = PlantSpec(
    env_id="DCMotor-Fault-v1",
    name="dc_motor",
    plant_type=DCMotorPlant,
    parameters_type=DCMotorParameters,
    catalogue_factory=dc_motor_catalogue,
    paper_scenarios=PAPER_SCENARIOS,
    detection_window_steps=250,
    benchmark_zone=BenchmarkZone(t_on=200, t_hor=4999),
    episode_steps=5000,
    signals={
        "motor_current_A": ("A", "armature current I_m of the motor M1"),
        "generator_current_A": ("A", "armature current I_g of the generator M2 (the brake)"),
        "tachometer_V": ("V", "tachometer signal T (5 mV/rpm) as reported"),
        "speed_reference_rpm": ("rpm", "noisy speed reference (0 in open loop)"),
        "control_signal_V": ("V", "control signal C_m (current command, 0.2 A/V) as commanded"),
    },
    step=compiled_step,
    refill=compiled_refill,
    # So that every reference row's standard error is at most 0.01 (leaderboard/README.md,
    # "Splits": scripts/measure_split_size.py on the public test split).
    test_episodes=1280,
    # Issue 12: at 8192 sub-envs no worse than before the vector redesign (benchmarks/run.py).
    vector_speed_targets={1024: 0.5, 8192: 0.20},
    # Measured per class, docs/class_windows.md (python -m baselines.reference.oracle.windows).
    class_windows={"torque_constant_drift": 500},
    source="Patan et al. 2007",
    ranked_dataset_draws="onset, magnitude, parameter spread, load, set points",
    # v0's voltage drive is gone (§2 commands an armature current): the id runs the paper
    # mode, and gym.make says that it is not v0's plant.
    earlier_ids={
        "DCMotor-Fault-v0": (
            "runs patan2007's setting, the same env as DCMotor-Fault-Paper-v1 (the current drive "
            "of §2). It is not fdi-gym 0.1.0's DCMotor-Fault-v0 (a voltage drive u = C_m through "
            "a 100 ohm generator load, removed): observations and results recorded on that env do "
            "not replay. Use DCMotor-Fault-Paper-v1 for the paper's setting, DCMotor-Fault-v1 for "
            "the ranked env (CHANGELOG.md)."
        )
    },
    docs=EnvDocs(
        description="""\
The AMIRA DR300 laboratory DC motor of Patan, Korbicz and Glowacki (2007): a separately
excited DC motor (R = 3.13 ohm, Km = 0.06 Nm/A, Ke = 6.27 mV/rpm, rated 24 V / 2 A /
3000 rpm) whose shaft carries a tachometer (5 mV/rpm), a clutch, an encoder and an identical
second motor M2 working as a brake (total inertia 80.45e-6 kg m^2, Table 1). As in §2, the
input of M1 is an armature current: the control signal C_m (volts on a +-10 V interface)
commands 0.2 A/V through an ideal current amplifier with a 24 V supply, and M2's armature
current I_g is commanded too (the load). Eq. (2) with Stribeck, Coulomb and viscous friction,
integrated by RK4 (see `fdi_gym.plants.dc_motor`). As in §6 a PI controller holds the speed
at the reference read off the tachometer, with additive noise on the reference. Parameters
the paper does not give (amplifier scale, friction, PI gains, sampling period 10 ms, noise)
are chosen and documented in `DCMotorParameters` and `docs/dc_motor.md`.""",
        observation="""\
Gaussian noise: 0.01 A on both currents, 0.02 V (4 rpm) on the tachometer, 20 rpm on the
reference. Readings are clipped to the transducer spans. The controller acts on the
reported tachometer signal, so a tachometer fault moves the true speed (seen in C_m and
I_m through the friction and the loop's dynamics) while the tachometer keeps reading the
reference.""",
        starting_state="""\
Realistic mode: steady operation at 2000 rpm (speed drawn within 1 %, the current and
integrator that hold it against the episode's friction); the first load step settles within
a few samples. Paper mode: motor at rest, no current, integrator empty; the reference ramps
from 0 to 2000 rpm over the first 100 steps and the loop settles by about step 150.
`reset(options={"mode": "open_loop"})` replaces the controller by the identification input
of eq. (27), C_m(k) = 3 sin(2 pi 0.017 k) + 3 sin(2 pi 0.011 k - pi/7) +
3 sin(2 pi 0.003 k + pi/3) volts, from rest (the reference then reads 0); the default mode
is `"closed_loop"`.""",
        named_scenarios="""\
patan2007's ten faults `f11` ... `f24`, onset at step 2000
(`fdi_gym.faults.dc_motor.PAPER_SCENARIOS`), and `torque_constant_drift_0.1_t2000`,
`torque_constant_drift_0.3_t2000`, `tachometer_dropout_t2000`""",
        faults="""\
Classes 1-10 are patan2007's f11-f24 (the "+" of each pair first: a reading of the paper,
see `fdi_gym.faults.dc_motor`); 11-12 are beyond the paper. A torque fault changes the
torque produced (g Km i), not the back-EMF; the Km drift changes both. Realistic mode draws
each paper class's size from a band around its paper size (the bands of one signal and
sign tile 2-25 % for the tachometer and 10-40 % for the torque); paper mode uses the paper's
sizes.""",
        zone="""\
t_on lies after the paper mode's start-up transient; onsets of drawn scenarios lie in
1000..3500 (realistic; paper mode 500..3000), so every faulty episode has at least 800
scored fault-free steps (8 s, about one set-point change and several load steps) of
commissioning data to calibrate on""",
        metrics="""\
Table 2 reports the detection time as onset 2000 + t_dt; the paper's recognition accuracy R
is `r_ti`.""",
        detection_window="its faults show within tens of steps",
        parameter_examples="""\
`armature_resistance_ohm=3.13`, `brake_current_range_a=(0.0, 0.3)`,
`reference_noise_std_rpm=20.0`, `n_substeps=4`""",
        variation="""\
`variation="realistic"` (the default; `docs/dc_motor.md` gives every range and its
source), per episode from `np_random`: R within +-10 %, Km and J within +-5 %, viscous and
Coulomb friction within +-30 %, the tachometer gain within +-1 %, uniformly; the set point
changes at random times (held 4-12 s, levels 1500-2500 rpm, slewed at 1000 rpm/s); the
brake current of M2 (the "changing load" of §2) steps between levels in 0-0.3 A (0-18 mNm),
held 2-10 s; the warm start above; fault sizes from bands. `variation="paper"`
(`DCMotor-Fault-Paper-v1`): patan2007 §6 -- nominal parameters, 2000 rpm from rest with the
soft start, zero load (I_g = 0), the paper's fault sizes.""",
        version_history="""\
* v1: the current-commanded drive of §2 (C_m = armature current command through an ideal
  amplifier, M2 current-controlled as the load), realistic per-episode variation
  (parameters, set points, load steps, fault-size bands, warm start), onsets 1000..3500;
  the paper's setting is `DCMotor-Fault-Paper-v1`. See CHANGELOG.md.
* v0: voltage drive u = C_m, a 100 ohm generator load, the nominal plant only; that plant is
  removed. The id `DCMotor-Fault-v0` is registered as the paper mode (the same env as
  `DCMotor-Fault-Paper-v1`), with a warning at `gym.make` that it is not v0's plant: v0's
  observations and results do not replay. It is not ranked.""",
    ),
)
