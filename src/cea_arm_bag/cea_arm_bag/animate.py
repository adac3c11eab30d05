"""An animation of a recorded run: the arm in 3D, its tool trail, the goal and plan, time and motion.

Drawn from the bag's ``joint_states`` with the same geometry as the live markers
(``cea_arm_model.arm_geometry``): the links along the MDH path, the joints coloured by
their distance to the limits (green far, red at a limit) with their axes z_i, the tool
O_E and its fading trail, the newest planned tool path (``planned_trajectory``, or
``joint_trajectory`` in older bags: ``run_data.plan_topic``) and goal
(``cartesian_goal``, or the tool position of a ``joint_goal``) when recorded, the run's
time and the current motion (one per goal). Positions [m] in frame 0 (``base``).

Times are ``joint_states`` stamps [s] counted from the first one; a goal or plan shows
from the stamp of the newest state recorded before it (log times), so bags recorded on
the simulated or the system clock both line up. Each output frame advances ``speed /
fps`` s of the run and shows the newest state at or before its time.

Output: GIF (Pillow); MP4 too when asked and ffmpeg is on the PATH (the frames piped to it, H.264).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cea_arm_model.arm_geometry import (
    GOAL_RGBA, LINK_RGBA, PLAN_RGBA, TOOL_RGBA, arm_pose, limit_colour, reach, sample_indices, tool_path, trail_alpha,
)
from cea_arm_model.progress import Progress

from .errors import BagError
from .reader import BagReader
from .run_data import load_joint_stream, plan_topic, stream_topic

#: Frame size [inches] and resolution [dpi]: 800 x 480 pixels.
FIGSIZE, DPI = (8.0, 4.8), 100
#: Camera elevation and azimuth [deg] (matplotlib's view_init).
VIEW = (25.0, -130.0)
#: Most points of a drawn trail or plan.
MAX_PATH_POINTS = 120
#: GIF frame durations are whole hundredths of a second: fps above 50 cannot be shown.
MAX_FPS = 50.0
LINK_COLOUR, TOOL_COLOUR, PLAN_COLOUR, GOAL_COLOUR = LINK_RGBA[:3], TOOL_RGBA[:3], PLAN_RGBA[:3], GOAL_RGBA[:3]


@dataclass
class RunView:
    """What the animation draws: ``t`` (N,) [s] from the first state, ``q`` (N, 6) [rad],
    ``goals`` [(t [s], tool position (3,) [m], label of the motion it starts)], ``plans`` [(t [s], tool path (K, 3) [m])]."""

    t: np.ndarray
    q: np.ndarray
    goals: list = field(default_factory=list)
    plans: list = field(default_factory=list)


def _fmt(values) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in values) + ")"


def read_run_view(bag: BagReader, params, namespace: str = "/") -> RunView:
    """The states, goals and plans of ``<namespace>/...`` in ``bag``; BagError when joint_states
    is missing, empty or lacks one of the joints."""
    topic = stream_topic(bag, "joint_states", namespace)
    if topic is None:
        raise BagError(f"{bag.path}: no joint_states topic under namespace '{namespace}' "
                       f"(has: {', '.join(sorted(bag.topics)) or 'none'})")
    js = load_joint_stream(bag, topic, params.joint_names)
    if len(js.t) == 0:
        raise BagError(f"{bag.path}: {topic} holds no message")
    if not np.all(np.isfinite(js.position)):
        raise BagError(f"{topic}: positions hold NaN or missing values")
    log_times = np.fromiter((log for _topic, log, _pub, _data in bag.messages([topic])), dtype=np.int64)
    t0 = js.t[0]

    def run_time(log_time: int) -> float:
        k = max(0, int(np.searchsorted(log_times, log_time, side="right")) - 1)
        return float(js.t[k] - t0)

    view = RunView(t=js.t - t0, q=js.position)
    events = []
    for name in ("joint_goal", "cartesian_goal", "plan"):
        ev_topic = plan_topic(bag, namespace) if name == "plan" else stream_topic(bag, name, namespace)
        if ev_topic is not None:
            events += [(log, name, msg) for log, msg in bag.deserialized(ev_topic)]
    names = list(params.joint_names)
    for log, name, msg in sorted(events, key=lambda e: e[0]):
        t = run_time(log)
        if name == "joint_goal" and len(msg.positions) == 6:
            q = np.asarray(msg.positions, dtype=float)
            duration = msg.time_from_start.sec + 1e-9 * msg.time_from_start.nanosec
            how = f"in {duration:g} s" if duration > 0 else "minimum time"
            view.goals.append((t, tool_path(params, q[None, :])[0], f"joint move to q = {_fmt(q)} rad, {how}"))
        elif name == "cartesian_goal":
            p = np.array([msg.point.x, msg.point.y, msg.point.z])
            view.goals.append((t, p, f"straight line to {_fmt(p)} m"))
        elif name == "plan" and msg.points and set(names) <= set(msg.joint_names):
            order = [list(msg.joint_names).index(j) for j in names]
            rows = np.array([np.asarray(p.positions, dtype=float)[order] for p in msg.points])
            view.plans.append((t, tool_path(params, rows, MAX_PATH_POINTS)))
    return view


def frame_times(start: float, end: float, fps: float, speed: float) -> np.ndarray:
    """Run times [s] of the frames: from ``start`` to ``end`` every ``speed / fps`` s (end included)."""
    step = speed / fps
    n = int(np.floor((end - start) / step + 1e-9)) + 1
    return start + step * np.arange(n)


def _newest(items, t: float):
    """The last of ``items`` [(t_i, ...)] with t_i <= t, or None."""
    found = None
    for item in items:
        if item[0] <= t:
            found = item
    return found


def _bounds(points: np.ndarray, scale: float) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    centre, half = (lo + hi) / 2, np.maximum((hi - lo) / 2, 0.15 * scale) + 0.08 * scale
    lo, hi = centre - half, centre + half
    lo[2] = min(lo[2], 0.0)
    return lo, hi


def animate(view: RunView, params, output: Path, *, fps: float = 15.0, speed: float = 1.0, start: float = 0.0,
            end: float | None = None, trail: float = 2.0, view_angles: tuple = VIEW, mp4: bool = False,
            title: str = "", stream=None) -> list[Path]:
    """Write the animation of ``view`` to ``output`` (.gif) and, if ``mp4`` and ffmpeg exists, next to
    it as .mp4; returns the files written. ``start``/``end``: window [s] of the run; ``trail``:
    length of the tool trail [s]; ``view_angles``: camera (elevation, azimuth) [deg] as matplotlib's
    ``view_init``; a progress bar goes to ``stream`` (default stderr)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from mpl_toolkits.mplot3d.art3d import Line3DCollection
    from PIL import Image

    stream = sys.stderr if stream is None else stream
    if not 0 < fps <= MAX_FPS:
        raise BagError(f"--fps must be in (0, {MAX_FPS:g}], got {fps}")
    if not speed > 0:
        raise BagError(f"--speed must be > 0, got {speed}")
    if not trail >= 0:
        raise BagError(f"--trail must be >= 0, got {trail}")
    t_last = float(view.t[-1])
    if start > t_last:
        raise BagError(f"--start {start:g} s is after the run's last state at {t_last:.3f} s")
    end = t_last if end is None else end
    if not 0 <= start < end:
        raise BagError(f"time window: need 0 <= --start < --end, got start {start:g} s, end {end:.3f} s")
    end = min(end, t_last)
    output = Path(output)
    if output.suffix.lower() != ".gif":
        raise BagError(f"{output}: the output must be a .gif file (MP4: add --mp4)")
    output.parent.mkdir(parents=True, exist_ok=True)

    times = frame_times(start, end, fps, speed)
    shown = (view.t >= start - trail) & (view.t <= end)
    pose = arm_pose(params, view.q[shown])                 # batched: every state of the window
    t_shown = view.t[shown]
    scale = reach(params)
    extra = [g[1][None, :] for g in view.goals] + [p[1] for p in view.plans]
    lo, hi = _bounds(np.vstack([pose.path.reshape(-1, 3), *extra]), scale)

    fig = plt.figure(figsize=FIGSIZE, dpi=DPI)
    ax = fig.add_subplot(projection="3d")
    ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo)
    ax.view_init(elev=view_angles[0], azim=view_angles[1])
    ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_zlabel("z [m]")
    ax.tick_params(labelsize=7)
    ax.set_position((0.0, 0.08, 0.74, 0.82))
    if title:
        fig.suptitle(title, fontsize=9, y=0.985)
    (plan_line,) = ax.plot([], [], [], "--", color=PLAN_COLOUR, lw=1.5)
    trail_lines = Line3DCollection([np.zeros((2, 3))], linewidths=2.0)   # segments set per frame
    ax.add_collection3d(trail_lines, autolim=False)
    (link_line,) = ax.plot([], [], [], "-", color=LINK_COLOUR, lw=7, solid_capstyle="round")
    axis_lines = [ax.plot([], [], [], "-", lw=2.5)[0] for _ in range(6)]
    joint_dots = [ax.plot([], [], [], "o", ms=8, mec="k", mew=0.5)[0] for _ in range(6)]
    (tool_dot,) = ax.plot([], [], [], "o", color=TOOL_COLOUR, ms=7, mec="k", mew=0.5)
    (goal_dot,) = ax.plot([], [], [], "*", color=GOAL_COLOUR, ms=14, mec="k", mew=0.5)
    ax.plot([0], [0], [0], "s", color="k", ms=6)
    legend = [Line2D([], [], color=LINK_COLOUR, lw=5, label="links"),
              Line2D([], [], ls="", marker="o", color=limit_colour(1.0), mec="k", label="joint far from its limits"),
              Line2D([], [], ls="", marker="o", color=limit_colour(0.0), mec="k", label="joint at a limit"),
              Line2D([], [], ls="", marker="o", color=TOOL_COLOUR, mec="k", label="tool and its trail"),
              Line2D([], [], ls="--", color=PLAN_COLOUR, label="planned tool path"),
              Line2D([], [], ls="", marker="*", ms=10, color=GOAL_COLOUR, mec="k", label="goal")]
    fig.legend(handles=legend, loc="center right", fontsize=8, framealpha=0.7)
    clock_text = fig.text(0.02, 0.955, "", fontsize=9, family="monospace")
    motion_text = fig.text(0.02, 0.915, "", fontsize=8)
    # Blitting: the axes, panes and ticks never change (fixed view), so they are drawn once and
    # each frame redraws only these, in this order, on a copy of that background.
    animated = [plan_line, trail_lines, link_line, *axis_lines, *joint_dots, tool_dot, goal_dot, clock_text,
                motion_text]
    for artist in animated:
        artist.set_animated(True)
    axis_length = scale / 8

    def draw(t: float) -> None:
        k = max(0, int(np.searchsorted(t_shown, t, side="right")) - 1)
        path = pose.path[k]
        link_line.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
        for i in range(6):
            o, z, c = pose.origins[k, i + 1], pose.axes[k, i], pose.colours[k, i]
            end_point = o + axis_length * z
            axis_lines[i].set_data_3d([o[0], end_point[0]], [o[1], end_point[1]], [o[2], end_point[2]])
            axis_lines[i].set_color(c)
            joint_dots[i].set_data_3d([o[0]], [o[1]], [o[2]])
            joint_dots[i].set_color(c)
        tool = pose.tool[k]
        tool_dot.set_data_3d([tool[0]], [tool[1]], [tool[2]])
        first = int(np.searchsorted(t_shown, t - trail, side="left"))
        pts = pose.tool[first:k + 1]
        pts = pts[sample_indices(len(pts), MAX_PATH_POINTS)] if len(pts) >= 2 else pts
        segments = np.stack([pts[:-1], pts[1:]], axis=1) if len(pts) >= 2 else np.zeros((0, 2, 3))
        rgba = np.tile(matplotlib.colors.to_rgba(TOOL_COLOUR), (len(segments), 1))
        rgba[:, 3] = trail_alpha(len(segments))
        trail_lines.set_segments(segments)
        trail_lines.set_color(rgba)
        plan = _newest(view.plans, t)
        plan_xyz = plan[1] if plan is not None else np.zeros((0, 3))
        plan_line.set_data_3d(plan_xyz[:, 0], plan_xyz[:, 1], plan_xyz[:, 2])
        goal = _newest(view.goals, t)
        goal_xyz = goal[1][None, :] if goal is not None else np.zeros((0, 3))
        goal_dot.set_data_3d(goal_xyz[:, 0], goal_xyz[:, 1], goal_xyz[:, 2])
        clock_text.set_text(f"t = {t:6.3f} s   x{speed:g}")
        motion = sum(g[0] <= t for g in view.goals)
        motion_text.set_text(f"motion {motion}/{len(view.goals)}: {goal[2]}" if goal is not None
                             else "before the first goal")
        fig.canvas.restore_region(background)
        trail_lines.do_3d_projection()          # a 3D collection projects outside its draw
        for artist in animated:
            fig.draw_artist(artist)

    written = [output]
    ffmpeg = shutil.which("ffmpeg") if mp4 else None
    if mp4 and ffmpeg is None:
        print("bag animate: note: ffmpeg is not on the PATH: MP4 skipped, GIF only", file=stream)
    encoder = None
    if ffmpeg is not None:
        width, height = fig.canvas.get_width_height()
        encoder = subprocess.Popen(
            [ffmpeg, "-loglevel", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{width}x{height}",
             "-r", f"{fps:g}", "-i", "-", "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(output.with_suffix(".mp4"))],
            stdin=subprocess.PIPE)
        written.append(output.with_suffix(".mp4"))
    fig.canvas.draw()
    background = fig.canvas.copy_from_bbox(fig.bbox)
    images = []
    try:
        with Progress(len(times), f"animate {output.name}", stream=stream) as bar:
            for n, t in enumerate(times):
                draw(float(t))
                rgb = np.ascontiguousarray(np.asarray(fig.canvas.buffer_rgba())[..., :3])
                images.append(Image.fromarray(rgb).quantize(colors=255, method=Image.Quantize.FASTOCTREE,
                                                            dither=Image.Dither.NONE))
                if encoder is not None:
                    encoder.stdin.write(rgb.tobytes())
                bar.update(n + 1)
    finally:
        plt.close(fig)
        if encoder is not None:
            encoder.stdin.close()
            if encoder.wait() != 0:
                raise BagError(f"ffmpeg failed (exit {encoder.returncode}) writing {output.with_suffix('.mp4')}")
    # GIF durations are whole hundredths of a second: round the frame start times, not each duration.
    starts = np.rint(np.arange(len(images) + 1) * 100.0 / fps) * 10
    images[0].save(output, save_all=True, append_images=images[1:], duration=np.diff(starts).astype(int).tolist(),
                   loop=0)
    return written


def animate_bag(bag_path, params, output, *, namespace: str = "/", **options) -> list[Path]:
    """``read_run_view`` of the bag at ``bag_path``, then ``animate`` (options as there)."""
    with BagReader(bag_path) as bag:
        view = read_run_view(bag, params, namespace)
    return animate(view, params, output, title=Path(bag_path).name, **options)
