"""Pictures of episodes for people -- arrays in, PNG and HTML out; no detector runs here.

* :mod:`fdi_gym.viz.episode` -- one episode (:class:`Episode`): its signals, a detector's
  decisions marked against the truth, and its patan2007 indices and score terms, as a PNG or a
  self-contained interactive HTML page; :func:`simulate` re-simulates its observations.
* :mod:`fdi_gym.viz.per_class` -- a run's per-class picture: the worst-scored episode of each
  class (:func:`worst_episodes`), one panel each.

The command line is the leaderboard's (``python -m leaderboard view``): it gets the decisions
from the sandboxed detector process of the evaluator, which ``fdi_gym`` may not import (the
data path runs one way, docs/architecture.md).
"""

from fdi_gym.viz.episode import Episode, episode_html, episode_image, episode_png, simulate
from fdi_gym.viz.per_class import per_class_image, per_class_png, worst_episodes

__all__ = [
    "Episode",
    "episode_html",
    "episode_image",
    "episode_png",
    "per_class_image",
    "per_class_png",
    "simulate",
    "worst_episodes",
]
