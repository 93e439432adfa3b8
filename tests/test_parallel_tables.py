"""Copies of one table kept where the original cannot be imported, each tied to it here.

The command line's light parsers may not import the scenario schema (numpy
at start-up, ``tests/test_cli_lazy.py``), so ``scenarios generate`` lists its
choices itself; the variant table names the paper's presets, which are
files.  Each copy must equal its original.
"""

from __future__ import annotations

import argparse

from gfc_verify.cli import build_parser
from gfc_verify.scenario.presets import list_presets
from gfc_verify.scenario.schema import PRUNE_RULES, STRATEGIES
from gfc_verify.variants.table import PRESETS


def _choices(parser: argparse.ArgumentParser, *path: str) -> dict[str, tuple]:
    for name in path:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        parser = sub.choices[name]
    return {a.dest: tuple(a.choices) for a in parser._actions if a.choices}


def test_scenarios_generate_offers_the_schemas_strategies_and_prune_rules():
    choices = _choices(build_parser(), "scenarios", "generate")
    assert choices["strategy"] == STRATEGIES
    assert set(choices["prune"]) == set(PRUNE_RULES)


def test_the_variant_table_runs_every_preset_of_the_paper():
    assert set(PRESETS) == {p for p in list_presets() if p.startswith("paper-")}
