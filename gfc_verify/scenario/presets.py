"""Built-in scenarios shipped as package data (``presets/*.toml``).

A preset is an ordinary scenario file, loaded through the same validation as
user files, so ``gfc-verify ... paper-4.1-leader`` and a copy of the file on
disk behave identically.
"""

from __future__ import annotations

import difflib
import os
from collections.abc import Iterable
from importlib import resources
from importlib.resources.abc import Traversable

from gfc_verify.scenario.load import ScenarioError, load_scenario, loads_scenario
from gfc_verify.scenario.schema import Scenario

__all__ = ["list_presets", "preset_text", "load_preset", "resolve_scenario"]

_SUFFIX = ".toml"


def _preset_dir() -> Traversable:
    return resources.files("gfc_verify.scenario") / "presets"


def list_presets() -> tuple[str, ...]:
    """Names of the built-in presets, sorted.

    Returns
    -------
    tuple of str
        File stems of ``presets/*.toml``, e.g. ``("paper-4.1", "paper-4.1-leader", ...)``.
    """
    return tuple(
        sorted(
            entry.name[: -len(_SUFFIX)]
            for entry in _preset_dir().iterdir()
            if entry.is_file() and entry.name.endswith(_SUFFIX)
        )
    )


def _unknown(name: str, what: str) -> ScenarioError:
    names = list_presets()
    close = difflib.get_close_matches(name, names, n=1)
    hint = f"; did you mean '{close[0]}'" if close else ""
    return ScenarioError(
        name, None, f"{what}{hint}; available presets: {', '.join(names) or 'none'}"
    )


def preset_text(name: str) -> str:
    """Raw TOML text of a built-in preset.

    Parameters
    ----------
    name : str
        A name from :func:`list_presets`.

    Returns
    -------
    str

    Raises
    ------
    ScenarioError
        If there is no such preset.
    """
    if name not in list_presets():
        raise _unknown(name, "no such preset")
    return (_preset_dir() / (name + _SUFFIX)).read_text(encoding="utf-8")


def load_preset(name: str, overrides: Iterable[str] = ()) -> Scenario:
    """Load and validate a built-in preset.

    Parameters
    ----------
    name : str
        A name from :func:`list_presets`.
    overrides : iterable of str, optional
        ``--set`` overrides, see :func:`gfc_verify.scenario.apply_overrides`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If there is no such preset or an override is invalid.
    """
    return loads_scenario(preset_text(name), f"preset:{name}", overrides)


def resolve_scenario(name_or_path: str | os.PathLike, overrides: Iterable[str] = ()) -> Scenario:
    """Load a preset by name, or else a scenario file by path.

    Parameters
    ----------
    name_or_path : str or os.PathLike
        A preset name (checked first) or the path of a TOML file.
    overrides : iterable of str, optional
        ``--set`` overrides, see :func:`gfc_verify.scenario.apply_overrides`.

    Returns
    -------
    Scenario

    Raises
    ------
    ScenarioError
        If it is neither a preset nor an existing file, or is invalid.
    """
    text = os.fspath(name_or_path)
    if text in list_presets():
        return load_preset(text, overrides)
    # lexists: a broken link or an unreadable file is reported by the loader, which names
    # the reason; exists() itself raises on a name longer than the system allows
    if not os.path.lexists(text):
        raise _unknown(text, "no such file, and not the name of a built-in preset")
    return load_scenario(text, overrides)
