"""tests/background.py: the suite's background builds report what a foreground run would."""

from __future__ import annotations

import sys

from tests import background


def test_a_child_reports_its_status_output_and_own_cpu():
    done = background.run_child([sys.executable, "-c",
                                 "import sys; sum(range(3 * 10**6)); print('out'); "
                                 "print('err', file=sys.stderr); sys.exit(3)"])
    assert (done.returncode, done.stdout, done.stderr) == (3, "out\n", "err\n")
    assert done.cpu > 0


def test_a_job_no_selected_test_needs_is_not_started_and_runs_when_asked():
    calls = []

    @background.job("no_test_uses_this_fixture")
    def _probe(directory):
        calls.append(directory)
        return directory.is_dir()

    try:
        background.start_needed({"some_other_fixture"})
        assert calls == []
        assert background.result(_probe) is True and len(calls) == 1
    finally:
        background._JOBS.pop("_probe")
