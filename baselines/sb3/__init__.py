"""Learned fault detectors trained with stable-baselines3 (PPO, DQN) on the fdi-gym envs.

* :mod:`baselines.sb3.vec_env`: the native vector env presented as an SB3 ``VecEnv``.
* :mod:`baselines.sb3.features`: a fixed linear feature map (scaled levels and their
  step-to-step differences) folded into the policy's first layer when saving.
* :mod:`baselines.sb3.evaluation`: the leaderboard's dev-split indices, in process.
* :mod:`baselines.sb3.train`: the training script (PPO or DQN, args as a dataclass).
* :mod:`baselines.sb3.submission`: the leaderboard factory (safe loader + history window).
"""
