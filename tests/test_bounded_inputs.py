"""Sizes and rates checked from the arguments before anything is read or allocated (the
hostile-inputs issue, class 4): scenario files only when regular and of a page's size,
an animation's frame count before its frames."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from wmrgen.cli import main
from wmrgen.errors import AnimationError
from wmrgen.plots import frame_indices
from wmrgen.plots._animate import MAX_FRAMES
from wmrgen.scenario import ScenarioError, load_scenario
from wmrgen.scenario._load import MAX_FILE_BYTES


def test_a_device_is_refused_before_a_byte_is_read():
    with pytest.raises(ScenarioError, match="^/dev/zero: not a regular file"):
        load_scenario("/dev/zero")


def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path):
    fifo = tmp_path / "s.toml"
    os.mkfifo(fifo)
    with pytest.raises(ScenarioError, match="not a regular file"):
        load_scenario(fifo)  # would block forever on a plain open()


def test_a_file_larger_than_a_scenario_is_refused(tmp_path, capsys):
    big = tmp_path / "big.toml"
    with big.open("wb") as handle:
        handle.truncate(MAX_FILE_BYTES + 1)  # sparse: no disk used
    assert main(["sim", str(big), "--out", str(tmp_path / "out")]) == 1
    err = capsys.readouterr().err
    assert f"{big}: {MAX_FILE_BYTES + 1} bytes, more than a scenario file holds" in err
    assert err.count("\n") == 1


@pytest.mark.parametrize("arguments", [{"duration": 2e7}, {"speed": 1e-12}, {"fps": 1e300,
                                                                            "duration": 1e300}])
def test_too_many_frames_are_refused_before_they_are_made(arguments):
    t = np.linspace(0.0, 40.0, 4001)
    with pytest.raises(AnimationError, match=rf"is more than {MAX_FRAMES}; play it faster"):
        frame_indices(t, arguments.pop("fps", 20), **arguments)


def test_the_animate_command_says_so_in_one_line(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["sim", str(Path(__file__).resolve().parents[1] / "scenarios" /
                             "circle_proposed.toml"), "--set", "time.t_end=1.0", "--name", "run",
                 "--out", str(tmp_path)]) == 0
    capsys.readouterr()
    assert main(["animate", str(run), "--duration", "2e7", "--out", str(tmp_path / "a.gif")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1 and "frames" in err
    assert not (tmp_path / "a.gif").exists()


@pytest.mark.parametrize("bound", ["1e200", "1e308"])
def test_a_box_beyond_what_the_search_can_evaluate_is_named(tmp_path, capsys, bound):
    """--box e_D=-1e200:1e200 printed 144 lines of CasADi warnings and exited 0;
    -1e308:1e308 ended in an OverflowError traceback."""
    from wmrgen.verify._verify import MAX_BOUND

    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed.toml"
    assert main(["verify", str(scenario), "--box", f"e_D=-{bound}:{bound}", "--out",
                 str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert f"--box 'e_D=-{bound}:{bound}': bounds of magnitude at most {MAX_BOUND:g}" in err
    assert "Traceback" not in err and not (tmp_path / "verify.json").exists()


def test_a_sweep_the_disk_cannot_hold_is_refused_before_its_first_run(tmp_path, monkeypatch):
    import shutil as shutil_module

    import wmrgen
    from wmrgen.errors import OutputError

    usage = shutil_module.disk_usage(tmp_path)
    monkeypatch.setattr(shutil_module, "disk_usage",
                        lambda path: usage._replace(free=10_000))  # 10 kB left
    ran = []
    monkeypatch.setattr("wmrgen.sim._sweep.ordered", lambda *a: ran.append(a) or iter(()))
    with pytest.raises(OutputError, match=r"the sweep needs about .* GB and 1e-05 GB are free; "
                                          r"run fewer runs"):
        wmrgen.sweep(wmrgen.Scenario(), vary={"gains.kD": (2.0, 4.0)}, n=1000, out=tmp_path)
    assert ran == [] and list(tmp_path.iterdir()) == []


def test_a_sweep_whose_files_fail_to_close_leaves_no_staging(tmp_path, monkeypatch):
    import wmrgen
    from wmrgen.sim import _sweep_files

    def full(self):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(_sweep_files.RunsWriter, "close", full)
    with pytest.raises(OSError, match="No space left"):
        wmrgen.sweep(wmrgen.Scenario(values={"time.t_end": 2.0}), vary={"gains.kD": (2.0, 4.0)},
                     n=8, out=tmp_path)
    assert list(tmp_path.iterdir()) == []  # no .name-sweep.PID.tmp filling the disk


#: A description of 1 MB: matplotlib took minutes to lay it out as a title and legend.
LONG_DESCRIPTION = "a long description " * 55_000


def _drawn_texts(figure) -> list[str]:
    return [text.get_text() for text in figure.findobj(lambda a: hasattr(a, "get_text"))]


def test_long_text_from_a_file_is_shortened_where_it_is_drawn(tmp_path):
    """Every figure of a run, and the comparison of two, shows at most DRAWN_CHARS of the
    description (wrapped lines, an ellipsis at the end), not the megabyte."""
    import wmrgen
    from wmrgen.plots import compare_figures
    from wmrgen.plots._style import DRAWN_CHARS
    from wmrgen.sim import read_run, write_run

    file = tmp_path / "long.toml"
    file.write_text(f'name = "long"\ndescription = "{LONG_DESCRIPTION}"\n[time]\nt_end = 0.5\n')
    folder = tmp_path / "long"
    write_run(wmrgen.simulate(load_scenario(file)), folder)
    figures = [*wmrgen.load_run(folder).plot().values(),
               *compare_figures([read_run(folder), read_run(folder)]).values()]
    for figure in figures:
        texts = _drawn_texts(figure)
        longest = max(len(t.replace("\n", "")) for t in texts)
        assert longest <= DRAWN_CHARS + 100, longest  # + the law, mode and name before it
        assert any("\u2026" in t for t in texts)


#: More runs than any disk or memory here holds (each run keeps a few dozen values).
TOO_MANY_RUNS = 10**12


def test_a_sweep_too_large_for_the_disk_is_refused_from_its_count(tmp_path, capsys):
    """Before, the sweep drew and checked every one of the 1e12 runs' values before it
    looked at the disk (hours at full CPU)."""
    scenario = Path(__file__).resolve().parents[1] / "scenarios" / "circle_proposed.toml"
    assert main(["sweep", str(scenario), "--vary", "gains.kD=1:2", "--n", str(TOO_MANY_RUNS),
                 "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the sweep needs about" in err[0] and "GB are free" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_a_sweep_kept_in_memory_is_refused_when_the_memory_cannot_hold_it():
    import wmrgen
    from wmrgen.errors import OutputError

    with pytest.raises(OutputError, match="GB of results in memory .* GB are available"):
        wmrgen.sweep(wmrgen.Scenario(), vary={"gains.kD": (1.0, 2.0)}, n=TOO_MANY_RUNS)
