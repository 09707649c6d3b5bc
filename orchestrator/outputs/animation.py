"""`quadcosim animate`: a flight as a 3-D animation, the quadrotor's body and rotors along the flown path and
the desired one, with the time and the attitude written on every frame.

Frames are drawn with matplotlib's Agg canvas on a Figure of our own (no pyplot) and written as a GIF
(Pillow, which matplotlib brings) and, where an `ffmpeg` program is on the PATH, as an MP4. The body is the
"+" layout of model §1 (rotor 1 front +x, 2 right -y, 3 rear -x, 4 left +y), turned by R = Rz(psi) Ry(theta)
Rx(phi) and drawn larger than life (`scale`) so that its attitude can be seen against metres of path; each
rotor's disc is coloured by its speed when the run recorded the rotor speeds.
"""

from __future__ import annotations

import logging
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from PIL import Image

from fmus.core.plant import body_to_earth

from ..studies.metrics import column

log = logging.getLogger(__name__)

#: the rotors' positions in the body frame, per unit arm length (model §1)
ROTORS = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
BODY_COLOUR = "#c0392b"  # the arms
FLOWN_COLOUR = "#1f5fa8"
DISC = 24  # points on a rotor disc


@dataclass
class Flight:
    """The columns an animation needs, found by variable name in a run's results."""

    t: np.ndarray
    position: np.ndarray  # (n, 3)
    attitude: np.ndarray  # (n, 3): phi, theta, psi
    desired: np.ndarray | None  # (n, 3) or None
    rotors: np.ndarray | None  # (n, 4) rad/s or None

    @classmethod
    def of(cls, results: Mapping[str, np.ndarray]) -> "Flight":
        """Raises: ValueError naming what is missing (the plant's position and attitude are needed)."""
        pos = [column(results, a, ("Plant",)) for a in ("x", "y", "z")]
        att = [column(results, a, ("Plant",)) for a in ("phi", "theta", "psi")]
        missing = [n for n, v in zip(("x", "y", "z", "phi", "theta", "psi"), pos + att) if v is None]
        if missing:
            raise ValueError(f"the results have no {', '.join(missing)} of a vehicle: nothing to animate")
        position, attitude = _stacked(pos), _stacked(att)
        assert position is not None and attitude is not None  # none is missing
        ref = [column(results, a + "_d", ("Reference",)) for a in ("x", "y", "z")]
        speeds = [column(results, f"Omega{i}", ("Plant", "Motors")) for i in range(1, 5)]
        return cls(np.asarray(results["time"], dtype=float), position, attitude, _stacked(ref), _stacked(speeds))


def _stacked(columns: list[np.ndarray | None]) -> np.ndarray | None:
    """The columns side by side, or None when one of them is missing."""
    present = [c for c in columns if c is not None]
    return np.column_stack(present) if len(present) == len(columns) else None


def body_points(position: np.ndarray, attitude: np.ndarray, arm: float) -> np.ndarray:
    """The four rotor centres in the earth frame, shape (4, 3), of a body at `position` with `attitude`
    (phi, theta, psi) and an arm of `arm` metres."""
    R = np.array(body_to_earth(*attitude))
    return position + (np.array(ROTORS) * arm) @ R.T


def _limits(flight: Flight, margin: float) -> tuple[np.ndarray, np.ndarray]:
    points = flight.position if flight.desired is None else np.vstack([flight.position, flight.desired])
    lo, hi = points.min(axis=0) - margin, points.max(axis=0) + margin
    centre, half = (lo + hi) / 2, max((hi - lo).max() / 2, margin)
    return centre - half, centre + half  # equal axes: the body is not distorted


def frame_times(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The indices of the rows shown: one frame every speed / fps seconds of flight, the first and last rows."""
    if len(t) == 0:
        return np.zeros(0, dtype=int)
    wanted = np.arange(t[0], t[-1] + 1e-12, speed / fps)
    idx = np.unique(np.clip(np.searchsorted(t, wanted), 0, len(t) - 1))
    return idx if idx[-1] == len(t) - 1 else np.append(idx, len(t) - 1)


class Renderer:
    """Draws the frames of one flight: a Figure with the paths, the body and the text, updated per frame."""

    def __init__(self, flight: Flight, *, scale: float | None = None, arm: float = 0.23, size=(6.4, 6.0),
                 dpi: int = 90) -> None:
        self.flight = flight
        span = np.ptp(flight.position, axis=0).max() if len(flight.t) else 1.0
        if flight.desired is not None and len(flight.t):
            span = max(span, np.ptp(flight.desired, axis=0).max())
        self.arm = arm * (scale if scale is not None else max(1.0, 0.09 * span / arm))
        self.fig = Figure(figsize=size, dpi=dpi)
        self.fig.subplots_adjust(left=0.0, right=0.95, bottom=0.07, top=1.0)
        self.canvas = FigureCanvasAgg(self.fig)
        ax = self.ax = self.fig.add_subplot(projection="3d")
        lo, hi = _limits(flight, 1.5 * self.arm)
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xlabel="x [m]", ylabel="y [m]",
               zlabel="z [m]")
        ax.set_box_aspect((1, 1, 1))
        if flight.desired is not None:
            ax.plot(*flight.desired.T, "k--", lw=1.0, label="desired")
        (self.flown,) = ax.plot([], [], [], color=FLOWN_COLOUR, lw=1.3, label="flown")
        self.arms = [ax.plot([], [], [], color=BODY_COLOUR, lw=2.5, solid_capstyle="round")[0] for _ in range(2)]
        self.discs = [ax.plot([], [], [], color="#333333", lw=1.5)[0] for _ in range(4)]
        ax.legend(loc="upper left", fontsize=8)
        self.text = self.fig.text(0.02, 0.02, "", family="monospace", fontsize=8)
        rotors = flight.rotors if flight.rotors is not None and flight.rotors.size else None
        self.speed_range = (np.nanmin(rotors), np.nanmax(rotors)) if rotors is not None else None
        self.colours = colormaps["viridis"]  # a rotor's disc: slow dark blue, fast yellow

    def pixel(self, point: np.ndarray) -> tuple[int, int]:
        """(column, row) in the frame's image of a point in the earth frame, as the last frame drew it."""
        from mpl_toolkits.mplot3d import proj3d

        x, y, _ = proj3d.proj_transform(*point, self.ax.get_proj())
        px, py = self.ax.transData.transform((x, y))
        return int(round(px)), int(round(self.canvas.get_width_height()[1] - py))

    def draw(self, k: int) -> np.ndarray:
        """Frame of row k as an RGB array (height, width, 3)."""
        f = self.flight
        p, att = f.position[k], f.attitude[k]
        self.flown.set_data_3d(f.position[:k + 1, 0], f.position[:k + 1, 1], f.position[:k + 1, 2])
        rotors = body_points(p, att, self.arm)
        for line, (a, b) in zip(self.arms, ((0, 2), (1, 3))):
            line.set_data_3d(*np.array([rotors[a], rotors[b]]).T)
        R = np.array(body_to_earth(*att))
        angle = np.linspace(0, 2 * np.pi, DISC)
        disc = 0.45 * self.arm * np.column_stack([np.cos(angle), np.sin(angle), np.zeros(DISC)]) @ R.T
        for i, line in enumerate(self.discs):
            line.set_data_3d(*(rotors[i] + disc).T)
            if f.rotors is not None and self.speed_range is not None:
                lo, hi = self.speed_range
                line.set_color(self.colours(0.5 if hi <= lo else (f.rotors[k, i] - lo) / (hi - lo)))
        phi, theta, psi = np.degrees(att)
        rotor_text = ("" if f.rotors is None else
                      "  Omega " + " ".join(f"{w:5.0f}" for w in f.rotors[k]) + " rad/s")
        self.text.set_text(f"t = {f.t[k]:6.2f} s   phi {phi:+6.2f}  theta {theta:+6.2f}  psi {psi:+7.2f} deg"
                           + rotor_text)
        self.canvas.draw()
        return np.asarray(self.canvas.buffer_rgba())[..., :3].copy()


def animate(results: Mapping[str, np.ndarray], out: Path, *, fps: float = 20.0, seconds: float = 12.0,
            mp4: bool = True, dpi: int = 90, scale: float | None = None) -> list[Path]:
    """Write `out` (a .gif) and, with `mp4` and ffmpeg on the PATH, the same frames as an .mp4 beside it.

    Parameters: `fps` frames per second of the animation; `seconds` its length (the flight is sped up or
    slowed to it); `scale` how much larger than life the body is drawn (default: a 6th of the path's size).
    Returns: the files written. Raises: ValueError when the results hold no vehicle's position and attitude.
    """
    flight = Flight.of(results)
    out = Path(out)
    duration = float(flight.t[-1] - flight.t[0]) if len(flight.t) else 0.0
    speed = max(duration / seconds, 1e-9)
    renderer = Renderer(flight, scale=scale, dpi=dpi)
    frames = [renderer.draw(int(k)) for k in frame_times(flight.t, fps, speed)]
    out.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0)
    written = [out]
    ffmpeg = shutil.which("ffmpeg") if mp4 else None
    if ffmpeg:
        video = out.with_suffix(".mp4")
        h, w = frames[0].shape[:2]
        done = subprocess.run([ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s",
                               f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                               "-pix_fmt", "yuv420p", str(video)], input=b"".join(f.tobytes() for f in frames),
                              capture_output=True)
        if done.returncode == 0:
            written.append(video)
        else:
            log.warning("ffmpeg could not write %s: %s", video, done.stderr.decode(errors="replace")[-300:])
    elif mp4:
        log.info("no ffmpeg on the PATH: %s only (install ffmpeg for an MP4 as well)", out.name)
    return written
