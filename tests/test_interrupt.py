"""Ctrl-C during a command (the hostile-inputs issue, class 7): one line, exit status
130, and the earlier outputs as they were; never a KeyboardInterrupt traceback."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from tiers import slow
from wmrgen.cli._main import INTERRUPTED

#: A run long enough (2e6 steps, ~6 s here) that the interrupt lands in its simulation;
#: every 100th point kept, so its files stay small.
LONG = 'name = "long"\n[time]\nt_end = 20000.0\n'
#: Time for the interpreter to start and the run to begin [s].
STARTED = 1.5


@slow  # a process started and then interrupted
def test_ctrl_c_during_sim_is_one_line_and_changes_nothing(tmp_path):
    (tmp_path / "long.toml").write_text(LONG)
    process = subprocess.Popen([sys.executable, "-m", "wmrgen", "sim", "long.toml", "--out",
                                "out", "--every", "100"], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    time.sleep(STARTED)
    process.send_signal(signal.SIGINT)
    out, err = process.communicate(timeout=120)
    assert process.returncode == INTERRUPTED, err
    assert "Traceback" not in err and err.strip().splitlines() == [
        "wmrgen sim: interrupted; earlier outputs are as they were"]
    out_folder = tmp_path / "out"
    assert not out_folder.exists() or not [p for p in out_folder.iterdir()
                                           if p.name.startswith(".")]  # no staging left
