"""gfc_verify.io: atomic writes leave the old file or the new one, never a torn one."""

from __future__ import annotations

import os
import stat
from pathlib import Path

import numpy as np
import pytest

from gfc_verify.io import OutputError, atomic_write, atomic_write_text, safe_slug, writable_dir
from gfc_verify.report import write_report
from gfc_verify.scenario import load_preset
from gfc_verify.trace import Trace


class _Crash(Exception):
    pass


def test_a_write_that_dies_midway_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "report.json"
    atomic_write_text(path, '{"complete": true}\n')

    def torn(handle):
        handle.write(b'{"compl')
        raise _Crash

    with pytest.raises(_Crash):
        atomic_write(path, torn)
    assert path.read_text() == '{"complete": true}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["report.json"]


def test_the_new_content_replaces_the_old_with_plain_file_permissions(tmp_path):
    path = tmp_path / "a.txt"
    atomic_write_text(path, "one")
    atomic_write_text(path, "two")
    assert path.read_text() == "two"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


def test_report_and_trace_are_written_through_a_rename(tmp_path, monkeypatch):
    from gfc_verify.dmpc import simulate

    renamed = []
    real = os.replace
    monkeypatch.setattr(os, "replace", lambda a, b: (renamed.append(Path(b).name), real(a, b)))
    trace = simulate(load_preset("paper-4.1-leader"), steps=2)
    trace.save(tmp_path / "trace.npz")
    write_report({"x": float("nan")}, tmp_path / "report.json")
    assert renamed == ["trace.npz", "report.json"]
    assert Trace.load(tmp_path / "trace.npz").n_steps == trace.n_steps


def test_a_trace_save_killed_midway_keeps_the_previous_trace(tmp_path, monkeypatch):
    from gfc_verify.dmpc import simulate

    trace = simulate(load_preset("paper-4.1-leader"), steps=2)
    path = trace.save(tmp_path / "trace.npz")
    before = path.read_bytes()

    def crash(fh, **arrays):
        fh.write(b"PK\x03\x04 partial")
        raise _Crash

    # both writers (traces are uncompressed unless asked)
    monkeypatch.setattr(np, "savez_compressed", crash)
    monkeypatch.setattr(np, "savez", crash)
    for compress in (False, True):
        with pytest.raises(_Crash):
            trace.save(path, compress=compress)
        assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.npz"]


def test_writable_dir_creates_probes_and_refuses(tmp_path):
    assert writable_dir(tmp_path / "a" / "b").is_dir()
    assert list((tmp_path / "a" / "b").iterdir()) == []  # the probe is removed
    blocker = tmp_path / "file"
    blocker.write_text("x")
    for bad in (blocker, blocker / "sub"):
        with pytest.raises(OutputError, match="cannot be created"):
            writable_dir(bad)


@pytest.mark.parametrize("text", ["../../x", "/abs/dir", "a/b", ".", "..", "", "\u202e",
                                  "a\nb", "x" * 300, "ok-name_1.2"])
def test_safe_slug_is_one_harmless_path_component(text):
    slug = safe_slug(text)
    assert slug and slug not in (".", "..") and len(slug) <= 100
    assert all(c.isascii() and (c.isalnum() or c in "._-") for c in slug)
    assert Path(slug).name == slug
