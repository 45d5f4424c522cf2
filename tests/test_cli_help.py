"""Every option of the user-facing command lines has a help text (issue 20, point 9), and
``--env`` of the multi-env leaderboard commands takes ``--env A B`` as its usage line reads."""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Iterator

import pytest

import fdi_gym
from leaderboard import __main__ as cli

#: Modules whose ``main(argv)`` builds an ``argparse`` parser (the leaderboard's and the SB3
#: training path's command lines, and fdi_gym's own).
MAINS = (
    "leaderboard.__main__",
    "baselines.sb3.train",
    "baselines.sb3.sweep",
    "baselines.sb3.report",
    "fdi_gym.datasets.__main__",
    "fdi_gym.benchmark.calibration",
)


class _Built(Exception):  # noqa: N818 - a carrier, not an error
    """Raised instead of parsing: carries the parser ``main`` built."""

    def __init__(self, parser: argparse.ArgumentParser) -> None:
        super().__init__(parser.prog)
        self.parser = parser


def _parser_of(module_name: str, monkeypatch: pytest.MonkeyPatch) -> argparse.ArgumentParser:
    def built(self: argparse.ArgumentParser, *args: object, **kwargs: object) -> None:
        raise _Built(self)

    monkeypatch.setattr(argparse.ArgumentParser, "parse_args", built)
    module = importlib.import_module(module_name)
    with pytest.raises(_Built) as caught:
        module.main([])
    return caught.value.parser


def _options(parser: argparse.ArgumentParser, name: str) -> Iterator[tuple[str, argparse.Action]]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for command, sub in action.choices.items():
                yield from _options(sub, f"{name} {command}")
        elif not isinstance(action, argparse._HelpAction):
            yield name, action


@pytest.mark.parametrize("module_name", MAINS)
def test_every_option_of_every_command_has_help(
    module_name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    if module_name.startswith("baselines.sb3"):
        pytest.importorskip("stable_baselines3")
    parser = _parser_of(module_name, monkeypatch)
    options = list(_options(parser, parser.prog))
    assert len(options) >= 4
    missing = [
        f"{command}: {'/'.join(action.option_strings) or action.dest}"
        for command, action in options
        if not (action.help or "").strip()
    ]
    assert missing == []


@pytest.mark.parametrize("command", ["submit", "references", "ceiling"])
def test_env_takes_several_ids_after_one_flag_or_repeated(command: str) -> None:
    first, second = list(fdi_gym.SPECS)[:2]
    spec = ["baselines.reference.trivial:never_alarm", "--name", "x"] if command == "submit" else []
    parser = cli.build_parser()
    assert parser.parse_args([command, *spec, "--env", first, second]).env == [first, second]
    assert parser.parse_args([command, *spec, "--env", first, "--env", second]).env == [
        first,
        second,
    ]
    assert parser.parse_args([command, *spec]).env is None  # every official env
    assert cli._envs(parser.parse_args([command, *spec, "--env", first, first])) == [first]
