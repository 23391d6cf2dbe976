"""Animations of runs: the arm drawn from each frame's position, methods side by side.

`render` writes a GIF (and an MP4 where ffmpeg is installed) of one or more runs of the same
scenario: per method a panel with the links and joints (a joint turns from dark to red as it
nears a limit), the desired curve, the path traced so far and the obstacles. Planar arms are
drawn in the x-y plane, other arms in 3-D. `write_replay` writes an interactive 3-D replay of
a URDF arm with its meshes as one self-contained HTML file (meshcat's static export).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import subprocess
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import animation as mpl_animation
from matplotlib.colors import LinearSegmentedColormap
from matplotlib.ticker import MaxNLocator

from clikqp.app.report import atomic_path, describe_os_error, write_text_atomic
from clikqp.collision.shapes import Box, Capsule, Obstacle, Sphere, rotation_from_z
from clikqp.configuration import Configuration
from clikqp.errors import ModelInputError, OutputError
from clikqp.models.base import RobotModel
from clikqp.models.dh import DHTableArm
from clikqp.models.planar import PlanarArm
from clikqp.simulation import RunResult

#: Frames per second of the animations: a 4 s run gives 101 frames.
FPS = 25
#: A joint is drawn red at its limit, fading to dark at this fraction of its range from it.
NEAR_LIMIT = 0.15
#: Panels per row of an animation.
COLUMNS = 4
#: Two methods move alike (one panel) when their drawn chains stay this close (m).
MOTION_TOLERANCE = 1e-3
#: At most this many panels when the methods were not chosen (`--methods` chooses).
MAX_PANELS = 4
PANEL_INCHES = {2: 3.6, 3: 4.2}  # width of one panel, by the dimension drawn
DPI = {2: 100, 3: 80}
_JOINT_COLORS = LinearSegmentedColormap.from_list("near_limit", ["#2c3e50", "#f39c12", "#e41a1c"])


@dataclass
class Rendered:
    """What `render` wrote and drew: `drawn[method][frame]` is the (F, 3) chain drawn."""

    path: Path
    frames: int
    samples: np.ndarray
    mp4: Path | None = None
    drawn: dict[str, list[np.ndarray]] = field(default_factory=dict)


def chain_frames(model: RobotModel) -> tuple[str, ...]:
    """Return the frames from the base to the end frame whose origins the links join."""
    if isinstance(model, DHTableArm):
        return model.frame_names
    pin_model = _pinocchio_model(model, "an animation")
    end_id = pin_model.getFrameId(model.end_frame)
    joints = [int(j) for j in pin_model.supports[pin_model.frames[end_id].parentJoint]]
    names = [str(pin_model.frames[0].name)]  # the universe: the world origin
    names += [str(pin_model.names[j]) for j in joints[1:]
              if pin_model.existFrame(str(pin_model.names[j]))]
    return (*names, model.end_frame)


def _pinocchio_model(model: RobotModel | None, what: str) -> Any:
    """Return a URDF arm's Pinocchio model or raise OutputError: `what` cannot draw others."""
    from clikqp.models.pinocchio_arm import PinocchioArm

    if not isinstance(model, PinocchioArm):
        kind = type(model).__name__
        raise OutputError(f"{what} cannot draw model {getattr(model, 'name', None)!r} ({kind}): "
                          "it draws planar, DH and URDF arms (an HTML replay: URDF arms)")
    return model.model


def frame_positions(model: RobotModel, q_series: np.ndarray, frames: Sequence[str]) -> np.ndarray:
    """Return the world positions (N, F, 3) m of `frames` at each configuration of (N, nq)."""
    q_series = np.asarray(q_series, dtype=float)
    config = Configuration(model, q_series[0])
    positions = np.empty((len(q_series), len(frames), 3))
    for k, q in enumerate(q_series):
        config.update(q)
        for f, frame in enumerate(frames):
            positions[k, f] = config.frame_position(frame)
    return positions


def frame_samples(t: np.ndarray, fps: int = FPS) -> np.ndarray:
    """Return the sample indices of a run's times `t` (s) nearest to 0, 1/fps, 2/fps, ..."""
    times = np.arange(0.0, t[-1] + 0.5 / fps, 1.0 / fps)
    times = times[times <= t[-1] + 1e-9]
    return np.unique(np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1))


def limit_nearness(run: RunResult, samples: np.ndarray) -> np.ndarray:
    """Return (N, nv) in [0, 1]: 1 at or beyond a limit, 0 from NEAR_LIMIT of the range."""
    q = run.joint_positions[samples]
    span = run.upper - run.lower
    margin = np.minimum(q - run.lower, run.upper - q)
    with np.errstate(invalid="ignore"):
        near = 1.0 - margin / (NEAR_LIMIT * span)
    return np.where(np.isfinite(span), np.clip(near, 0.0, 1.0), 0.0)


def is_planar(model: RobotModel) -> bool:
    """Return True for an arm that moves in the world x-y plane (drawn in 2-D)."""
    return isinstance(model, PlanarArm)


def default_view(chains: np.ndarray) -> tuple[float, float]:
    """Return (elevation, azimuth) deg of a view of chains (N, F, 3): off the axis the
    motion varies least along by 35 deg of azimuth (square on, the arm would be edge on)."""
    motion = (chains - chains.mean(axis=0)).reshape(-1, 3)
    _, vectors = np.linalg.eigh(motion.T @ motion)
    normal = vectors[:, 0] * (1.0 if vectors[2, 0] >= 0.0 else -1.0)
    elevation = float(np.clip(np.degrees(np.arcsin(np.clip(normal[2], -1, 1))), 15.0, 35.0))
    azimuth = float(np.degrees(np.arctan2(normal[1], normal[0]))) + 35.0
    return elevation, azimuth


def distinct_motions(
    runs: dict[str, RunResult], fps: int = FPS, tolerance: float = MOTION_TOLERANCE
) -> dict[str, list[str]]:
    """Return the runs grouped by motion: each group's first method (in the runs' order)
    with the methods whose drawn chain stays within `tolerance` (m) of that method's at
    every animation frame, every point of the chain (the group's first included).

    Args:
        runs: runs of one scenario (same model and length), by method name.
        fps: the animation's frames per second (the frames compared).
        tolerance: the largest distance (m) between two chains' points that counts as alike.

    Returns:
        {first method: [it and the methods that move alike]}, in the runs' order.
    """
    first = next(iter(runs.values()))
    if first.model is None:
        raise OutputError("the runs do not carry their model; cannot compare their motions")
    frames = chain_frames(first.model)
    samples = frame_samples(first.t, fps)
    chains = {name: frame_positions(first.model, run.q[samples], frames)
              for name, run in runs.items()}
    groups: dict[str, list[str]] = {}
    for name, chain in chains.items():
        lead = next((g for g in groups if chain.shape == chains[g].shape
                     and np.linalg.norm(chain - chains[g], axis=-1).max() <= tolerance), None)
        groups.setdefault(lead or name, []).append(name)
    return groups


def most_different(
    groups: dict[str, list[str]], runs: dict[str, RunResult], count: int, fps: int = FPS
) -> list[str]:
    """Return `count` of the groups' first methods, farthest apart first: the first group,
    then each time the group whose chain is farthest (largest point distance over the
    frames) from every one chosen; in the runs' order."""
    leads = list(groups)
    if len(leads) <= count:
        return leads
    first = runs[leads[0]]
    assert first.model is not None
    frames = chain_frames(first.model)
    samples = frame_samples(first.t, fps)
    chains = {n: frame_positions(first.model, runs[n].q[samples], frames) for n in leads}
    chosen = [leads[0]]
    while len(chosen) < count:
        def gap(name: str) -> float:
            return min(float(np.linalg.norm(chains[name] - chains[c], axis=-1).max())
                       for c in chosen)
        chosen.append(max((n for n in leads if n not in chosen), key=gap))
    return [n for n in leads if n in chosen]


def _sphere_grid(center: np.ndarray, radius: float, n: int = 14) -> tuple[np.ndarray, ...]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    return (center[0] + radius * np.cos(u) * np.sin(v), center[1] + radius * np.sin(u) * np.sin(v),
            center[2] + radius * np.cos(v))


def _ball_centers(obstacle: Sphere | Capsule) -> list[np.ndarray]:
    """Return the centres of the balls of a sphere (one) or a capsule's ends (two)."""
    return [obstacle.center] if isinstance(obstacle, Sphere) else [obstacle.start, obstacle.end]


def _surface_points(obstacle: Obstacle) -> np.ndarray:
    """Return points (M, 3) on the obstacle's surface, enough for its outline."""
    if isinstance(obstacle, Sphere | Capsule):
        grids = [np.stack(_sphere_grid(c, obstacle.radius), axis=-1).reshape(-1, 3)
                 for c in _ball_centers(obstacle)]
        return np.vstack(grids)
    if isinstance(obstacle, Box):
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return obstacle.center + (corners * obstacle.half_extents) @ obstacle.rotation.T
    raise OutputError(f"cannot draw obstacle {obstacle.name!r} of type {type(obstacle).__name__}")


def _draw_obstacle(ax: Any, obstacle: Obstacle, dim: int) -> None:
    """Draw an obstacle: a filled outline in 2-D, surfaces in 3-D."""
    style = {"color": "#c0392b", "alpha": 0.3}
    points = _surface_points(obstacle)
    if dim == 2:
        from scipy.spatial import ConvexHull

        hull = ConvexHull(points[:, :2])
        ax.fill(*points[hull.vertices, :2].T, linewidth=0, **style)
        return
    if isinstance(obstacle, Box):
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        index = np.arange(8).reshape(2, 2, 2)  # corner (i, j, k) of the meshgrid order above
        faces = [index[0].ravel()[[0, 1, 3, 2]], index[1].ravel()[[0, 1, 3, 2]],
                 index[:, 0].ravel()[[0, 1, 3, 2]], index[:, 1].ravel()[[0, 1, 3, 2]],
                 index[:, :, 0].ravel()[[0, 1, 3, 2]], index[:, :, 1].ravel()[[0, 1, 3, 2]]]
        ax.add_collection3d(Poly3DCollection([points[f] for f in faces], facecolor="#c0392b",
                                             alpha=0.25))
        return
    assert isinstance(obstacle, Sphere | Capsule)  # _surface_points raised for other shapes
    for center in _ball_centers(obstacle):
        ax.plot_surface(*_sphere_grid(center, obstacle.radius), linewidth=0, **style)
    if isinstance(obstacle, Capsule):
        ax.plot(*np.stack((obstacle.start, obstacle.end)).T, color="#c0392b", alpha=0.3,
                linewidth=6)


@dataclass
class _Panel:
    name: str
    run: RunResult
    chain: np.ndarray  # (N, F, 3) frame positions at the animation's samples
    joint_index: np.ndarray  # which chain points are joints (one per velocity coordinate)
    nearness: np.ndarray  # (N, nv)
    title: str = ""  # the panel's title: the method, and those that move alike


def _joint_points(model: RobotModel, frames: Sequence[str]) -> np.ndarray:
    """Return the index in `frames` of each joint's point: link1..N, or the URDF joints."""
    if isinstance(model, DHTableArm):
        return np.arange(1, model.nv + 1)
    return np.arange(1, len(frames) - 1)[: model.nv]


def _limits(panels: Sequence[_Panel], obstacles: Sequence[Obstacle], dim: int) -> np.ndarray:
    """Return per-axis (lo, hi) of everything drawn, square and padded: (3, 2)."""
    points = [p.chain.reshape(-1, 3) for p in panels]
    points += [desired_points(p.run)[0] for p in panels]
    points += [_surface_points(o) for o in obstacles]
    flat = np.vstack(points)
    lo, hi = flat.min(axis=0), flat.max(axis=0)
    middle, half = 0.5 * (lo + hi), 0.55 * float(np.max((hi - lo)[:dim])) + 1e-3
    return np.stack((middle - half, middle + half), axis=1)


def _set_artists(
    artists: dict[str, Any], panel: _Panel, k: int, sample: int, dim: int
) -> np.ndarray:
    """Move one panel's artists to animation frame k (run sample `sample`); return the chain."""
    chain = panel.chain[k]
    joints = chain[panel.joint_index]
    colors = _JOINT_COLORS(panel.nearness[k])
    traced = panel.run.position[: sample + 1]
    if dim == 2:
        artists["links"].set_data(chain[:, 0], chain[:, 1])
        artists["joints"].set_offsets(joints[:, :2])
        artists["traced"].set_data(traced[:, 0], traced[:, 1])
        drawn = np.column_stack((*artists["links"].get_data(), np.zeros(len(chain))))
    else:
        artists["links"].set_data_3d(chain[:, 0], chain[:, 1], chain[:, 2])
        artists["joints"]._offsets3d = (joints[:, 0], joints[:, 1], joints[:, 2])
        artists["traced"].set_data_3d(traced[:, 0], traced[:, 1], traced[:, 2])
        drawn = np.column_stack(artists["links"].get_data_3d())
    artists["joints"].set_facecolor(colors)
    artists["joints"].set_edgecolor(colors)
    artists["time"].set_text(f"t = {panel.run.t[sample]:.2f} s")
    return np.asarray(drawn, dtype=float)


def desired_points(run: RunResult) -> tuple[np.ndarray, tuple[str, ...]]:
    """Return the desired end-frame points (N+1, 3) m and the task's position axes: on an
    axis the task leaves free (case B's y) the point is the arm's own coordinate."""
    axes = tuple(a for a in "xyz" if a in run.task_rows) if run.task_rows else ("x", "y", "z")
    points = run.position.copy()
    tracked = ["xyz".index(a) for a in axes]
    points[:, tracked] = run.desired_position[:, tracked]
    return points, axes


def _panel_artists(ax: Any, panel: _Panel, dim: int, obstacles: Sequence[Obstacle]) -> dict:
    """Draw a panel's still parts (desired curve, obstacles, title); return its moving
    artists (links, joints, traced path, time), marked animated: drawn frame by frame."""
    desired, axes = desired_points(panel.run)
    label = "desired" if len(axes) >= dim else f"desired on {', '.join(axes)}"
    ax.plot(*desired[:, :dim].T, color="k", alpha=0.25, linewidth=3, label=label)
    for obstacle in obstacles:
        _draw_obstacle(ax, obstacle, dim)
    empty: list[list[float]] = [[] for _ in range(dim)]
    artists = {
        "traced": ax.plot(*empty, color="#2980b9", linewidth=1.2, label="traced")[0],
        "links": ax.plot(*empty, color="#7f8c8d", linewidth=3, solid_capstyle="round")[0],
        "joints": ax.scatter(*empty, s=28, zorder=5, depthshade=False) if dim == 3
        else ax.scatter(*empty, s=28, zorder=5),
    }
    where = {"transform": ax.transAxes, "fontsize": 8, "va": "top"}
    if dim == 3:
        artists["time"] = ax.text2D(0.02, 0.98, "", **where)
    else:
        artists["time"] = ax.text(0.02, 0.98, "", **where)
    for artist in artists.values():
        artist.set_animated(True)
    ax.set_title(panel.title, fontsize=9)
    return artists


def render(
    runs: dict[str, RunResult],
    path: Path,
    obstacles: Sequence[Obstacle] = (),
    view: tuple[float, float] | None = None,
    fps: int = FPS,
    progress: bool = True,
    mp4: bool | None = None,
    titles: dict[str, str] | None = None,
) -> Rendered:
    """Write the animation of runs (same model) to a GIF at `path`, one panel per method.

    Args:
        runs: the runs to draw, by method name (one panel each, in this order).
        path: the GIF file to write (atomically).
        obstacles: the scenario's obstacles, drawn in every panel.
        view: (elevation, azimuth) deg of the 3-D panels; default: from the motion.
        fps: frames per second of simulated time (and of the GIF: real time).
        progress: show a progress bar on stderr.
        mp4: also write `path` with suffix .mp4 through ffmpeg (default: where installed).
        titles: a panel's title by method name (default: the name).

    Returns:
        What was written and drawn (the chain each panel drew at every frame).
    """
    if not runs:
        raise OutputError(f"{path}: no run to animate")
    first = next(iter(runs.values()))
    model = first.model
    if model is None:
        raise OutputError(f"{path}: the runs do not carry their model; cannot draw the arm")
    frames = chain_frames(model)
    dim = 2 if is_planar(model) else 3
    samples = frame_samples(first.t, fps)
    panels = []
    for name, run in runs.items():
        if run.model is None or len(run.t) != len(first.t):
            raise OutputError(f"{path}: run {name!r} differs from the others in model or length")
        chain = frame_positions(run.model, run.q[samples], frames)
        panels.append(_Panel(name, run, chain, _joint_points(model, frames),
                             limit_nearness(run, samples), (titles or {}).get(name, name)))
    fig, axes = _figure(panels, obstacles, dim, view)
    artists = [_panel_artists(ax, p, dim, obstacles) for ax, p in zip(axes, panels, strict=False)]
    axes[0].legend(loc="upper right", fontsize=7, frameon=False)
    rendered = Rendered(path, len(samples), samples, drawn={p.name: [] for p in panels})
    ffmpeg = mpl_animation.writers.is_available("ffmpeg") if mp4 is None else mp4
    if ffmpeg:
        rendered.mp4 = path.with_suffix(".mp4")
    try:
        fig.set_dpi(DPI[dim])
        fig.canvas.draw()  # the still parts, once: every frame starts from them
        background = fig.canvas.copy_from_bbox(fig.bbox)  # type: ignore[attr-defined]

        def frame(k: int) -> np.ndarray:
            fig.canvas.restore_region(background)  # type: ignore[attr-defined]
            for ax, panel, panel_artists in zip(axes, panels, artists, strict=False):
                chain = _set_artists(panel_artists, panel, k, int(samples[k]), dim)
                rendered.drawn[panel.name].append(chain)
                for artist in panel_artists.values():
                    if dim == 3 and hasattr(artist, "do_3d_projection"):
                        artist.do_3d_projection()
                    ax.draw_artist(artist)
            return np.asarray(fig.canvas.buffer_rgba())  # type: ignore[attr-defined]

        write_frames(frame, len(samples), path, fps, rendered.mp4, progress)
    finally:
        plt.close(fig)
    return rendered


def _figure(
    panels: Sequence[_Panel], obstacles: Sequence[Obstacle], dim: int,
    view: tuple[float, float] | None,
) -> tuple[plt.Figure, list[Any]]:
    columns = min(COLUMNS, len(panels))
    rows = math.ceil(len(panels) / columns)
    size = PANEL_INCHES[dim]
    fig = plt.figure(figsize=(size * columns, size * rows + 0.3), dpi=DPI[dim])
    limits = _limits(panels, obstacles, dim)
    if dim == 3 and view is None:
        view = default_view(np.concatenate([p.chain for p in panels], axis=1))
    axes = []
    for i in range(len(panels)):
        if dim == 3:
            ax = fig.add_subplot(rows, columns, i + 1, projection="3d")
            ax.view_init(elev=view[0], azim=view[1])  # type: ignore[index]
            ax.set_zlim(*limits[2])
            ax.set_box_aspect((1.0, 1.0, 1.0), zoom=0.85)  # room for the axis labels
            ax.tick_params(labelsize=6, pad=0)
            ax.grid(False)  # the panes give the depth; grid lines would double the GIF's size
            ax.set_zlabel("z (m)", fontsize=7, labelpad=-4)
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.set_major_locator(MaxNLocator(4))
        else:
            ax = fig.add_subplot(rows, columns, i + 1)
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize=7)
        ax.set_xlabel("x (m)", fontsize=7, labelpad=-4 if dim == 3 else 1)
        ax.set_ylabel("y (m)", fontsize=7, labelpad=-4 if dim == 3 else 1)
        ax.set_xlim(*limits[0])
        ax.set_ylim(*limits[1])
        axes.append(ax)
    fig.suptitle("joints turn red near a limit; grey: desired curve, blue: traced path",
                 fontsize=9)
    if dim == 2:
        fig.tight_layout(rect=(0, 0, 1, 0.97))
    else:  # tight_layout leaves wide margins around 3-D axes
        fig.subplots_adjust(left=0.0, right=1.0, bottom=0.02, top=0.9, wspace=0.0, hspace=0.1)
    return fig, axes


def write_frames(
    frame: Callable[[int], np.ndarray], total: int, path: Path, fps: int,
    mp4: Path | None = None, progress: bool = True,
) -> None:
    """Write `total` frames, `frame(k)` an (H, W, 4) RGBA image, as a looping GIF at `fps`
    frames per second to `path` (and an H.264 MP4 through ffmpeg to `mp4`), atomically, with
    a progress bar on stderr."""
    from PIL import Image
    from tqdm import tqdm

    bar = tqdm(total=total, unit="frame", desc=f"GIF {path.name}", file=sys.stderr,
               disable=not progress or sys.stderr is None, leave=False)
    images = []
    try:
        with contextlib.ExitStack() as stack:
            encoder = stack.enter_context(_Ffmpeg(mp4, fps)) if mp4 is not None else None
            for k in range(total):
                rgba = frame(k)
                if encoder is not None:
                    encoder.write(rgba)
                # one byte a pixel; the fast octree palette (Pillow's default median cut
                # took 43 ms a frame, more than drawing it)
                images.append(Image.fromarray(np.ascontiguousarray(rgba[..., :3])).quantize(
                    256, method=Image.Quantize.FASTOCTREE))
                bar.update(1)
            with atomic_path(path, keep_suffix=True) as tmp:
                images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                               duration=1000 // fps, loop=0)
    except OSError as exc:
        if isinstance(exc, OutputError):
            raise
        raise OutputError(f"cannot write {path}: {describe_os_error(exc)}", path) from exc
    finally:
        bar.close()


class _Ffmpeg:
    """An H.264 encoder fed raw RGBA frames on ffmpeg's stdin; renames its temporary file
    onto `path` when every frame is encoded."""

    def __init__(self, path: Path, fps: int) -> None:
        self.path, self.fps = path, fps
        self.tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> _Ffmpeg:
        return self

    def write(self, rgba: np.ndarray) -> None:
        """Encode one (H, W, 4) uint8 frame (the first frame sets the size)."""
        if self.process is None:
            height, width = rgba.shape[:2]
            self.process = subprocess.Popen(
                [matplotlib.rcParams["animation.ffmpeg_path"], "-y", "-loglevel", "error",
                 "-f", "rawvideo", "-pix_fmt", "rgba", "-s", f"{width}x{height}",
                 "-r", str(self.fps), "-i", "-", "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2",
                 "-c:v", "libx264", "-pix_fmt", "yuv420p", str(self.tmp)],
                stdin=subprocess.PIPE, stderr=subprocess.PIPE)
        assert self.process.stdin is not None
        self.process.stdin.write(np.ascontiguousarray(rgba).tobytes())

    def __exit__(self, kind: object, error: object, trace: object) -> None:
        if self.process is None:
            return
        try:
            _, stderr = self.process.communicate()
            if kind is None and self.process.returncode != 0:
                raise OutputError(f"cannot write {self.path}: ffmpeg exited "
                                  f"{self.process.returncode}: "
                                  f"{' '.join(stderr.decode(errors='replace').split())}",
                                  self.path)
            if kind is None:
                os.replace(self.tmp, self.path)
        finally:
            with contextlib.suppress(OSError):
                self.tmp.unlink()


# ----------------------------------------------------------------------------------------------
# Interactive replay of a URDF arm: meshcat's static HTML, meshes and time controls inlined
# ----------------------------------------------------------------------------------------------


def visual_model(urdf: Path, model: Any, package_dirs: Sequence[Path]) -> Any:
    """Return the Pinocchio visual GeometryModel of `urdf` for the (reduced) model."""
    import pinocchio as pin

    try:
        return pin.buildGeomFromUrdf(model, str(urdf), pin.GeometryType.VISUAL,
                                     package_dirs=[str(d) for d in package_dirs])
    except (ValueError, RuntimeError) as exc:
        raise OutputError(f"cannot read the visual meshes of {urdf}: {exc}", urdf) from exc


def _meshcat_obstacle(obstacle: Obstacle) -> list[tuple[Any, np.ndarray]]:
    """Return (meshcat geometry, pose (4, 4)) of the parts of an obstacle."""
    import meshcat.geometry as g

    def pose(rotation: np.ndarray, center: np.ndarray) -> np.ndarray:
        matrix = np.eye(4)
        matrix[:3, :3], matrix[:3, 3] = rotation, center
        return matrix

    if isinstance(obstacle, Sphere):
        return [(g.Sphere(obstacle.radius), pose(np.eye(3), obstacle.center))]
    if isinstance(obstacle, Box):
        return [(g.Box((2.0 * obstacle.half_extents).tolist()),
                 pose(obstacle.rotation, obstacle.center))]
    if isinstance(obstacle, Capsule):
        axis = obstacle.end - obstacle.start
        length = float(np.linalg.norm(axis))
        rotation = np.eye(3) if length < 1e-12 else rotation_from_z(axis / length)
        y_to_z = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # meshcat's cylinder: y
        return [(g.Cylinder(length, obstacle.radius), pose(rotation @ y_to_z, obstacle.center)),
                (g.Sphere(obstacle.radius), pose(np.eye(3), obstacle.start)),
                (g.Sphere(obstacle.radius), pose(np.eye(3), obstacle.end))]
    raise OutputError(f"cannot draw obstacle {obstacle.name!r} of type {type(obstacle).__name__}")


#: The replay's own controls, laid over meshcat's viewer: which method plays, the time, a
#: play/pause button and a time slider; the replay loops until paused (the bar's
#: `data-loops` counts the restarts). `__DATA__` becomes a JSON object {method, duration
#: (s), step (s)}.
REPLAY_CONTROLS = """
<div id="clikqp-replay" style="position:fixed;left:0;right:0;bottom:0;padding:8px 14px;
 background:rgba(20,24,28,0.78);color:#fff;font:14px sans-serif;display:flex;gap:12px;
 align-items:center;z-index:10">
 <button id="clikqp-play" style="font:14px sans-serif;min-width:5.5em;padding:4px 10px">
  Pause</button>
 <input id="clikqp-slider" type="range" min="0" value="0" style="flex:1">
 <span id="clikqp-time" style="font-variant-numeric:tabular-nums;min-width:9em"></span>
 <span id="clikqp-method" style="font-weight:bold"></span>
</div>
<script>
(function () {
  var data = __DATA__;
  var animator = viewer.animator, paused = false, loops = 0;
  var bar = document.getElementById("clikqp-replay");
  var button = document.getElementById("clikqp-play");
  var slider = document.getElementById("clikqp-slider");
  var clock = document.getElementById("clikqp-time");
  document.getElementById("clikqp-method").textContent = "method: " + data.method;
  slider.max = data.duration; slider.step = data.step;
  function now() {
    return animator.actions.reduce(function (t, a) { return Math.max(t, a.time); }, 0);
  }
  function show(t) {
    clock.textContent = "t = " + t.toFixed(2) + " s / " + data.duration.toFixed(2) + " s";
    slider.value = t;
  }
  button.onclick = function () {
    paused = !paused;
    if (paused) { animator.pause(); } else { animator.play(); }
    button.textContent = paused ? "Play" : "Pause";
  };
  slider.oninput = function () {
    paused = true; animator.pause(); button.textContent = "Play";
    animator.seek(parseFloat(slider.value)); show(parseFloat(slider.value));
  };
  function tick() {
    if (!paused && !animator.playing) {  // it ended: loop
      animator.reset(); animator.play(); loops += 1; bar.dataset.loops = loops;
    }
    if (!paused) { show(now()); }
    requestAnimationFrame(tick);
  }
  show(0); tick();
})();
</script>
"""


def replay_html(
    run: RunResult,
    visual: Any,
    obstacles: Sequence[Obstacle] = (),
    fps: int = FPS,
    method: str = "",
) -> str:
    """Return a self-contained HTML replay (meshcat) of a URDF arm's run, with the controls
    of REPLAY_CONTROLS (the method's name, the time, play/pause, a time slider; it loops)."""
    import meshcat
    import meshcat.geometry as g
    from meshcat.animation import Animation
    from pinocchio.visualize import MeshcatVisualizer

    pin_model = _pinocchio_model(run.model, "an HTML replay")
    try:
        with contextlib.redirect_stdout(io.StringIO()):  # it prints the server's URL
            viewer = meshcat.Visualizer()  # starts meshcat's local server (127.0.0.1)
    except (RuntimeError, OSError) as exc:
        raise OutputError(f"cannot start meshcat's server for the HTML replay: {exc}") from exc
    try:
        viz = MeshcatVisualizer(pin_model, visual, visual)
        viz.initViewer(viewer=viewer)
        viz.loadViewerModel(rootNodeName="robot")
        movie = Animation(default_framerate=fps)
        samples = frame_samples(run.t, fps)
        for k, sample in enumerate(samples):
            with movie.at_frame(viewer, k) as frame:
                viz.viewer = frame
                viz.display(run.q[sample])
        viz.viewer = viewer
        viz.display(run.q[0])
        line = g.LineBasicMaterial(color=0x333333, linewidth=2)
        viewer["desired"].set_object(
            g.Line(g.PointsGeometry(desired_points(run)[0][::10].T.astype(np.float32)), line)
        )
        viewer["traced"].set_object(
            g.Line(g.PointsGeometry(run.position[::10].T.astype(np.float32)),
                   g.LineBasicMaterial(color=0x2980B9, linewidth=2))
        )
        material = g.MeshLambertMaterial(color=0xC0392B, opacity=0.5, transparent=True)
        for obstacle in obstacles:
            for i, (shape, pose) in enumerate(_meshcat_obstacle(obstacle)):
                node = viewer[f"obstacles/{obstacle.name}/{i}"]
                node.set_object(shape, material)
                node.set_transform(pose)
        # Closer than meshcat's default camera; in its y-up frame, (x, z, -y) of the world.
        viewer["/Cameras/default/rotated/<object>"].set_property("position", [1.2, 0.9, 1.0])
        viewer.set_animation(movie, play=True, repetitions=1)  # the controls loop it
        data = {"method": method or "(unnamed)", "duration": (len(samples) - 1) / fps,
                "step": 1.0 / fps}
        controls = REPLAY_CONTROLS.replace("__DATA__", json.dumps(data).replace("<", "\\u003c"))
        html = str(viewer.static_html())
        end = html.rindex("</body>")
        return html[:end] + controls + html[end:]
    finally:
        process = getattr(viewer.window, "server_proc", None)
        if process is not None:
            process.kill()
            process.wait()


def write_replay(
    run: RunResult, urdf: Path, package_dirs: Sequence[Path], path: Path,
    obstacles: Sequence[Obstacle] = (), method: str = "",
) -> Path:
    """Write the HTML replay of a URDF arm's run (of `method`) to `path` atomically; return
    the path."""
    visual = visual_model(urdf, _pinocchio_model(run.model, "an HTML replay"), package_dirs)
    html = replay_html(run, visual, obstacles, method=method)
    write_text_atomic(path, html)
    return path


def scenario_urdf(raw: dict, scenario_path: Path) -> tuple[Path, list[Path]] | None:
    """Return (URDF, package dirs) of a scenario's robot table, None if it has no URDF."""
    robot = raw.get("robot", {})
    if robot.get("type") != "urdf":
        return None
    if "example_robot" in robot:
        from clikqp.models.robot_data import example_robot_package_dir, example_robot_urdf

        try:
            urdf = example_robot_urdf(str(robot["example_robot"]))
        except ModelInputError as exc:
            raise OutputError(f"replay: {exc}") from exc
        return urdf, [example_robot_package_dir().parent.parent]
    urdf = Path(str(robot.get("urdf", "")))
    if not urdf.is_absolute():
        urdf = scenario_path.parent / urdf
    return urdf, [urdf.parent, urdf.parent.parent, urdf.parent.parent.parent]


def animate_scenario(
    scenario: Any,
    runs: dict[str, RunResult],
    out: Path,
    view: tuple[float, float] | None = None,
    say: Callable[[str], object] = print,
    progress: bool = True,
    chosen: bool = False,
) -> list[Path]:
    """Write animation.gif (and .mp4 with ffmpeg, replay.html for a URDF arm) into `out`.

    Args:
        scenario: the scenario the runs are of (its obstacles, robot table and path).
        runs: the runs by method name.
        out: the output folder.
        view: (elevation, azimuth) deg of 3-D panels (default: from the motion).
        say: prints one line on stdout.
        progress: progress bars on stderr.
        chosen: the methods were chosen (`--methods`): one panel each. Otherwise methods
            that move alike (MOTION_TOLERANCE) share a panel, at most MAX_PANELS of the
            most different motions are drawn, and `say` tells which.

    Returns:
        The files written.
    """
    obstacles = scenario.collision.obstacles if scenario.collision is not None else ()
    ffmpeg = mpl_animation.writers.is_available("ffmpeg")
    if not ffmpeg:
        say("ffmpeg not found: the animation is written as GIF only (no MP4)")
    drawn, titles = runs, None
    model = next(iter(runs.values())).model
    if view is not None and model is not None and is_planar(model):
        say("--view not used: a planar arm is drawn in its x-y plane")
    if not chosen and len(runs) > 1:
        groups = distinct_motions(runs)
        leads = most_different(groups, runs, MAX_PANELS)
        drawn = {name: runs[name] for name in leads}
        titles = {name: name + (f" and {len(groups[name]) - 1} alike" if groups[name][1:]
                                else "") for name in leads}
        left = [name for name in groups if name not in leads]
        alike = "; ".join(f"{', '.join(group[1:])} as {lead}" for lead, group in groups.items()
                          if group[1:])
        say(f"animation.gif: {len(groups)} distinct motions among {len(runs)} methods "
            f"(within {1e3 * MOTION_TOLERANCE:g} mm)" + (f"; {alike}" if alike else "")
            + (f"; the {len(leads)} most different drawn, not {', '.join(left)} "
               "(--methods picks which)" if left else ""))
    rendered = render(drawn, out / "animation.gif", obstacles, view, progress=progress,
                      mp4=ffmpeg, titles=titles)
    written = [rendered.path] + ([rendered.mp4] if rendered.mp4 else [])
    source = scenario_urdf(scenario.raw, Path(scenario.path))
    if source is not None:
        name, run = next(iter(runs.items()))
        written.append(write_replay(run, *source, out / "replay.html", obstacles, name))
        say(f"replay.html replays '{name}' (the first method; --methods picks another)")
    return written
