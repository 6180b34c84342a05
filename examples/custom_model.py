"""A custom dynamics model: the unicycle integrated exactly along its arc.

    python examples/custom_model.py [--v 1.0] [--w 1.5] [--dt 0.25] [--out FILE.png] [--no-plot]

sqpnav's ``Unicycle`` is forward Euler: it moves along the current heading for ``dt``,
then turns. A real differential-drive robot driving ``(v, ω)`` for ``dt`` follows a
circular arc. This script writes that model against the ``sqpnav.models.DynamicsModel``
protocol by subclassing ``sqpnav.models.VelocityUnicycle`` (which supplies the limits,
projection, braking and pursuit rollouts of a ``[v, ω]`` unicycle) with ``name``,
``step``, ``jacobians``, ``a_pattern``, ``b_pattern`` (the position first in the
state; sqpnav ships the same model as ``sqpnav.models.ArcUnicycle``, see
docs/models.md), checks its exact Jacobians against central finite
differences (the derivation is the same as for the Euler unicycle in docs/theory.md,
"Linearization and the SQP loop"), and compares both models on one constant turn: at
``dt = 0.25`` s the Euler rollout drifts from the arc the robot really drives. When the
planner accepts a model (``Planner(config, model=...)``), it also plans with this one.
The figure shows the two rollouts.
"""

from __future__ import annotations

import argparse
import inspect

import numpy as np

import sqpnav
from sqpnav.models import DynamicsModel, VelocityUnicycle

# ---------------------------------------------------------------- parameters
STEPS = 12  # rollout length of the comparison
SMALL_TURN = 1e-4  # below this |ω·dt| [rad] the arc functions use their Taylor series
FD_STEP = 1e-6  # central-difference step
SEED = 0


def _arc_functions(a: np.ndarray) -> tuple[np.ndarray, ...]:
    """S = sin(a)/a, C = (1 − cos a)/a and their derivatives, stable at a = 0."""
    small = np.abs(a) < SMALL_TURN
    safe = np.where(small, 1.0, a)
    S = np.where(small, 1.0 - a**2 / 6.0, np.sin(safe) / safe)
    C = np.where(small, a / 2.0 - a**3 / 24.0, (1.0 - np.cos(safe)) / safe)
    dS = np.where(small, -a / 3.0, (safe * np.cos(safe) - np.sin(safe)) / safe**2)
    dC = np.where(small, 0.5 - a**2 / 8.0, (safe * np.sin(safe) - 1.0 + np.cos(safe)) / safe**2)
    return S, C, dS, dC


class ExactArcUnicycle(VelocityUnicycle):
    """Unicycle ``[px, py, θ]``, ``[v, ω]``, integrated exactly for constant controls.

    ``Δp = v·dt·[cos θ·S − sin θ·C, sin θ·S + cos θ·C]`` with ``a = ω·dt``,
    ``S = sin a / a``, ``C = (1 − cos a)/a``; ``θ⁺ = θ + a``. As ``ω → 0`` it tends to the
    straight line, and for small ``dt`` to the Euler unicycle.
    """

    name = "example_exact_arc"
    nx = 3
    nu = 2

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """Next states (..., 3) [m, m, rad] for states (..., 3) and controls (..., 2)."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        th, v, a = x[..., 2], u[..., 0], u[..., 1] * dt
        S, C, _, _ = _arc_functions(a)
        c, s = np.cos(th), np.sin(th)
        return np.stack(
            [x[..., 0] + v * dt * (c * S - s * C), x[..., 1] + v * dt * (s * S + c * C), th + a],
            axis=-1,
        )

    def jacobians(self, x: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``A`` (..., 3, 3) and ``B`` (..., 3, 2) at ``(x, u)``."""
        x, u = np.asarray(x, dtype=float), np.asarray(u, dtype=float)
        th, v, a = x[..., 2], u[..., 0], u[..., 1] * dt
        S, C, dS, dC = _arc_functions(a)
        c, s = np.cos(th), np.sin(th)
        dx, dy = v * dt * (c * S - s * C), v * dt * (s * S + c * C)
        A = np.zeros((*th.shape, 3, 3))
        A[..., 0, 0] = A[..., 1, 1] = A[..., 2, 2] = 1.0
        A[..., 0, 2], A[..., 1, 2] = -dy, dx
        B = np.zeros((*th.shape, 3, 2))
        B[..., 0, 0], B[..., 1, 0] = dt * (c * S - s * C), dt * (s * S + c * C)
        B[..., 0, 1] = v * dt**2 * (c * dS - s * dC)
        B[..., 1, 1] = v * dt**2 * (s * dS + c * dC)
        B[..., 2, 1] = dt
        return A, B

    def a_pattern(self) -> tuple[tuple[int, int], ...]:
        """Entries of ``A`` that can be nonzero."""
        return ((0, 0), (0, 2), (1, 1), (1, 2), (2, 2))

    def b_pattern(self) -> tuple[tuple[int, int], ...]:
        """Entries of ``B`` that can be nonzero."""
        return ((0, 0), (0, 1), (1, 0), (1, 1), (2, 1))


def finite_difference_error(model: ExactArcUnicycle, dt: float, rng: np.random.Generator) -> float:
    """Largest |analytic − central-difference| entry of A and B over random points."""
    worst = 0.0
    for _ in range(50):
        x = rng.normal(size=3)
        u = np.array([rng.uniform(-1.5, 1.5), rng.choice([0.0, 1e-7, rng.uniform(-3, 3)])])
        A, B = model.jacobians(x, u, dt)
        for i in range(3):
            e = np.eye(3)[i] * FD_STEP
            col = (model.step(x + e, u, dt) - model.step(x - e, u, dt)) / (2 * FD_STEP)
            worst = max(worst, float(np.abs(col - A[:, i]).max()))
        for i in range(2):
            e = np.eye(2)[i] * FD_STEP
            col = (model.step(x, u + e, dt) - model.step(x, u - e, dt)) / (2 * FD_STEP)
            worst = max(worst, float(np.abs(col - B[:, i]).max()))
    return worst


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    ap.add_argument("--v", type=float, default=1.0, help="speed of the turn [m/s]")
    ap.add_argument("--w", type=float, default=1.5, help="turn rate [rad/s]")
    ap.add_argument("--dt", type=float, default=0.25, help="step [s]")
    ap.add_argument("--out", default="custom_model.png", help="figure path (PNG)")
    ap.add_argument("--no-plot", action="store_true", help="print only, no figure")
    args = ap.parse_args(argv)

    model = ExactArcUnicycle()
    print("implements DynamicsModel:", isinstance(model, DynamicsModel))
    err = finite_difference_error(model, args.dt, np.random.default_rng(SEED))
    print(f"largest Jacobian error against central differences: {err:.1e}")

    # one constant turn: the exact arc stays on its circle, Euler spirals outward
    u = np.array([args.v, args.w])
    arc, euler = [np.zeros(3)], [np.zeros(3)]
    for _ in range(STEPS):
        arc.append(model.step(arc[-1], u, args.dt))
        euler.append(sqpnav.Unicycle().step(euler[-1], u, args.dt))
    arc_xy, euler_xy = np.array(arc)[:, :2], np.array(euler)[:, :2]
    radius = args.v / args.w
    centre = np.array([0.0, radius])
    on_circle = np.abs(np.linalg.norm(arc_xy - centre, axis=1) - radius).max()
    print(f"exact arc: largest distance from the circle of radius {radius:.3f} m: {on_circle:.1e}")
    drift = np.linalg.norm(arc_xy[-1] - euler_xy[-1])
    print(f"Euler end point after {STEPS} steps is {drift:.3f} m from the arc's")

    if "model" in inspect.signature(sqpnav.Planner).parameters:
        # no wall-clock time budget: with the default (dt / 2) a loaded machine cuts the
        # plan short (status deadline) and the printed status would depend on the load
        config = sqpnav.PlannerConfig(horizon=10, dt=args.dt, time_budget_ms=None)
        planner = sqpnav.Planner(config, model=model)
        result = planner.plan(np.zeros(3), np.array([3.0, 1.0]))
        print(f"plan with the arc model: {result.status.value}, control {result.control}")
    else:
        print("this version of sqpnav's Planner takes no model argument: not planning with it")

    if args.no_plot:
        return
    from sqpnav.viz import require_matplotlib

    plt = require_matplotlib()
    fig, ax = plt.subplots(figsize=(6, 5))
    t = np.linspace(0.0, 2 * np.pi, 200)
    ax.plot(centre[0] + radius * np.sin(t), centre[1] - radius * np.cos(t), color="0.8", lw=4)
    ax.plot(*arc_xy.T, "o-", color="C0", label="exact arc (this model)")
    ax.plot(*euler_xy.T, "s--", color="C3", label="forward Euler (sqpnav.Unicycle)")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"v = {args.v} m/s, ω = {args.w} rad/s, dt = {args.dt} s")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
