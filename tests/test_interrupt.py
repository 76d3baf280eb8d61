"""Ctrl-C or SIGTERM during a command (the hostile-inputs issue, classes 7 and 1): one
line, exit status 130 or 143, and the earlier outputs as they were, no staging folder
left; never a KeyboardInterrupt traceback."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from tiers import slow
from wmrgen.cli._main import INTERRUPTED, TERMINATED

#: A run long enough (2e6 steps, ~6 s here) that the interrupt lands in its simulation;
#: every 100th point kept, so its files stay small.
LONG = 'name = "long"\n[time]\nt_end = 20000.0\n'
#: How long the run may take to start writing (its staging folder appears) [s].
STARTED = 60.0


@slow  # a process started and then interrupted
@pytest.mark.parametrize("number, status, said", [(signal.SIGINT, INTERRUPTED, "interrupted"),
                                                  (signal.SIGTERM, TERMINATED, "terminated")],
                         ids=["SIGINT", "SIGTERM"])
def test_a_stop_during_sim_is_one_line_and_changes_nothing(tmp_path, number, status, said):
    (tmp_path / "long.toml").write_text(LONG)
    process = subprocess.Popen([sys.executable, "-m", "wmrgen", "sim", "long.toml", "--out",
                                "out", "--every", "100"], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + STARTED  # the signal lands in the run, not the imports
    while not list(tmp_path.glob("out/.long.*.tmp")) and time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        time.sleep(0.02)
    process.send_signal(number)
    out, err = process.communicate(timeout=120)
    assert process.returncode == status, err
    assert "Traceback" not in err and err.strip().splitlines() == [
        f"wmrgen sim: {said}; earlier outputs are as they were"]
    out_folder = tmp_path / "out"
    assert not out_folder.exists() or not [p for p in out_folder.iterdir()
                                           if p.name.startswith(".")]  # no staging left
