"""fdi-gym leaderboard: score any detector on held-out episodes, safely, and publish the board.

``python -m leaderboard evaluate|submit|references|ceiling|show`` (see
``leaderboard/README.md``). The programmatic entry point is :func:`leaderboard.evaluate.evaluate`
(defined in :mod:`leaderboard.engine`).
"""

from __future__ import annotations

__all__ = ["EvalOptions", "Limits", "evaluate"]


def __getattr__(name: str):  # lazy: the detector process imports leaderboard.child only
    if name == "EvalOptions":
        from leaderboard.records import EvalOptions

        return EvalOptions
    if name == "evaluate":
        from leaderboard.engine import evaluate

        return evaluate
    if name == "Limits":
        from leaderboard.sandbox import Limits

        return Limits
    raise AttributeError(name)
