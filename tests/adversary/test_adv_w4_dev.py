"""An adversary's review of the stored conic maps, claim discovery and the number scanner.

Written as a maintainer and a newcomer would try the package: inputs the
authors did not design the code on.  A test is ``xfail(strict=True)`` where
the code does not keep what its docstrings promise (the marker goes when the
gap is closed), plain where an attack was tried and the promise held.  Each
docstring gives what was measured.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

from gfc_verify import claim_names
from gfc_verify.problems import compile_cache, map_store
from gfc_verify.problems.compile_cache import STORE_ATTR, StoredProblem, compiled
from gfc_verify.problems.p2_leader import LeaderProblem
from gfc_verify.quoted_scan import numbers


def _leader(**changes) -> LeaderProblem:
    """A small Problem 2 with a neighbour, an obstacle and the ray rows (15)."""
    eye = np.eye(6)
    H = np.vstack([0.02 * np.eye(3), 0.2 * np.eye(3)])
    kwargs = dict(G=eye + np.diag(np.full(3, 0.2), 3)[:6, :6], H=H, N=3, alpha=1.0, rho=0.1,
                  P=10.0 * eye, R=0.5, v_max=[5.0] * 3, u_max=[3.0] * 3, vo_steps=2, Ts=0.2,
                  n_neighbours=1, obstacle_radii=[1.0])
    kwargs.update(changes)
    return LeaderProblem(**kwargs)


def _stored_key(prob: LeaderProblem) -> str:
    compiled(prob.problem)
    return getattr(prob.problem, STORE_ATTR)[0]


# --- stored conic maps -------------------------------------------------------------------


def test_an_undeletable_damaged_entry_is_skipped_not_fatal(store, monkeypatch):
    """A damaged entry in a store the user cannot write (a shared, read-only cache).

    Measured: ``load`` catches the damage, then its ``path.unlink`` raises
    PermissionError out of ``LeaderProblem.__init__``.  With
    ``chattr +i`` on the 2 garbage entries of ``tests/data/small_group.toml``,
    ``gfc-verify run tests/data/small_group.toml --steps 2`` exits 1 with a
    traceback ending in ``PermissionError: [Errno 1] Operation not permitted``
    instead of compiling with CVXPY (``discard`` has the same unguarded unlink).
    """
    key = _stored_key(_leader())
    path = store / f"{key}.npz"
    path.write_bytes(b"not an npz file")
    map_store.reset()
    compile_cache.clear()
    real_unlink = pathlib.Path.unlink

    def refuse(self, *args, **kwargs):
        if self.suffix == ".npz":
            raise PermissionError(1, "Operation not permitted", str(self))
        return real_unlink(self, *args, **kwargs)

    monkeypatch.setattr(pathlib.Path, "unlink", refuse)
    rebuilt = _leader()
    assert not isinstance(rebuilt.problem, StoredProblem)


def _scaled_ray_map(factor: float):
    """A method made by a factory: its constant lives in a closure cell, not in co_consts."""
    original = LeaderProblem._ray_map

    def _ray_map(self):
        return factor * original(self)

    return _ray_map


def test_a_factory_made_method_with_another_constant_is_another_key(store, monkeypatch):
    """Class factories (``make(c)`` returning a method or subclass closing over ``c``).

    Measured: the key hashes each method's bytecode, names and co_consts but not
    its closure cells, so ``_ray_map`` scaled by 2 and by 3 give the same key;
    the problem of factor 3 is built on the stored map of factor 2
    (a ``StoredProblem``, solved with the other (15.a) constants) and the
    mismatch surfaces only if its CVXPY model is ever built (StaleMapError).
    """
    monkeypatch.setattr(LeaderProblem, "_ray_map", _scaled_ray_map(2.0))
    key2 = _stored_key(_leader())
    map_store.reset()
    compile_cache.clear()
    monkeypatch.setattr(LeaderProblem, "_ray_map", _scaled_ray_map(3.0))
    changed = _leader()
    assert map_store.problem_key(changed) != key2
    assert not isinstance(changed.problem, StoredProblem)


def test_a_map_compiled_by_other_builder_code_is_not_trusted(store, monkeypatch):
    """An edit of ``compiled.ConicMap`` (how CVXPY's output becomes the stored map).

    The key hashes the problem classes' modules, not :mod:`.compiled`; only a
    manual FORMAT_VERSION bump invalidates maps it built.  Measured: a map stored
    while ``ConicMap.__init__`` doubled ``A_tensor`` (standing for an older
    builder) is loaded by the current code as a ``StoredProblem``; building its
    model raises no StaleMapError (the CVXPY tree is unchanged), and its ``A``
    stays twice CVXPY's: every solve from it is of other constraints.
    """
    from gfc_verify.problems.compiled import ConicMap

    original = ConicMap.__init__

    def older_builder(self, problem):
        original(self, problem)
        self.A_tensor = 2.0 * self.A_tensor

    monkeypatch.setattr(ConicMap, "__init__", older_builder)
    _stored_key(_leader())
    monkeypatch.setattr(ConicMap, "__init__", original)
    map_store.reset()
    compile_cache.clear()
    prob = _leader()
    if isinstance(prob.problem, StoredProblem):
        stored = prob.problem._entry.conic_map
        prob.ensure_model()
        fresh = ConicMap(prob.problem)
        assert abs(stored.A_tensor - fresh.A_tensor).sum() == 0


def test_a_stored_follower_repair_run_reaches_its_first_step_without_cvxpy(tmp_path):
    """The promise for a stored variant (its problem classes are stored: they keep
    Problem 4's formulation).

    Measured (``bench.FIRST_STEP_CHILD``, warm store): ``paper-4.2-member`` under
    ``controller.variant=follower-repair`` reaches its first step with CVXPY
    imported (1.10 s CPU, against 0.63 s for the paper's variant with no CVXPY):
    ``variants/follower_repair.py`` imports ``claims.follower_repair`` ->
    ``claims.registry`` -> ``claims.chain`` -> ``certify.brackets``, which imports
    cvxpy at module level, although every map is a store hit.
    """
    import os
    import subprocess
    import sys

    from gfc_verify.bench import FIRST_STEP_CHILD

    env = {**os.environ, map_store.ENV_DIR: str(tmp_path)}
    cmd = [sys.executable, "-c", FIRST_STEP_CHILD, "run", "paper-4.2-member", "--set",
           "controller.variant=follower-repair", "--set", "controller.prune=off",
           "--steps", "2", "--no-plots", "--quiet", "--replicas", "1", "--out",
           str(tmp_path / "out")]
    seen = []
    for _ in range(2):
        out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True).stdout
        seen.append(next(line.split()[2] for line in out.splitlines()
                         if line.startswith("FIRST_STEP")))
    assert seen[1] == "False"


def _run_small_group(store_dir, out, *extra) -> int:
    import os

    from gfc_verify.cli import main

    previous = os.environ.get(map_store.ENV_DIR)
    os.environ[map_store.ENV_DIR] = str(store_dir)
    map_store.reset()
    compile_cache.clear()
    try:
        return main(["run", "tests/data/small_group.toml", "--steps", "6", "--no-plots",
                     "--quiet", "--replicas", "1", "--out", str(out), *extra])
    finally:
        os.environ[map_store.ENV_DIR] = previous if previous is not None else ""
        if previous is None:
            del os.environ[map_store.ENV_DIR]
        map_store.reset()
        compile_cache.clear()


def _forge(true_dir, other_dir) -> int:
    """Each entry of ``true_dir`` replaced by the entry of ``other_dir`` with its names, under
    its own key: a change the key did not see (as a closure constant or the map builder)."""
    forged = 0
    for a in sorted((true_dir / "maps").glob("*.npz")):
        with np.load(a) as z:
            sig = (tuple(z["param_names"]), tuple(z["variable_names"]), tuple(z["labels"]))
        for b in sorted((other_dir / "maps").glob("*.npz")):
            with np.load(b) as z:
                if (tuple(z["param_names"]), tuple(z["variable_names"]),
                        tuple(z["labels"])) == sig:
                    arrays = {k: z[k] for k in z.files}
                    arrays["key"] = np.array(a.stem)
                    with open(a, "wb") as f:
                        np.savez(f, **arrays)
                    forged += 1
                    break
    return forged


@pytest.mark.parametrize("refine", [
    True,
    pytest.param(False, marks=pytest.mark.xfail(
        strict=True, reason="with no model built, a forged entry under this key is never seen")),
], ids=["refine", "no-refine"])
def test_a_stale_entry_in_a_cli_run_gives_the_true_run(tmp_path, refine):
    """What a stale entry (one the key does not tell apart) does to ``gfc-verify run``.

    Measured on ``tests/data/small_group.toml``, 6 steps, both entries forged from a
    run with ``model.u_max=[1,1,1]``: with refinement the whole run is simulated on
    the wrong maps, then a claim check builds the model and ``StaleMapError``
    escapes as a traceback (exit 1, one entry deleted per run: the next run fails
    on the other); with ``--no-refine`` no model is built, the exit is 0 and the
    trace is the other run's (45 of 54 entries of ``u`` differ from the true run's,
    the inputs saturating at 1), with no warning.
    """
    import numpy.testing as npt

    true_dir, other_dir = tmp_path / "true", tmp_path / "other"
    assert _run_small_group(true_dir, tmp_path / "a") in (0, 1)
    assert _run_small_group(other_dir, tmp_path / "b", "--set", "model.u_max=[1.0,1.0,1.0]") \
        in (0, 1)
    assert _forge(true_dir, other_dir) == 2
    extra = () if refine else ("--no-refine",)
    assert _run_small_group(true_dir, tmp_path / "c", *extra) in (0, 1)
    with np.load(tmp_path / "a" / "trace.npz") as a, np.load(tmp_path / "c" / "trace.npz") as c:
        npt.assert_array_equal(a["u"], c["u"])


def test_an_entry_of_another_format_under_this_key_is_rebuilt(store):
    """A file under this key's name written by another FORMAT_VERSION (measured:
    rejected 1, deleted, the problem compiled with CVXPY and stored anew)."""
    key = _stored_key(_leader())
    path = store / f"{key}.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays["format"] = np.array(map_store.FORMAT_VERSION + 1)
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    map_store.reset()
    compile_cache.clear()
    rebuilt = _leader()
    assert not isinstance(rebuilt.problem, StoredProblem)
    assert map_store.stats()["rejected"] == 1 and not path.exists()


def test_a_cache_dir_that_is_a_file_only_counts_write_errors(tmp_path, monkeypatch):
    """``GFC_VERIFY_CACHE_DIR`` naming a regular file: the problem is built and solved from
    CVXPY, the failed write is counted (measured: write_errors 1, no exception)."""
    target = tmp_path / "a-file"
    target.write_text("x")
    monkeypatch.setenv(map_store.ENV_DIR, str(target))
    map_store.reset()
    compile_cache.clear()
    prob = _leader()
    compiled(prob.problem)
    assert map_store.stats()["write_errors"] == 1 and target.read_text() == "x"
    map_store.reset()
    compile_cache.clear()


def test_a_refused_scenario_writes_nothing_to_the_store(tmp_path, monkeypatch):
    """Bad input stops before any map is compiled: the store directory is not even created
    (measured for a missing ``version``, ``controller.N=0``, an unknown variant, prune with
    a variant, a non-finite and an out-of-range obstacle expression, bad --json/--out)."""
    from gfc_verify.cli import main

    monkeypatch.setenv(map_store.ENV_DIR, str(tmp_path / "store"))
    rc = main(["run", "paper-4.1-leader", "--steps", "2", "--no-plots", "--quiet",
               "--replicas", "1", "--out", str(tmp_path / "out"),
               "--set", 'obstacles[0].x="30+1/(t-0.2)"'])
    assert rc == 2 and not (tmp_path / "store").exists()


# --- claim discovery ---------------------------------------------------------------------


def _discover(tmp_path, **modules: str) -> tuple[str, ...]:
    for name, text in modules.items():
        (tmp_path / f"{name}.py").write_text(text)
    return tuple(d.name for d in claim_names._discover(tmp_path))


_REAL = 'PAPER_SPECS = (ClaimSpec(name="real_claim", scopes=("leaders",)),)\n'


def test_an_example_in_a_docstring_is_not_a_declaration(tmp_path):
    """A claim module whose docstring shows, at column 0, how a spec is written.

    Measured: ``claim_names._discover`` returns ``('example',)`` (the docstring's
    example), not ``('real_claim',)``; in ``gfc_verify/claims/`` the registry then
    refuses every import with "PAPER_SPECS ... differ from their source", and in a
    module with no PAPER_SPECS of its own (``spec.py`` documenting the form) every
    command fails on ``AttributeError: ... has no attribute 'PAPER_SPECS'``.
    """
    doc = ('"""A claim.\n\nDeclare it like this:\n\n'
           'PAPER_SPECS = (ClaimSpec(name="example", scopes=("leaders",)),)\n"""\n')
    assert _discover(tmp_path, newcomer=doc + _REAL) == ("real_claim",)


def test_a_multiline_string_in_a_spec_is_read(tmp_path):
    """A spec whose ``premise`` is a triple-quoted string continued at column 0.

    Measured: ``_statement`` ends the statement at the first line that is not
    indented, so valid Python is refused: ``RuntimeError: ...newcomer.py:
    PAPER_SPECS is not one statement: unterminated triple-quoted string literal``.
    """
    text = ('PAPER_SPECS = (ClaimSpec(name="real_claim", scopes=("leaders",), premise=\"\"\"'
            'none:\nevery row counts\"\"\"),)\n')
    assert _discover(tmp_path, newcomer=text) == ("real_claim",)


def test_a_non_literal_name_is_refused_with_file_and_line(tmp_path):
    """``name=NAME``: a RuntimeError naming the file and line (measured)."""
    with pytest.raises(RuntimeError, match=r"newcomer\.py line 2: name= of a paper spec must "
                                           "be a literal"):
        _discover(tmp_path, newcomer='NAME = "x"\n'
                                     'PAPER_SPECS = (ClaimSpec(name=NAME, scopes=("leaders",)),)\n')


def test_a_claim_in_a_subpackage_is_not_discovered(tmp_path):
    """Documented ("a module directly in gfc_verify/claims/"): a claim put in a
    subpackage is silently absent (measured: no error, no name)."""
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "__init__.py").write_text(_REAL)
    assert claim_names._discover(tmp_path) == ()


# --- the number scanner ------------------------------------------------------------------


def test_a_result_after_a_reference_and_a_comma_is_scanned():
    """``_REF_TAIL`` continues a reference over ``, <number>``.

    Measured: ``numbers(...)`` finds nothing in "the worst pair is UAV 4, 0.079 m
    inside", "agents 2 and 5, 0.3 m apart", "Table 2, 0.3"; only "0.079" in
    "... at UAV 4, 0.5".
    """
    assert [u.number for u in numbers("the worst pair is UAV 4, 0.079 m inside")] == ["0.079"]


def test_a_measured_integer_ratio_glued_to_its_x_is_scanned():
    """README.md line 207: "about 0.6x the size for about 15x the CPU of writing it".

    Measured: ``numbers`` finds "0" of ``0.6x`` (a decimal glued to ``x`` is cut
    at its point, so the line is flagged with the token "0"; README's ``0.67x``,
    ``1.37x``, ``1.56-2.05x`` are pending entries for "0", "1", "1.56-2"), but
    nothing of ``15x``, ``2x``, ``5m``, ``12s``, ``12ms`` or upper-case ``1E-3``:
    a measured integer with a glued unit escapes the scan.
    """
    assert "15" in [u.number for u in numbers("for about 15x the CPU of writing it")]


def test_a_parenthesised_decimal_is_scanned():
    """``_LABEL`` matches ``(3.5)`` and ``(0.079)`` as it matches ``(22.g)``.

    Measured: nothing found in "gap (3.5)", "(0.079)" or "failed solves (12)";
    the paper's labels are at most (59) with at most one decimal digit group,
    and none starts with ``0.``.
    """
    assert [u.number for u in numbers("the margin (0.079)")] == ["0.079"]


def test_output_shown_in_an_sh_block_is_scanned():
    """A documented rule (``sh`` blocks are commands) with a gap: the same output line
    is found in an untagged or ``console`` block, and not at all in an ``sh`` block
    after its ``$`` command (measured: ``[]`` against ``['-0.079']``).  No document
    does this today (every ``sh`` line with a decimal is a command)."""
    block = "```sh\n$ gfc-verify run paper-4.1-leader\ncollision_safety  violated  -0.079 m\n```\n"
    assert [u.number for u in numbers(block)] == ["-0.079"]


def test_the_formats_a_scanner_must_see():
    """Cheap attacks the scanner withstands (measured: each number found)."""
    for text, found in [("1,234 solves", "1,234"), ("~5 failures", "5"), ("≈5 failures", "5"),
                        ("5% of solves", "5"), ("**0.079** m", "0.079"),
                        ("| claim | 0.079 |", "0.079"), ("<b>0.079</b> m", "0.079"),
                        ("−0.079 m", "0.079"), ("12× faster", "12"), ("at k=14 the", "14")]:
        assert found in [u.number for u in numbers(text)], text


_DUP = '''
from gfc_verify.claims.cases import small_group
from gfc_verify.claims.spec import ClaimSpec


def _check(ctx, scope):
    raise AssertionError("never run")


PAPER_SPECS = (ClaimSpec(name="adv_dup", scopes=("leaders",), unit="m", premise="none: all",
                         check=_check, uncertifiable="not certifiable: scratch",
                         holds=small_group(scope="leaders")),)
'''


def test_a_claim_declared_twice_is_named_with_its_modules(tmp_path, monkeypatch):
    """Two modules declaring ``adv_dup`` (a newcomer copying a module to start theirs).

    Measured: the registry refuses, with ``RuntimeError: a paper claim is declared
    twice: [...]`` listing all 26 paper claim names sorted, so the reader must find
    the repeated one; neither the name nor the two modules are said.
    """
    import sys

    import gfc_verify.claims as claims_pkg
    from gfc_verify.claims import registry

    for name in ("adv_dup_a", "adv_dup_b"):
        (tmp_path / f"{name}.py").write_text(_DUP)
    real = claim_names._discover(claim_names._CLAIMS_DIR)
    monkeypatch.setattr(claims_pkg, "__path__", [*claims_pkg.__path__, str(tmp_path)])
    extra = claim_names._read(tmp_path / "adv_dup_a.py") + claim_names._read(
        tmp_path / "adv_dup_b.py")
    monkeypatch.setattr(claim_names, "_discover", lambda directory: real + extra)
    claim_names._tables.cache_clear()
    try:
        with pytest.raises(RuntimeError) as err:
            registry._discovered()
        message = str(err.value)
    finally:
        claim_names._tables.cache_clear()
        for name in ("adv_dup_a", "adv_dup_b"):
            sys.modules.pop(f"gfc_verify.claims.{name}", None)
    assert "adv_dup_a" in message and "adv_dup_b" in message and message.count(",") < 5


# --- background test builds --------------------------------------------------------------


def _kernel_files(root_pid: int) -> list[str]:
    """Connection files of the ipykernels descended from ``root_pid`` (read from /proc)."""
    import os

    parents, files = {}, {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = open(f"/proc/{entry}/stat").read()
            argv = open(f"/proc/{entry}/cmdline").read().split("\0")
        except OSError:
            continue
        parents[int(entry)] = int(stat.rsplit(")", 1)[1].split()[1])
        if "ipykernel_launcher" in argv and "-f" in argv:
            files[int(entry)] = argv[argv.index("-f") + 1]
    found = []
    for pid, path in files.items():
        p = pid
        while p > 1 and p != root_pid:
            p = parents.get(p, 1)
        if p == root_pid:
            found.append(path)
    return found


@pytest.mark.slow
def test_an_interrupted_lecture_build_leaves_no_temp_files(tmp_path):
    """Ctrl-C while the background lecture build runs its notebooks.

    Measured (``timeout -s INT 45 pytest -q tests/test_lectures.py``): no process
    survives and the ``gfc-tests-*`` directory is removed, but the connection files
    of the two running kernels (``/tmp/tmpXXXXXXXX.json``, 272 bytes, mode 0600) stay:
    ``stop_all`` SIGKILLs the build's process group, so ``lectures build`` never
    shuts its kernels down, and each kernel runs in a session of its own.
    """
    import os
    import signal
    import subprocess
    import sys
    import time

    repo = pathlib.Path(__file__).resolve().parents[2]
    proc = subprocess.Popen([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             "tests/test_lectures.py"], cwd=repo, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    files: list[str] = []
    deadline = time.monotonic() + 240
    while not files and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.5)
        files = _kernel_files(proc.pid)
    if not files:
        proc.kill()
        proc.wait()
        pytest.skip("no kernel was seen running")
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=120)
    time.sleep(3)
    left = [f for f in files if os.path.exists(f)]
    for f in left:  # this test's own leftovers
        os.unlink(f)
    assert not left
