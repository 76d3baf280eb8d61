"""``wmrgen animate``: the frames (how many, which grid points), the robot's drawing
(body around the axle centre, point C r ahead along the heading), the GIF written
whole and alone, MP4 only with ffmpeg, and the errors.

The run is a short non-paper one (BFLBC without compensation on the circle, with
its offset r set to 0.5 m so that C and the axle centre differ), animated at a
low frame rate.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from wmrgen.cli import main
from wmrgen.errors import ArgumentError
from wmrgen.plots import (DEFAULT_FPS, animation_figure, figure_title, frame_indices,
                          render_animation)
from wmrgen.plots._animate import RobotScene, axle_centre
from wmrgen.scenario import load_scenario
from wmrgen.sim import read_run, simulate, write_run

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
T_END, FPS, OFFSET = 2.5, 4, 0.5
FRAMES = round(T_END * FPS)  # 10
RUN_FILES = {"trajectory.csv", "trajectory.npz", "metrics.json", "scenario.json"}
#: Geometry drawn from recorded doubles: only rounding separates it from the test's own.
GEOMETRY_ATOL = 1e-12


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    scenario = load_scenario(SCENARIOS / "circle_bflbc_r0.toml").with_values(
        {"time.t_end": T_END, "robot.r": OFFSET})
    folder = tmp_path_factory.mktemp("runs") / "circle_bflbc_r0"
    write_run(simulate(scenario), folder)
    return folder


@pytest.fixture
def run_copy(run_dir, tmp_path) -> Path:
    """A copy of the run this test may write into."""
    return Path(shutil.copytree(run_dir, tmp_path / run_dir.name))


def gif_frames(path: Path) -> tuple[int, int]:
    """(frames, delay of the first [ms]) of a GIF, checked to be one."""
    with Image.open(path) as image:
        assert image.format == "GIF"
        return image.n_frames, image.info["duration"]


# ------------------------------------------------------------------ frames

@pytest.mark.parametrize("t_end, fps, speed, duration, expected", [
    (40.0, 20, 1.0, None, 800), (40.0, 20, 2.0, None, 400), (40.0, 10, 1.0, 5.0, 50),
    (2.5, 4, 1.0, None, 10), (0.0, 20, 1.0, None, 1),
])
def test_frames_sample_the_run_at_the_frame_rate(t_end, fps, speed, duration, expected):
    t = np.linspace(0.0, t_end, int(t_end * 100) + 1)
    frames = frame_indices(t, fps, speed, duration)
    assert len(frames) == expected
    assert frames[0] == 0 and frames[-1] == len(t) - 1  # from the start to the end
    assert np.all(np.diff(frames) >= 0)


def test_a_frame_shows_the_last_grid_point_at_or_before_its_time():
    t = np.arange(0.0, 10.01, 0.5)  # 0.5 s grid; a 4 fps animation asks for every 0.25 s
    frames = frame_indices(t, 4)
    times = np.linspace(0.0, 10.0, 40)
    assert np.all(t[frames] <= times + 1e-12) and np.all(times - t[frames] < 0.5)


@pytest.mark.parametrize("fps, speed, duration, argument", [
    (0, 1.0, None, "fps"), (float("inf"), 1.0, None, "fps"), ("20", 1.0, None, "fps"),
    (20, -1.0, None, "speed"), (20, 0.0, None, "speed"), (20, float("inf"), None, "speed"),
    (20, 1.0, float("nan"), "duration"), (20, 1.0, float("inf"), "duration"),
])
def test_frame_rate_speed_and_duration_are_finite_positive_numbers(fps, speed, duration,
                                                                   argument):
    """The one rule of the three (the command shows it under its option): an infinite
    duration or speed no longer overflows or gives one frame."""
    t = np.linspace(0.0, 4.0, 401)
    with pytest.raises(ArgumentError, match=rf"^frame_indices: {argument} must be a positive "
                                            r"number, got ") as caught:
        frame_indices(t, fps, speed, duration)
    assert caught.value.argument == argument


# ------------------------------------------------------------------ drawing

def test_the_body_sits_on_the_axle_centre_r_behind_point_c(run_dir):
    run = read_run(run_dir)
    assert run.offset == OFFSET  # robot.r from scenario.json
    s = run.signals
    scene = RobotScene(s, run.offset, figure_title(run))
    for i in (0, len(s["t"]) // 2, len(s["t"]) - 1):
        scene.show(i)
        heading = np.array([np.cos(s["theta"][i]), np.sin(s["theta"][i])])
        c = np.array([s["x"][i], s["y"][i]])
        axle = c - OFFSET * heading
        np.testing.assert_allclose(np.array(axle_centre(s, OFFSET))[:, i], axle,
                                   atol=GEOMETRY_ATOL)
        link = np.column_stack(scene.link.get_data())
        np.testing.assert_allclose(link, [axle, c], atol=GEOMETRY_ATOL)
        np.testing.assert_allclose(np.column_stack(scene.point_c.get_data()), [c],
                                   atol=GEOMETRY_ATOL)
        # the body's nose points along the heading from the axle centre
        body = scene.body.get_xy()
        nose = body[0] - axle
        assert np.dot(nose, heading) > 0.99 * np.linalg.norm(nose)
        reference = np.column_stack(scene.reference_point.get_data())
        np.testing.assert_array_equal(reference, [[s["x_d"][i], s["y_d"][i]]])
        # both trails up to this grid point
        np.testing.assert_array_equal(scene.robot_trail.get_xdata(), s["x"][:i + 1])
        np.testing.assert_array_equal(scene.reference_trail.get_ydata(), s["y_d"][:i + 1])


def test_without_an_offset_the_axle_centre_is_point_c(run_dir):
    s = read_run(run_dir).signals
    np.testing.assert_array_equal(np.array(axle_centre(s, 0.0)), np.array([s["x"], s["y"]]))


def test_a_frame_is_a_plain_figure_outside_pyplot(run_dir):
    fig = animation_figure(read_run(run_dir).signals, offset=OFFSET)
    assert fig.canvas.manager is None
    assert fig.axes[0].get_aspect() == 1.0


# ------------------------------------------------------------------ files

def test_animate_writes_a_gif_of_the_expected_frames_into_the_run_folder(run_copy, capsys):
    assert main(["animate", str(run_copy), "--fps", str(FPS)]) == 0
    gif = run_copy / "animation.gif"
    assert gif_frames(gif) == (FRAMES, 1000 // FPS)
    assert {p.name for p in run_copy.iterdir()} == RUN_FILES | {"animation.gif"}  # no leftovers
    out = capsys.readouterr().out
    assert f"wrote {gif}: {FRAMES} frames at {FPS} fps" in out


@pytest.mark.parametrize("options, frames", [(["--speed", "2"], FRAMES // 2),
                                             (["--duration", "1"], FPS)])
def test_speed_and_duration_set_the_length(run_dir, tmp_path, options, frames):
    out = tmp_path / "anim" / "a.gif"
    assert main(["animate", str(run_dir), "--fps", str(FPS), "--out", str(out), *options]) == 0
    assert gif_frames(out)[0] == frames
    assert [p.name for p in out.parent.iterdir()] == ["a.gif"]


def test_a_failed_render_leaves_the_earlier_file_and_no_temporary(run_dir, tmp_path):
    out = tmp_path / "a.gif"
    out.write_bytes(b"the earlier animation")
    calls = []

    def progress(n):
        calls.append(n)
        if len(calls) == 3:
            raise KeyboardInterrupt  # as a user stopping it

    with pytest.raises(KeyboardInterrupt):
        render_animation(read_run(run_dir).signals, out, FPS, progress=progress)
    assert out.read_bytes() == b"the earlier animation"
    assert [p.name for p in tmp_path.iterdir()] == ["a.gif"]


def test_progress_is_reported_once_a_frame(run_dir, tmp_path):
    calls = []
    render_animation(read_run(run_dir).signals, tmp_path / "a.gif", FPS, progress=calls.append)
    assert calls == [1] * FRAMES


def test_mp4_without_ffmpeg_is_a_clear_error(run_dir, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PATH", str(tmp_path / "no-tools"))
    out = tmp_path / "out" / "a.mp4"
    assert main(["animate", str(run_dir), "--fps", str(FPS), "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"wmrgen: error: {out}: writing MP4 needs ffmpeg on PATH")
    assert ".gif" in err and err.count("\n") == 1
    assert not out.exists() and not out.parent.exists()


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg is not on PATH")
def test_mp4_with_ffmpeg(run_dir, tmp_path):
    out = tmp_path / "a.mp4"
    assert main(["animate", str(run_dir), "--fps", str(FPS), "--out", str(out)]) == 0
    assert out.read_bytes()[4:8] == b"ftyp"  # an MP4 container
    assert [p.name for p in tmp_path.iterdir()] == ["a.mp4"]


@pytest.mark.parametrize("options, code, message", [
    (["--out", "x.avi"], 1, "cannot write .avi: give a .gif or .mp4 file"),
    (["--fps", "60"], 1, "a GIF plays at most 50 frames per second"),
    # changed on purpose: the library's rule, said under the option (one wording for all three)
    (["--fps", "0"], 2, "wmrgen animate: error: --fps must be a positive number, got 0"),
    (["--speed", "-1"], 2, "--speed must be a positive number"),
    (["--speed", "0"], 2, "--speed must be a positive number, got 0.0"),
    (["--duration", "nan"], 2, "--duration must be a positive number"),
], ids=["format", "gif-fps", "fps", "speed", "speed-zero", "duration"])
def test_bad_options_are_clear_errors(run_dir, tmp_path, monkeypatch, capsys, options, code,
                                      message):
    monkeypatch.chdir(tmp_path)
    assert main(["animate", str(run_dir), *options]) == code
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (run_dir / "animation.gif").exists() and list(tmp_path.iterdir()) == []


def test_the_command_defaults_to_the_library_frame_rate():
    from wmrgen.cli import parser

    args = parser().parse_args(["animate", "somewhere"])
    assert (args.fps, args.speed, args.duration, args.out) == (DEFAULT_FPS, None, None, None)


def test_speed_and_duration_exclude_each_other(run_dir, capsys):
    with pytest.raises(SystemExit) as stop:
        main(["animate", str(run_dir), "--speed", "2", "--duration", "3"])
    assert stop.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err


def test_a_missing_run_is_one_line_naming_its_trajectory(tmp_path, capsys):
    assert main(["animate", str(tmp_path / "nothing")]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"wmrgen: error: {tmp_path / 'nothing' / 'trajectory.npz'}: ")
    assert err.count("\n") == 1 and not (tmp_path / "nothing").exists()
