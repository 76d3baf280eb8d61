"""An animation of a run: the robot as an oriented body, its heading, point C and the
reference point, with both trails, written as GIF (matplotlib's PillowWriter,
pure Python) or MP4 (FFMpegWriter, when ffmpeg is on PATH), or for a notebook as
HTML with matplotlib's JavaScript player and the frames inside (no ffmpeg).

The recorded x, y are point C, the point the controller steers, ``r`` ahead of
the wheel axle along the heading: the body is drawn around the axle centre
(x - r cos theta, y - r sin theta), with a link out to C. Frames are the run
sampled at the animation's frame rate: a 40 s run at 20 frames per second
and ``speed`` 1 (real time) is 800 frames; ``speed`` 2 plays it in 20 s (400
frames), ``duration`` sets the length of the animation instead. Each frame
shows the last recorded grid point at or before its time (a run saved with a
coarse ``--every`` may show one point in consecutive frames; a GIF stores such
identical frames once, with their delays added). The file is
rendered under a temporary name in its own folder and renamed into place, so
a failed or interrupted render leaves an earlier file untouched.
"""

from __future__ import annotations

import base64
import io
import os
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
from matplotlib.animation import FFMpegWriter, HTMLWriter, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon
from PIL import Image

from .._arguments import positive_number
from .._io import FILE_MODE
from ..errors import AnimationError
from ._figures import Run
from ._style import (OKABE_ITO, REFERENCE_COLOR, axis_label, color, fit_title, new_figure,
                     signal_table)

DEFAULT_FPS = 20
#: Figure size [in] and resolution of an animation: 384 x 384 pixels, a GIF of under
#: 1 MB for a 40 s run at 20 frames per second.
ANIMATION_SIZE = (4.8, 4.8)
ANIMATION_DPI = 80
#: GIF frame delays are whole hundredths of a second, and viewers slow delays under
#: 0.02 s down: a GIF plays at most 50 frames per second.
GIF_MAX_FPS = 50
#: Frames a GIF may hold: they are kept in memory until it is written (at ANIMATION_SIZE
#: and ANIMATION_DPI 150 kB each, twice that while Pillow writes them: 600 MB at most);
#: 100 s at 20 frames per second.
GIF_MAX_FRAMES = 2000
#: Colours of a GIF's one palette (the figure has a few colours and their blends).
GIF_COLORS = 128
#: Font size of an animation's title [pt].
TITLE_POINTS = 9
#: Body length of the robot as a fraction of the view's larger side.
BODY_FRACTION = 0.06
#: Margin around the paths, as a fraction of the view.
MARGIN = 0.08
#: The body in its own frame (x along the heading), in body lengths from the axle
#: centre: a wedge pointing along the heading, and the two wheels on the axle.
BODY = np.array([[0.75, 0.0], [-0.35, 0.42], [-0.35, -0.42]])
WHEELS = np.array([[-0.2, 0.5], [0.2, 0.5], [np.nan, np.nan], [-0.2, -0.5], [0.2, -0.5]])
FORMATS = (".gif", ".mp4")
#: Frames of any animation at most (an MP4's, streamed to ffmpeg: an hour at 25 frames
#: per second); a GIF's and a notebook's are fewer, below.
MAX_FRAMES = 90_000
#: Frames of an animation shown in a notebook at most (each a PNG of ~10-30 kB inside
#: the notebook's HTML: 20 s at 20 frames per second, a few MB).
HTML_MAX_FRAMES = 400


def frame_indices(t: np.ndarray, fps: float, speed: float = 1.0,
                  duration: float | None = None, most: int = MAX_FRAMES) -> np.ndarray:
    """The grid point each frame shows: ``duration`` seconds of animation (default: the
    run's time span over ``speed``) at ``fps`` frames per second, spread evenly over
    the run from its first grid point to its last. Each of ``fps``, ``speed`` and
    ``duration`` must be a finite number > 0 (ArgumentError); more than ``most`` frames
    is an AnimationError, said before any frame is made."""
    fps = positive_number(fps, "fps", "frame_indices")
    if duration is None:
        duration = float(t[-1] - t[0]) / positive_number(speed, "speed", "frame_indices")
    else:
        duration = positive_number(duration, "duration", "frame_indices")
    frames = duration * fps
    if not frames <= most:  # an overflow to inf included
        raise AnimationError(f"{frames:.3g} frames ({duration:.3g} s at {fps:g} frames per "
                             f"second) is more than {most}; play it faster (speed), shorter "
                             "(duration) or at fewer frames per second (fps)")
    n = max(1, round(frames))
    times = np.linspace(t[0], t[-1], n)
    return np.clip(np.searchsorted(t, times, side="right") - 1, 0, len(t) - 1)


def axle_centre(run: Run, offset: float) -> tuple[np.ndarray, np.ndarray]:
    """The wheel-axle centre: point C moved back by the offset ``r`` along the heading."""
    return (run["x"] - offset * np.cos(run["theta"]),
            run["y"] - offset * np.sin(run["theta"]))


def _placed(shape: np.ndarray, x: float, y: float, theta: float, size: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return shape @ (size * np.array([[c, s], [-s, c]])) + (x, y)


class RobotScene:
    """The figure of an animation and the artists a frame moves.

    ``show(i)`` sets the moving artists to grid point ``i``; ``blit()`` draws them
    over the still background (axes, labels, legend, the reference path), which is
    rendered once, onto the figure's Agg canvas, whose pixels are then the frame.
    The layout is fixed after that first drawing, so a full redraw (``savefig``)
    gives the same picture.
    """

    def __init__(self, run: Run, offset: float = 0.0, title: str | None = None,
                 dpi: int = ANIMATION_DPI):
        self.run, self.offset = run, offset
        self.axle = axle_centre(run, offset)
        table = signal_table()
        self.fig, axes = new_figure(ANIMATION_SIZE)
        self.fig.set_dpi(dpi)
        ax = self.ax = axes[0, 0]
        xs = np.concatenate([run["x"], run["x_d"], self.axle[0]])
        ys = np.concatenate([run["y"], run["y_d"], self.axle[1]])
        finite = np.isfinite(xs) & np.isfinite(ys)
        if not finite.any():
            raise AnimationError("the run has no finite position to draw")
        lo = np.array([xs[finite].min(), ys[finite].min()])
        hi = np.array([xs[finite].max(), ys[finite].max()])
        # the view holds both paths (a robot that stays put: a metre, or twice its r)
        span = max(float(np.max(hi - lo)), 2.0 * max(offset, 0.5))
        self.size = BODY_FRACTION * span
        middle = (lo + hi) / 2
        half = span / 2 * (1 + 2 * MARGIN) + self.size
        ax.set_xlim(middle[0] - half, middle[0] + half)
        ax.set_ylim(middle[1] - half, middle[1] + half)
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(axis_label("x", table))
        ax.set_ylabel(axis_label("y", table))
        robot, point = color(0), OKABE_ITO["vermillion"]
        ax.plot(run["x_d"], run["y_d"], ":", color="0.75", linewidth=1.0)
        (self.reference_trail,) = ax.plot([], [], "--", color=REFERENCE_COLOR, linewidth=1.0,
                                          label="reference")
        (self.robot_trail,) = ax.plot([], [], color=robot, linewidth=1.2,
                                      label="robot (point C)")
        self.body = ax.add_patch(Polygon(BODY, closed=True, facecolor=robot, alpha=0.35,
                                         edgecolor=robot))
        (self.wheels,) = ax.plot([], [], color="0.2", linewidth=3.0, solid_capstyle="butt")
        (self.link,) = ax.plot([], [], color=point, linewidth=1.0)
        (self.point_c,) = ax.plot([], [], "o", color=point, markersize=4, label="point C")
        (self.reference_point,) = ax.plot([], [], "x", color=REFERENCE_COLOR, markersize=7,
                                          markeredgewidth=1.5, label="reference point")
        self.clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")
        ax.legend(loc="lower right", fontsize="small")
        if title:
            ax.set_title(fit_title(title, self.fig, TITLE_POINTS), fontsize=TITLE_POINTS)
        self.moving = (self.reference_trail, self.robot_trail, self.body, self.wheels, self.link,
                       self.point_c, self.reference_point, self.clock)
        self.canvas = FigureCanvasAgg(self.fig)  # the figure's own canvas: no pyplot
        for artist in self.moving:
            artist.set_visible(False)
        self.canvas.draw()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.fig.set_layout_engine("none")  # keep the positions of the first drawing
        for artist in self.moving:
            artist.set_visible(True)

    def show(self, i: int) -> None:
        run, (ax_x, ax_y) = self.run, self.axle
        self.robot_trail.set_data(run["x"][:i + 1], run["y"][:i + 1])
        self.reference_trail.set_data(run["x_d"][:i + 1], run["y_d"][:i + 1])
        theta = run["theta"][i]
        self.body.set_xy(_placed(BODY, ax_x[i], ax_y[i], theta, self.size))
        self.wheels.set_data(*_placed(WHEELS, ax_x[i], ax_y[i], theta, self.size).T)
        self.link.set_data([ax_x[i], run["x"][i]], [ax_y[i], run["y"][i]])
        self.point_c.set_data(run["x"][i:i + 1], run["y"][i:i + 1])
        self.reference_point.set_data(run["x_d"][i:i + 1], run["y_d"][i:i + 1])
        self.clock.set_text(f"t = {run['t'][i]:.2f} s")

    def blit(self) -> None:
        """Draw the moving artists over the background on the canvas."""
        self.canvas.restore_region(self.background)
        for artist in self.moving:
            self.ax.draw_artist(artist)


class CanvasPillowWriter(PillowWriter):
    """matplotlib's PillowWriter taking each frame from the scene's canvas as blitted
    (a full redraw through ``savefig`` costs ten times more) and keeping it as a
    palette image of at most GIF_COLORS colours, fixed on the first frame (a byte a
    pixel instead of three, and one palette for the whole GIF)."""

    def setup(self, fig, outfile, dpi=None):
        super().setup(fig, outfile, dpi)
        self.palette = None

    def grab_frame(self, **savefig_kwargs):
        canvas = self.fig.canvas
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(),
                                 "raw", "RGBA", 0, 1).convert("RGB")
        if self.palette is None:
            self.palette = image.quantize(GIF_COLORS)
        self._frames.append(image.quantize(palette=self.palette, dither=Image.Dither.NONE))


class CanvasFFMpegWriter(FFMpegWriter):
    """matplotlib's FFMpegWriter piping each frame's pixels from the scene's canvas as
    blitted, instead of a full redraw through ``savefig``."""

    def grab_frame(self, **savefig_kwargs):
        if self.frame_format != "rgba":  # what ffmpeg is told the pipe carries
            raise AnimationError(f"ffmpeg frames are {self.frame_format}, expected rgba")
        self._proc.stdin.write(self.fig.canvas.buffer_rgba())


class CanvasHTMLWriter(HTMLWriter):
    """matplotlib's HTMLWriter (its JavaScript player, frames embedded) taking each frame
    as a PNG of the scene's canvas as blitted, instead of a full redraw."""

    def setup(self, fig, outfile, dpi=None, frame_dir=None):
        super().setup(fig, outfile, dpi, frame_dir)
        self.frame_format = "png"

    def grab_frame(self, **savefig_kwargs):
        canvas = self.fig.canvas
        image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(),
                                 "raw", "RGBA", 0, 1).convert("RGB")
        buffer = io.BytesIO()
        image.save(buffer, format="png")
        self._saved_frames.append(base64.encodebytes(buffer.getvalue()).decode("ascii"))


class InlineAnimation:
    """An animation as HTML: a notebook shows it (``_repr_html_``), ``save`` writes it
    to a file any browser plays."""

    def __init__(self, html: str, frames: int, fps: float):
        self.html, self.frames, self.fps = html, frames, fps

    def _repr_html_(self) -> str:
        return self.html

    def save(self, path: Path) -> Path:
        from .._io import atomic_write

        return atomic_write(Path(path), self.html.encode())

    def __repr__(self) -> str:
        return f"<InlineAnimation: {self.frames} frames at {self.fps:g} fps>"


def animation_html(run: Run, fps: float = DEFAULT_FPS, *, offset: float = 0.0,
                   title: str | None = None, speed: float = 1.0,
                   duration: float | None = None, dpi: int = ANIMATION_DPI) -> InlineAnimation:
    """``run`` as an HTML animation for a notebook (matplotlib's JavaScript player), at
    ``fps`` frames per second of :func:`frame_indices` (``speed``, ``duration``); at
    most :data:`HTML_MAX_FRAMES` frames."""
    frames = frame_indices(run["t"], fps, speed, duration)
    if len(frames) > HTML_MAX_FRAMES:
        raise AnimationError(f"{len(frames)} frames is more than an animation in a notebook "
                             f"holds ({HTML_MAX_FRAMES}: each is an image inside the page); "
                             "play faster (speed=), shorten it (duration=) or lower fps")
    scene = RobotScene(run, offset, title, dpi)
    writer = CanvasHTMLWriter(fps=fps, embed_frames=True)
    with tempfile.TemporaryDirectory(prefix="wmrgen-animation-") as folder:
        page = Path(folder) / "animation.html"
        with writer.saving(scene.fig, str(page), dpi):
            for i in frames:
                scene.show(int(i))
                scene.blit()
                writer.grab_frame()
        return InlineAnimation(page.read_text(), len(frames), fps)


def writer_for(path: Path, fps: float):
    """The matplotlib writer of ``path``'s format; a format it cannot write is an
    AnimationError saying what to do instead."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise AnimationError(f"{path}: cannot write {suffix or 'a file without suffix'}: "
                             "give a .gif or .mp4 file")
    if suffix == ".gif":
        if fps > GIF_MAX_FPS:
            raise AnimationError(f"{path}: a GIF plays at most {GIF_MAX_FPS} frames per second "
                                 f"(got {fps:g}); lower --fps or write .mp4")
        return CanvasPillowWriter(fps=fps)
    if not FFMpegWriter.isAvailable():
        raise AnimationError(f"{path}: writing MP4 needs ffmpeg on PATH, and there is none; "
                             "write a GIF instead (--out FILE.gif)")
    return CanvasFFMpegWriter(fps=fps)


def render_animation(run: Run, path: Path, fps: float = DEFAULT_FPS, *, offset: float = 0.0,
                     title: str | None = None, speed: float = 1.0,
                     duration: float | None = None, frames: np.ndarray | None = None,
                     progress: Callable[[int], object] | None = None,
                     dpi: int = ANIMATION_DPI) -> Path:
    """Render ``run`` into ``path`` (.gif or .mp4) at ``fps`` frames per second.

    ``offset`` is the robot's r [m] (point C ahead of the axle); ``frames`` the grid
    points to show (default :func:`frame_indices` of ``fps``, ``speed``,
    ``duration``); ``progress(1)`` is called after each frame. Written atomically.
    """
    path = Path(path)
    writer = writer_for(path, fps)
    if frames is None:
        frames = frame_indices(run["t"], fps, speed, duration)
    if isinstance(writer, PillowWriter) and len(frames) > GIF_MAX_FRAMES:
        raise AnimationError(f"{path}: {len(frames)} frames is more than a GIF of "
                             f"{GIF_MAX_FRAMES} (its frames are kept in memory until it is "
                             "written); play faster (--speed, --duration), lower --fps or "
                             "write .mp4")
    scene = RobotScene(run, offset, title, dpi)
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".tmp{path.suffix}",
                                        dir=path.parent)
    os.close(descriptor)
    staging = Path(name)
    try:
        with writer.saving(scene.fig, str(staging), dpi):
            for i in frames:
                scene.show(int(i))
                scene.blit()
                writer.grab_frame()
                if progress is not None:
                    progress(1)
        os.chmod(staging, FILE_MODE)
        os.replace(staging, path)
    except (subprocess.CalledProcessError, BrokenPipeError) as exc:
        raise AnimationError(f"{path}: ffmpeg failed: {exc}") from None
    finally:
        staging.unlink(missing_ok=True)
    return path


def animation_figure(run: Run, i: int = -1, offset: float = 0.0,
                     title: str | None = None) -> Figure:
    """One frame of the animation as a Figure (grid point ``i``, default the last)."""
    scene = RobotScene(run, offset, title)
    scene.show(int(np.arange(len(run["t"]))[i]))
    return scene.fig
