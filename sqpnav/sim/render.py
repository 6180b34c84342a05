"""Episode animations and benchmark metric plots (matplotlib, optional extra ``plot``).

:func:`render_episode` animates an :class:`~sqpnav.sim.world.EpisodeLog`
recorded with ``record_decisions=True``: robot (filled, with heading), goal,
humans (numbered; grey and dotted while hidden from the robot by a wall), walls, the
robot's global route (dotted), the robot's trail, and, when the policy exposes
them, the planned trajectory and the predicted 2σ ellipses of every obstacle
at a few stages of the horizon. ``.gif`` uses ``PillowWriter``; ``.mp4`` uses
ffmpeg when it is installed.

:func:`plot_metrics` draws bar charts with 95 % CI error bars from the
``summary`` list of a ``bench crowd`` JSON report.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from sqpnav._validation import FloatArray
from sqpnav.errors import ConfigError
from sqpnav.sim.world import EpisodeLog

__all__ = ["ellipse_2sigma", "plot_metrics", "render_episode"]


def _pyplot() -> Any:
    from sqpnav.viz import require_matplotlib

    try:
        return require_matplotlib()
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ConfigError(str(exc)) from exc


def ellipse_2sigma(cov: FloatArray) -> tuple[float, float, float]:
    """Width, height [m] and angle [deg] of the 2σ ellipse of a 2×2 covariance."""
    w, v = np.linalg.eigh(0.5 * (cov + cov.T))
    w = np.clip(w, 0.0, None)
    angle = math.degrees(math.atan2(v[1, 1], v[0, 1]))
    return 4.0 * math.sqrt(w[1]), 4.0 * math.sqrt(w[0]), angle


def render_episode(
    log: EpisodeLog,
    out: str | Path,
    fps: int | None = None,
    title: str = "",
    ellipse_stages: Sequence[int] | None = None,
    frame_step: int = 1,
    dpi: float | None = None,
) -> Path:
    """Write an animation of ``log`` to ``out`` (``.gif`` or ``.mp4``).

    Parameters
    ----------
    log : EpisodeLog
        Recorded with ``record_decisions=True`` to show plans and predictions.
    out : str or os.PathLike
        Output file; the suffix selects the writer.
    fps : int, optional
        Frames per second (default: real time, ``1/dt``).
    ellipse_stages : sequence of int, optional
        Prediction stages whose 2σ ellipses are drawn (default: 4 evenly
        spaced stages of the horizon).
    frame_step : int
        Draw every ``frame_step``-th step (the last one always); with the
        default ``fps`` the animation still runs in real time. Smaller files.
    dpi : float, optional
        Resolution of the frames (default: matplotlib's figure dpi).
    """
    plt = _pyplot()
    from matplotlib import animation
    from matplotlib.patches import Circle, Ellipse, Polygon

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ConfigError(f"out must end in .gif or .mp4, got {str(out)!r}")
    if suffix == ".mp4" and not animation.writers.is_available("ffmpeg"):
        raise ConfigError("mp4 output needs ffmpeg on PATH; use a .gif file instead")
    if isinstance(frame_step, bool) or not isinstance(frame_step, int) or frame_step < 1:
        raise ConfigError(f"frame_step must be a positive integer, got {frame_step!r}")
    fps = fps or max(1, round(1.0 / (log.dt * frame_step)))
    parts = [log.robot_states[:, :2], log.human_positions.reshape(-1, 2), log.goal[None]]
    if log.walls and len(log.walls) > 2:  # a room or a building: show all of it
        parts.append(np.vstack(log.walls))
    pts = np.vstack(parts)
    pts = pts[np.isfinite(pts).all(axis=1)]  # recorded people are NaN while absent
    lo = pts.min(axis=0) - 1.0
    hi = pts.max(axis=0) + 1.0
    span = hi - lo
    fig, ax = plt.subplots(figsize=(6.5, max(3.0, min(9.0, 6.5 * span[1] / max(span[0], 1e-9)))))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    for poly in log.walls:
        ax.add_patch(Polygon(poly, closed=True, color="0.4"))
    if log.route is not None:
        ax.plot(log.route[:, 0], log.route[:, 1], color="0.6", lw=1.0, ls=":", label="route")
    ax.plot(*log.goal, marker="*", color="red", markersize=14, linestyle="none", label="goal")
    robot = Circle(tuple(log.robot_states[0, :2]), log.robot_radius, color="gold", zorder=5)
    ax.add_patch(robot)
    (heading,) = ax.plot([], [], color="k", lw=1.5, zorder=6)
    (trail,) = ax.plot([], [], color="goldenrod", lw=1.0)
    (plan_line,) = ax.plot([], [], color="tab:green", lw=1.5, ls="--", label="plan")
    m = log.human_positions.shape[1]
    humans = [
        Circle(
            tuple(np.nan_to_num(log.human_positions[0, j])),
            float(log.human_radii[j]),
            fill=False,
            color="tab:blue",
        )
        for j in range(m)
    ]
    labels = [ax.text(0, 0, str(j), fontsize=8, ha="center", va="center") for j in range(m)]
    for h in humans:
        ax.add_patch(h)
    ellipses: list[Any] = []
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top")
    ax.set_title(title or f"{log.outcome} at {log.time:.2f} s")
    ax.legend(loc="upper right", fontsize=8)
    n_frames = log.robot_states.shape[0]

    def update(k: int) -> list[Any]:
        x, y, th = log.robot_states[k]
        robot.center = (x, y)
        heading.set_data(
            [x, x + log.robot_radius * math.cos(th)], [y, y + log.robot_radius * math.sin(th)]
        )
        trail.set_data(log.robot_states[: k + 1, 0], log.robot_states[: k + 1, 1])
        for j in range(m):
            here = bool(np.isfinite(log.human_positions[k, j]).all())
            humans[j].set_visible(here)
            labels[j].set_visible(here)
            if here:
                seen = k >= log.in_sight.shape[0] or bool(log.in_sight[k, j])
                humans[j].set_linestyle("-" if seen else ":")
                humans[j].set_color("tab:blue" if seen else "0.6")
                humans[j].center = tuple(log.human_positions[k, j])
                labels[j].set_position(tuple(log.human_positions[k, j]))
        for e in ellipses:
            e.remove()
        ellipses.clear()
        dec = log.decisions[k] if k < len(log.decisions) else None
        if dec is not None and dec.planned_states is not None:
            plan_line.set_data(dec.planned_states[:, 0], dec.planned_states[:, 1])
        else:
            plan_line.set_data([], [])
        if dec is not None and dec.prediction is not None and dec.prediction.num_obstacles:
            pred = dec.prediction
            n = pred.horizon
            stages = ellipse_stages or sorted(
                {max(1, round(n * f)) for f in (0.25, 0.5, 0.75, 1.0)}
            )
            for j in range(pred.num_obstacles):
                for s in stages:
                    if s > n:
                        continue
                    w, h, ang = ellipse_2sigma(np.asarray(pred.covariances[j, s]))
                    e = Ellipse(
                        tuple(pred.means[j, s]),
                        w,
                        h,
                        angle=ang,
                        fill=False,
                        color="tab:red",
                        alpha=0.25 + 0.5 * s / max(n, 1),
                        lw=0.8,
                    )
                    ax.add_patch(e)
                    ellipses.append(e)
        clock.set_text(f"t = {k * log.dt:.2f} s")
        return [robot, heading, trail, plan_line, clock, *humans, *labels, *ellipses]

    frames = list(range(0, n_frames, frame_step))
    if frames[-1] != n_frames - 1:
        frames.append(n_frames - 1)
    anim = animation.FuncAnimation(fig, update, frames=frames, interval=1000 / fps, blit=False)
    writer = (
        animation.PillowWriter(fps=fps) if suffix == ".gif" else animation.FFMpegWriter(fps=fps)
    )
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=writer, dpi=dpi)
    plt.close(fig)
    return out


def plot_metrics(summary: Sequence[dict[str, Any]], out: str | Path) -> Path:
    """Bar charts of outcome rates and navigation time with 95 % CI error bars.

    Parameters
    ----------
    summary : sequence of dict
        The ``summary`` list of a ``bench crowd`` JSON report.
    out : str or os.PathLike
        Image file (any matplotlib format, e.g. ``.png``).
    """
    plt = _pyplot()
    if not summary:
        raise ConfigError("summary is empty: nothing to plot")
    multi_sc = len({x["scenario"] for x in summary}) > 1
    multi_h = len({x["humans"] for x in summary}) > 1
    labels = [
        " ".join(
            [str(s["planner"])]
            + ([str(s["scenario"])] if multi_sc else [])
            + ([f"M={s['humans']}"] if multi_h else [])
        )
        for s in summary
    ]
    fig, axes = plt.subplots(3, 1, figsize=(max(6.0, 0.8 * len(summary) + 3.0), 11))
    x = np.arange(len(summary))

    def bars(ax: Any, keys: Sequence[str], title: str, ylabel: str) -> None:
        width = 0.8 / len(keys)
        for i, key in enumerate(keys):
            vals = np.array(
                [np.nan if s.get(key) is None else s[key] for s in summary], dtype=float
            )
            ci = [s.get(f"{key}_ci") or [None, None] for s in summary]
            lo = np.array([np.nan if c[0] is None else c[0] for c in ci], dtype=float)
            hi = np.array([np.nan if c[1] is None else c[1] for c in ci], dtype=float)
            err = np.clip(np.vstack([np.nan_to_num(vals - lo), np.nan_to_num(hi - vals)]), 0, None)
            ax.bar(
                x + (i - (len(keys) - 1) / 2) * width,
                np.nan_to_num(vals),
                width,
                yerr=err,
                capsize=3,
                label=key,
            )
        ax.set_xticks(x, labels, fontsize=8, rotation=30, ha="right")
        ax.set_title(title)
        ax.set_ylabel(ylabel)
        if len(keys) > 1:
            ax.legend(fontsize=8)

    bars(axes[0], ["success", "collision", "timeout"], "outcome rates (Wilson 95% CI)", "rate")
    axes[0].set_ylim(0, 1)
    bars(axes[1], ["nav_time"], "navigation time, successes (t 95% CI)", "[s]")
    bars(axes[2], ["min_distance"], "min distance to humans (t 95% CI)", "[m]")
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out
