"""The ``gfc-verify`` command line: reports, exit codes, error messages, presets.

Runs are short (``--steps`` 2-12) and, except in one test, skip the figures.
Most tests call :func:`gfc_verify.cli.main` in-process; one runs the installed
console script in a subprocess with no terminal attached.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gfc_verify.claims import CLAIMS, VERDICTS
from gfc_verify.cli import main
from gfc_verify.plots import FIGURE_FILES
from gfc_verify.report import REQUIRED_KEYS
from gfc_verify.scenario import load_preset, load_scenario, loads_scenario
from gfc_verify.trace import Trace

DATA = Path(__file__).parent / "data"
TWO = DATA / "two_leaders.toml"
RAMMED = DATA / "rammed_leader.toml"
PRESET = "paper-4.1-leader"
CLAIM_FIELDS = ("claim", "scope", "holds", "verdict", "worst_margin", "where", "violations",
                "tolerance")


def _no_constant(name: str):
    raise ValueError(f"non-strict JSON constant {name}")


def strict_json(path: Path) -> dict:
    """Parse ``path``, refusing NaN, Infinity and -Infinity."""
    return json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)


@pytest.fixture(scope="module")
def two_leaders(tmp_path_factory):
    """One quiet 10-step run of the two-leader fixture: (exit code, out dir, stdout, stderr)."""
    out = tmp_path_factory.mktemp("two_leaders")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = main(["run", str(TWO), "--steps", "10", "--out", str(out),
                     "--json", str(out / "r.json"), "--quiet", "--no-plots"])
    return code, out, stdout.getvalue(), stderr.getvalue()


# --- a completed run --------------------------------------------------------------


def test_quiet_run_exits_0_writes_both_reports_and_prints_nothing(two_leaders):
    code, out, stdout, stderr = two_leaders
    assert (stdout, stderr) == ("", "")
    assert code == 0
    assert (out / "report.json").is_file()
    assert (out / "r.json").is_file()


@pytest.mark.parametrize("name", ["report.json", "r.json"])
def test_reports_are_strict_json_with_every_required_key(two_leaders, name):
    out = two_leaders[1]
    report = strict_json(out / name)
    assert set(REQUIRED_KEYS) <= set(report)
    assert report["scenario"]["name"] == "two-leaders"
    assert report["terminal"]
    assert report["solver"]["status_counts"]
    assert sum(report["solver"]["status_counts"].values()) == 10 * 2  # K steps x 2 leaders


def test_json_copy_is_the_same_report(two_leaders):
    out = two_leaders[1]
    assert strict_json(out / "r.json") == strict_json(out / "report.json")


def test_every_claim_appears_once_with_its_fields(two_leaders):
    out = two_leaders[1]
    claims = strict_json(out / "report.json")["claims"]
    assert [c["claim"] for c in claims] == list(CLAIMS)
    for c in claims:
        missing = [f for f in CLAIM_FIELDS if f not in c]
        assert not missing, (c["claim"], missing)
        assert c["scope"] == "leaders"
        assert c["verdict"] in VERDICTS
        assert c["holds"] == (c["verdict"] != "violated")
        assert isinstance(c["violations"], int) and c["violations"] >= 0
        assert isinstance(c["where"], dict)
        assert c["worst_margin"] is None or isinstance(c["worst_margin"], float)


def test_metrics_hold_the_paper_quantities(two_leaders):
    out = two_leaders[1]
    metrics = strict_json(out / "report.json")["metrics"]
    for key in ("d_ij_min", "d_obs_min", "t_formation", "t_tracking"):
        assert key in metrics
    # two leaders and one obstacle: both minima exist and are located
    assert metrics["d_ij_min"]["value"] > 0
    assert set(metrics["d_ij_min"]["where"]) == {"k", "i", "j"}
    assert metrics["d_obs_min"]["where"]["obstacle"] == "pillar"


def test_trace_is_saved_and_loads(two_leaders):
    out = two_leaders[1]
    report = strict_json(out / "report.json")
    assert Path(report["files"]["trace"]) == out / "trace.npz"
    assert report["files"]["figures"] == []
    trace = Trace.load(out / "trace.npz")
    assert trace.n_steps == 10
    assert sorted(trace.agent_ids.tolist()) == [1, 2]
    assert trace.z.shape == (11, 2, 6)


def test_unmodified_run_is_not_marked_modified(two_leaders):
    out = two_leaders[1]
    scenario = strict_json(out / "report.json")["scenario"]
    assert scenario["modified"] is False
    assert scenario["overrides"] == []


def test_table_lists_every_claim_and_the_metrics(tmp_path, capsys):
    code = main(["run", str(TWO), "--steps", "8", "--out", str(tmp_path), "--no-plots"])
    captured = capsys.readouterr()
    assert code == 0
    assert "Traceback" not in captured.err
    assert "scenario: two-leaders" in captured.out
    assert "MODIFIED" not in captured.out
    for name in CLAIMS:
        assert name in captured.out
    for word in ("d_ij_min", "d_obs_min", "t_formation", "t_tracking"):
        assert word in captured.out


def test_figures_are_written_as_png(tmp_path):
    assert main(["run", str(TWO), "--steps", "8", "--out", str(tmp_path), "--quiet"]) == 0
    report = strict_json(tmp_path / "report.json")
    assert [Path(f).name for f in report["files"]["figures"]] == list(FIGURE_FILES)
    for name in FIGURE_FILES:
        data = (tmp_path / name).read_bytes()
        assert data.startswith(b"\x89PNG\r\n\x1a\n"), name


# --- exit codes --------------------------------------------------------------------


@pytest.mark.parametrize(("strict", "expected"), [(True, 1), (False, 0)])
def test_strict_exits_1_only_when_a_claim_is_violated(tmp_path, strict, expected):
    args = ["run", str(RAMMED), "--steps", "20", "--out", str(tmp_path), "--quiet",
            "--no-plots"]
    assert main(args + (["--strict"] if strict else [])) == expected
    claims = {c["claim"]: c for c in strict_json(tmp_path / "report.json")["claims"]}
    assert claims["obstacle_safety"]["verdict"] == "violated"
    assert claims["obstacle_safety"]["where"]["obstacle"] == "ram"


def test_strict_ignores_within_precision_and_not_checked(tmp_path):
    # one leader near its fixed point, no obstacle: no claim is violated, some are
    # within precision or have nothing to check; neither is a --strict failure
    args = ["run", str(DATA / "one_leader.toml"), "--steps", "8", "--out", str(tmp_path),
            "--quiet", "--no-plots", "--strict"]
    assert main(args) == 0
    verdicts = {c["verdict"] for c in strict_json(tmp_path / "report.json")["claims"]}
    assert "violated" not in verdicts
    assert "not_checked" in verdicts


# --- overrides ---------------------------------------------------------------------


def test_set_override_is_recorded_and_marked(tmp_path, capsys):
    code = main(["run", str(TWO), "--steps", "8", "--out", str(tmp_path), "--no-plots",
                 "--set", "controller.vo_steps=2"])
    captured = capsys.readouterr()
    assert code == 0
    scenario = strict_json(tmp_path / "report.json")["scenario"]
    assert scenario["modified"] is True
    assert scenario["overrides"] == ["controller.vo_steps=2"]
    assert loads_scenario(scenario["toml"]).controller.vo_steps == 2
    header = captured.out.splitlines()[0]
    assert "MODIFIED" in header
    assert "controller.vo_steps=2" in header


# --- bad input ---------------------------------------------------------------------

UNKNOWN_KEY = TWO.read_text(encoding="utf-8").replace(
    "tau_v = 3.0\n", "tau_v = 3.0\nbogus = 1\n", 1
)


def _bad_cases(tmp: Path) -> dict[str, tuple[list[str], list[str]]]:
    """name -> (argv, substrings the error message must contain)."""
    (tmp / "syntax.toml").write_text('version = 1\nname = "unterminated\n', encoding="utf-8")
    (tmp / "unknown_key.toml").write_text(UNKNOWN_KEY, encoding="utf-8")
    (tmp / "a_file").write_text("not a directory\n", encoding="utf-8")
    (tmp / "a_dir").mkdir()
    out = ["--out", str(tmp / "out"), "--quiet", "--no-plots"]
    return {
        "missing file": (["run", str(tmp / "nosuch.toml"), *out],
                         ["nosuch.toml", "no such file"]),
        "toml syntax": (["run", str(tmp / "syntax.toml"), *out],
                        ["syntax.toml", "TOML syntax error", "line 2"]),
        "unknown key": (["run", str(tmp / "unknown_key.toml"), *out],
                        ["unknown_key.toml", "model.bogus", "unknown key"]),
        "set N=0": (["run", str(TWO), "--set", "controller.N=0", *out],
                    ["two_leaders.toml", "controller.N", "--set controller.N=0"]),
        "set unknown table": (["run", str(TWO), "--set", "nosuch.key=1", *out],
                              ["two_leaders.toml", "--set nosuch.key", "nosuch"]),
        "set without value": (["run", str(TWO), "--set", "controller.vo_steps", *out],
                              ["two_leaders.toml", "controller.vo_steps", "KEY=VALUE"]),
        "steps 0": (["run", str(TWO), "--steps", "0", *out], ["--steps", "0"]),
        "out is a file": (["run", str(TWO), "--steps", "2", "--out", str(tmp / "a_file"),
                           "--quiet", "--no-plots"],
                          ["a_file", "output directory", "cannot be created"]),
        "json is a directory": (["run", str(TWO), "--steps", "2", "--json", str(tmp / "a_dir"),
                                 *out],
                                ["--json", "a_dir", "cannot write"]),
        "show unknown preset": (["scenarios", "show", "no-such-preset"],
                                ["no-such-preset", "no such preset", PRESET]),
        "export unknown preset": (["scenarios", "export", "paper-4.1-leaderr"],
                                  ["paper-4.1-leaderr", "did you mean", PRESET]),
    }


BAD_CASES = (
    "missing file", "toml syntax", "unknown key", "set N=0", "set unknown table",
    "set without value", "steps 0", "out is a file", "json is a directory",
    "show unknown preset", "export unknown preset",
)


def test_bad_cases_are_all_parametrised(tmp_path):
    assert set(_bad_cases(tmp_path)) == set(BAD_CASES)


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_exits_2_with_one_paragraph_and_no_traceback(tmp_path, capsys, case):
    argv, needles = _bad_cases(tmp_path)[case]
    code = main(argv)
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip()
    assert "Traceback" not in captured.err
    assert err.startswith("gfc-verify: error: ")
    assert "\n" not in err, err  # one paragraph
    for needle in needles:
        assert needle in err, (needle, err)
    assert captured.out == ""
    if case not in ("out is a file", "json is a directory"):
        # rejected before anything was written
        assert not (tmp_path / "out").exists()
    assert (tmp_path / "a_file").is_file()


@pytest.mark.parametrize("argv", [["run", str(TWO), "--steps", "ten"], ["run"], []])
def test_malformed_command_lines_exit_2_through_argparse(capsys, argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert "error" in err and "Traceback" not in err


def test_steps_beyond_the_file_are_validated_like_the_file(tmp_path, capsys):
    # the obstacle's expression is finite on the file's own grid (steps = 10) but not
    # for t >= 5 s, which a 26-step run reaches through its horizon
    text = TWO.read_text(encoding="utf-8").replace("steps = 30", "steps = 10")
    text = text.replace("x = 5\n", 'x = "5 + sqrt(5 - t)"\n')
    path = tmp_path / "short_lived.toml"
    path.write_text(text, encoding="utf-8")
    out = ["--out", str(tmp_path / "out"), "--quiet", "--no-plots"]
    assert main(["run", str(path), "--steps", "10", *out]) == 0
    capsys.readouterr()
    code = main(["run", str(path), "--steps", "26", *out])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert "Traceback" not in err and "\n" not in err
    for needle in ("short_lived.toml", "obstacles[0].x", "not finite", "--steps 26"):
        assert needle in err, (needle, err)


# --- presets -----------------------------------------------------------------------


def test_scenarios_list_names_the_preset(capsys):
    assert main(["scenarios", "list"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert PRESET in names


def test_scenarios_show_prints_the_preset_toml(capsys):
    assert main(["scenarios", "show", PRESET]) == 0
    text = capsys.readouterr().out
    assert text.lstrip().startswith("#")  # the shipped file, with its comments
    assert loads_scenario(text, "shown") == load_preset(PRESET)


def test_scenarios_export_round_trips_through_a_file(tmp_path, capsys):
    assert main(["scenarios", "export", PRESET]) == 0
    path = tmp_path / "exported.toml"
    path.write_text(capsys.readouterr().out, encoding="utf-8")
    assert load_scenario(path) == load_preset(PRESET)


# --- the installed console script, with no terminal ---------------------------------


def _console_script() -> list[str]:
    beside = Path(sys.executable).parent / "gfc-verify"
    if beside.is_file():
        return [str(beside)]
    found = shutil.which("gfc-verify")
    return [found] if found else [sys.executable, "-m", "gfc_verify.cli"]


def test_console_script_runs_without_a_terminal(tmp_path):
    env = {**os.environ, "CI": "true"}
    env.pop("COLUMNS", None)
    proc = subprocess.run(
        [*_console_script(), "run", str(TWO), "--steps", "8", "--out", str(tmp_path / "out"),
         "--no-plots"],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env, cwd=tmp_path,
        timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    assert "scenario: two-leaders" in proc.stdout
    for name in CLAIMS:
        assert name in proc.stdout
    report = strict_json(tmp_path / "out" / "report.json")
    assert set(REQUIRED_KEYS) <= set(report)
