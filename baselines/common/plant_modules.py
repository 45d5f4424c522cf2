"""A plant's own detector file, found by the plant's spec name (``docs/adding_a_plant.md``)."""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

from fdi_gym.specs import SPECS


def plant_modules(module_of: Callable[[str], str]) -> dict[str, str]:
    """Env id -> module ``module_of(spec.name)`` for every plant of the suite that has that
    module, in suite order (a plant without one is left out). Nothing is imported but the
    module's parent packages."""
    found = {}
    for spec in SPECS.values():
        module = module_of(spec.name)
        if importlib.util.find_spec(module) is not None:
            found[spec.env_id] = module
    return found
