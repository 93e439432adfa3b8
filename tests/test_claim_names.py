"""The paper's claims, read from the claim modules' source: discovery and report order."""

from __future__ import annotations

from pathlib import Path

import pytest

import gfc_verify.claim_names as claim_names
from gfc_verify.claim_names import Declared, _discover, report_order
from gfc_verify.claims import registry


def _write(root: Path, files: dict[str, str]) -> Path:
    root.mkdir()
    for name, text in files.items():
        (root / name).write_text(text, encoding="utf-8")
    return root


def test_the_names_read_are_the_specs_imported():
    assert [d.name for d in claim_names.DECLARED] != []
    assert {d.name: (d.scopes, d.order) for d in claim_names.DECLARED} == {
        n: (s.scopes, s.order) for n, s in registry.PAPER.items()}
    for kind, names in registry.ORDER.items():
        assert names == tuple(n for n, s in registry.PAPER.items() if kind in s.scopes)


def test_discovery_reads_every_module_assigning_paper_specs_in_name_order(tmp_path):
    root = _write(tmp_path / "claims", {
        "__init__.py": 'PAPER_SPECS = (ClaimSpec(name="ignored", scopes=("group",)),)\n',
        "b.py": 'X = 1\nPAPER_SPECS = (\n    ClaimSpec(name="late", scopes=("group",)),\n'
                '    # a comment inside\n    ClaimSpec(name="first", scopes=("leaders", "group"),\n'
                '              order=1, check=lambda c, s: s),\n)\n\ndef after():\n    return 1\n',
        "a.py": 'PAPER_SPECS = (_spec(name="middle", scopes=("group",), order=5, premise=P),)\n'
                'Y = PAPER_SPECS\n',
        "c.py": 'SPECS = (ClaimSpec(name="a_variants", scopes=("group",)),)\n',
    })
    found = _discover(root)
    assert found == (Declared(name="middle", scopes=("group",), order=5, module="a"),
                     Declared(name="late", scopes=("group",), order=None, module="b"),
                     Declared(name="first", scopes=("leaders", "group"), order=1, module="b"))
    # ordered claims first, by order; the unordered one after them
    assert report_order("group", found) == ("first", "middle", "late")
    assert report_order("leaders", found) == ("first",)


@pytest.mark.parametrize(("source", "says"), [
    ('PAPER_SPECS = (ClaimSpec(name=NAME, scopes=("group",)),)\n', "name= of a paper spec"),
    ('PAPER_SPECS = (ClaimSpec(scopes=("group",)),)\n', "needs a literal name="),
    ('PAPER_SPECS = (ClaimSpec(name="x", scopes=("group",), order=N),)\n', "order="),
    ('PAPER_SPECS = (*OTHER,)\n', "tuple of spec calls"),
    ('PAPER_SPECS = ClaimSpec(name="x", scopes=("group",))\n', "tuple of spec calls"),
])
def test_a_spec_the_command_line_cannot_read_is_refused_naming_the_file(tmp_path, source, says):
    root = _write(tmp_path / "claims", {"bad.py": source})
    with pytest.raises(RuntimeError, match=says) as err:
        _discover(root)
    assert "bad.py" in str(err.value)


def test_the_laws_the_command_line_names_are_the_leader_law_and_the_follower_strategies():
    """``hunt --law`` reads :data:`SUPPORTED_LAWS` without numpy; the schema declares them."""
    from gfc_verify.scenario.schema import STRATEGIES

    assert claim_names.SUPPORTED_LAWS == ("leader", *STRATEGIES)


def test_the_tables_are_read_on_first_use_not_at_start_up():
    """Every command imports this module through its parsers; only ``hunt`` reads the names."""
    import subprocess
    import sys

    probe = ("import gfc_verify.claim_names as c\nfrom gfc_verify.cli import main\n"
             "try:\n    main(['--help'])\nexcept SystemExit:\n    pass\n"
             "print(c._tables.cache_info().currsize, hasattr(c, 'NO_SUCH_TABLE'))\n"
             "c.CLAIMS\nprint(c._tables.cache_info().currsize)\n")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=120, check=True)
    assert done.stdout.splitlines()[-2:] == ["0 False", "1"]


def test_prose_naming_paper_specs_is_no_declaration(tmp_path):
    root = _write(tmp_path / "claims", {"doc.py": '"""About\nPAPER_SPECS and more.\n"""\n'
                                        'PAPER_SPECS: tuple = (ClaimSpec(name="x", '
                                        'scopes=("swarm",)),)\n'})
    assert [d.name for d in _discover(root)] == ["x"]


def test_the_registry_refuses_specs_that_differ_from_their_source(monkeypatch):
    read = claim_names._tables()
    changed = dict(read, DECLARED=read["DECLARED"][:-1])
    monkeypatch.setattr(claim_names, "_tables", lambda: changed)
    with pytest.raises(RuntimeError, match="differ from their source"):
        registry._discovered()
