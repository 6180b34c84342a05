"""The deterministic problem set of ``sqpnav bench qp``: planner QPs from seeded scenarios.

Two families:

* ``step-…``: one QP assembled by :class:`~sqpnav.qp.QPBuilder` from seeded
  step data: horizon ``N``, obstacle count ``M`` (capacity ``M`` + padding),
  obstacle density (spread of the obstacles around the nominal path),
  covariance shape (``iso``: round, ``ell``: elongated and rotated),
  ``near``: obstacles on the nominal path (active slacks). Solved cold.
* ``cl-…``: QPs along a closed-loop run of :class:`~sqpnav.planner.Planner`
  (``sqpnav demo``'s crossing, problem names ``cl-corridor-…``, or a random crowd
  of ``M`` people), exactly as the planner hands them to its solver, each
  twice: ``…/cold`` (no initial guess) and ``…/warm`` (the planner's
  primal-dual warm start: the previous SQP iterate, or the previous plan
  shifted by one stage).

Every problem is a pure function of its name's parameters and seed, so two
runs (or two machines) benchmark the same QPs.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from sqpnav.config import MAX_OBSTACLES, CostWeights, PlannerConfig
from sqpnav.errors import ConfigError
from sqpnav.models import Unicycle
from sqpnav.planner import Planner
from sqpnav.prediction import GaussianPrediction
from sqpnav.qp import QPBuilder, QPLayout, QuadraticProgram, StepData
from sqpnav.risk import linearize_chance_constraints, z_value
from sqpnav.solvers.base import WarmStart

__all__ = ["BenchProblem", "current_problem_name", "export_npz", "problem_set", "step_qp"]

# Old problem-name prefixes and their current spelling (renamed in 2026-12).
_RENAMED_PREFIXES: dict[str, str] = {"cl-seed-": "cl-corridor-"}


def current_problem_name(name: str) -> str:
    """The current name of a benchmark problem that a results file may spell the old way.

    Problem names that were renamed (``cl-seed-…`` became ``cl-corridor-…``)
    are mapped to their current spelling; every other name is returned as it
    is. :func:`sqpnav.bench.runner.load_results` applies it, so a results
    file written before a rename resumes and compares under the new names.

    Parameters
    ----------
    name : str
        A problem name as stored in a results file, e.g. ``cl-seed-N25-M2-s0/warm``.

    Returns
    -------
    str
        The name :func:`problem_set` uses for that problem.
    """
    for old, new in _RENAMED_PREFIXES.items():
        if name.startswith(old):
            return new + name[len(old) :]
    return name


DT = 0.1
U_LO = np.array([0.0, -1.8])
U_HI = np.array([1.2, 1.8])
RATE = np.array([0.2, 0.6])


@dataclass
class BenchProblem:
    """One benchmark problem: a planner QP and the initial guess a solver gets.

    Attributes
    ----------
    name : str
        Unique id, e.g. ``step-N25-M10-ell-near-d1-s2`` or ``cl-crowd-N25-M10-s0-q017/warm``.
    qp : QuadraticProgram
    warm : WarmStart or None
        Initial guess (``None``: cold start).
    family : str
        ``"step"`` or ``"cl"``.
    sequence : str
        Problems of one closed-loop run share it (solved in order by one session).
    params : dict
        ``N``, ``M``, capacity, and the scenario parameters.
    """

    name: str
    qp: QuadraticProgram
    warm: WarmStart | None
    family: str
    sequence: str
    params: dict = field(default_factory=dict)

    @property
    def size(self) -> tuple[int, int]:
        """``(n variables, m constraint rows)``."""
        q = self.qp
        return q.n, q.A.shape[0] + q.C.shape[0]


def _covariances(rng: np.random.Generator, M: int, N: int, shape: str) -> np.ndarray:
    if shape == "iso":
        s = rng.uniform(0.05, 0.2, M)
        base = np.einsum("m,ab->mab", s**2, np.eye(2))
        out = np.repeat(base[:, None], N, axis=1)
    else:
        ang = rng.uniform(0, np.pi, M)
        sx, sy = rng.uniform(0.15, 0.35, M), rng.uniform(0.02, 0.08, M)
        c, s_ = np.cos(ang), np.sin(ang)
        R = np.stack([np.stack([c, -s_], -1), np.stack([s_, c], -1)], -2)
        D = np.zeros((M, 2, 2))
        D[:, 0, 0], D[:, 1, 1] = sx**2, sy**2
        out = np.repeat((R @ D @ np.swapaxes(R, -1, -2))[:, None], N, axis=1)
    growth = (1.0 + 0.15 * np.arange(N)) ** 2
    return np.asarray(out * growth[None, :, None, None])


def step_qp(
    N: int, M: int, cov: str = "ell", near: bool = False, density: float = 1.0, seed: int = 0
) -> QuadraticProgram:
    """One planner QP from seeded step data (see the module docstring).

    Parameters
    ----------
    N, M : int
        Horizon and number of obstacles (capacity ``M + 2``: two padded slots).
    cov : {"iso", "ell"}
        Covariance shape.
    near : bool
        Put the obstacles on the nominal path (active slacks).
    density : float
        Obstacles per metre of nominal path, scales their spread [1/m].
    seed : int
    """
    rng = np.random.default_rng(seed)
    x0 = np.array([0.0, 0.0, rng.uniform(-0.3, 0.3)])
    goal = np.array([rng.uniform(6, 10), rng.uniform(-1, 1)])
    ubar = np.column_stack([rng.uniform(0.6, 1.2, N), rng.uniform(-0.3, 0.3, N)])
    xbar = Unicycle().rollout(x0, ubar, DT)
    ks = rng.integers(1, N + 1, M)
    spread = 0.05 if near else 1.5 / max(density, 1e-3)
    base = xbar[ks, :2] + rng.normal(size=(M, 2)) * spread
    vel = rng.normal(size=(M, 2)) * 0.6
    t = (np.arange(1, N + 1) - ks[:, None]) * DT
    means = base[:, None, :] + t[..., None] * vel[:, None, :]
    covs = _covariances(rng, M, N, cov)
    radii = rng.uniform(0.2, 0.4, M) + 0.25
    deltas = np.full((N, M), 0.05)
    hs = linearize_chance_constraints(
        xbar[1:, :2], means, covs, radii, z_value(deltas) if M else np.zeros((N, 0))
    )
    u_prev = np.array([rng.uniform(0.4, 1.0), rng.uniform(-0.2, 0.2)])
    d = goal - x0[:2]
    th_ref = float(x0[2] + (np.arctan2(d[1], d[0]) - x0[2] + np.pi) % (2 * np.pi) - np.pi)
    layout = QPLayout(N, M + 2)
    builder = QPBuilder(layout, Unicycle(), DT, CostWeights(), U_LO, U_HI, RATE)
    data = StepData(
        x0, xbar, ubar, hs.normals, hs.offsets, np.broadcast_to(goal, (N, 2)), goal, u_prev, th_ref
    )
    return builder.build(data)


@lru_cache(maxsize=32)
def _closed_loop(scenario: str, N: int, M: int, seed: int, steps: int) -> tuple:
    """(qp, warm) pairs as the planner passes them along a closed-loop run (cached)."""
    rng = np.random.default_rng(seed)
    P0 = np.diag([0.15**2, 0.15**2, 0.3**2, 0.3**2])
    if scenario == "corridor":  # the two crossers of ``sqpnav demo``
        ped = np.array([[3.0, 1.0, 0.0, -0.6], [4.0, -1.2, 0.0, 0.7]])
        goal = np.array([6.0, 0.0])
    else:  # a crowd crossing the robot's way
        ped = np.column_stack(
            [
                rng.uniform(1.5, 6.0, M),
                rng.uniform(-2.5, 2.5, M),
                rng.normal(0.0, 0.3, M),
                rng.choice([-1.0, 1.0], M) * rng.uniform(0.3, 0.8, M),
            ]
        )
        goal = np.array([7.0, 0.0])
    m = ped.shape[0]
    planner = Planner(
        # no time budget: the recorded QP sequence must not depend on the machine's load
        PlannerConfig(
            solver="clarabel",
            horizon=N,
            max_obstacles=min(max(m, 1), MAX_OBSTACLES),
            time_budget_ms=None,
        )
    )
    calls: list[tuple[QuadraticProgram, WarmStart | None]] = []
    solve = planner.backend.solve

    def record(qp: QuadraticProgram, warm: WarmStart | None = None):
        calls.append((qp, warm))
        return solve(qp, warm)

    planner.backend.solve = record  # type: ignore[method-assign]
    x = np.zeros(3)
    model = Unicycle()
    for _ in range(steps):
        pred = GaussianPrediction.constant_velocity(
            ped, [P0] * m, [0.3] * m, N, DT, q_pos=0.05, q_vel=0.05
        )
        r = planner.plan(x, goal, pred)
        x = model.step(x, r.control, DT)
        ped[:, :2] += DT * ped[:, 2:]
    return tuple(calls)


def _step_specs(quick: bool) -> list[tuple[str, dict]]:
    specs: list[tuple[str, dict]] = []
    if quick:
        grid = [
            (10, 2, "iso", False, 1.0, 0),
            (25, 5, "ell", False, 1.0, 1),
            (25, 10, "ell", True, 1.0, 2),
            (25, 10, "iso", False, 2.0, 3),
            (15, 0, "iso", False, 1.0, 4),
            (25, 3, "ell", True, 1.0, 5),
        ]
    else:
        grid = []
        seed = 0
        for N in (10, 25, 50):
            for M in (0, 2, 5, 10, 20):
                for cov in ("iso", "ell"):
                    for near in (False, True):
                        if M == 0 and (near or cov == "ell"):
                            continue
                        grid.append((N, M, cov, near, 1.0 if seed % 2 else 2.0, seed))
                        seed += 1
    for N, M, cov, near, dens, seed in grid:
        name = f"step-N{N}-M{M}-{cov}{'-near' if near else ''}-d{dens:g}-s{seed}"
        specs.append((name, dict(N=N, M=M, cov=cov, near=near, density=dens, seed=seed)))
    return specs


def _cl_specs(quick: bool) -> list[tuple[str, dict]]:
    corridor = dict(scenario="corridor", N=25, M=2, seed=0)
    if quick:
        return [("cl-corridor-N25-M2-s0", dict(corridor, steps=6, every=3))]
    out = [("cl-corridor-N25-M2-s0", dict(corridor, steps=40, every=4))]
    for N, M, seed in ((25, 5, 1), (25, 10, 2), (50, 10, 3)):
        out.append(
            (
                f"cl-crowd-N{N}-M{M}-s{seed}",
                dict(scenario="crowd", N=N, M=M, seed=seed, steps=25, every=4),
            )
        )
    return out


def problem_set(
    quick: bool = False, names: Iterable[str] | None = None, limit: int | None = None
) -> list[BenchProblem]:
    """The benchmark problems (deterministic), optionally filtered by name substrings.

    Parameters
    ----------
    quick : bool
        The small subset that ``--quick`` runs (a few seconds per solver).
    names : iterable of str, optional
        Keep problems whose name contains any of these substrings.
    limit : int, optional
        Keep at most this many problems (after filtering), ``>= 1``.

    Raises
    ------
    ConfigError
        For a ``limit`` below 1.
    """
    if limit is not None and (
        isinstance(limit, bool) or not isinstance(limit, int | np.integer) or limit < 1
    ):
        raise ConfigError(f"limit must be an integer >= 1 or None, got {limit!r}")
    wanted = list(names) if names else None

    def keep(name: str) -> bool:
        return wanted is None or any(w in name for w in wanted)

    out: list[BenchProblem] = []
    for name, p in _step_specs(quick):
        if keep(name):
            qp = step_qp(p["N"], p["M"], p["cov"], p["near"], p["density"], p["seed"])
            out.append(BenchProblem(name, qp, None, "step", name, dict(p, capacity=p["M"] + 2)))
    for base, p in _cl_specs(quick):
        cand = [f"{base}-q{i:03d}/{s}" for i in range(10_000) for s in ("cold", "warm")]
        if wanted is not None and not any(keep(c) for c in cand[:1000]):
            continue
        calls = _closed_loop(p["scenario"], p["N"], p["M"], p["seed"], p["steps"])
        for i, (qp, warm) in enumerate(calls):
            if i % p["every"] or warm is None:
                continue
            for start, w in (("cold", None), ("warm", warm)):
                name = f"{base}-q{i:03d}/{start}"
                if keep(name):
                    info = dict(p, capacity=qp.layout.capacity, start=start, index=i)
                    out.append(BenchProblem(name, qp, w, "cl", f"{base}/{start}", info))
    return out[:limit] if limit is not None else out


def export_npz(problem: BenchProblem, directory: str | Path) -> Path:
    """Write ``problem`` as ``<directory>/<name>.npz`` (``/`` in names becomes ``__``).

    Arrays: ``P_data, P_indices, P_indptr`` (full symmetric CSC), likewise
    ``A_*`` and ``C_*``, ``shape_P, shape_A, shape_C``, ``q, b, c_lower, c_upper,
    lb, ub`` (``±inf`` where free), ``constant`` and, when present, the warm start
    ``warm_z, warm_y_eq, warm_y_ineq, warm_y_box``. The QP is
    ``min ½zᵀPz + qᵀz`` s.t. ``Az = b``, ``c_lower ≤ Cz ≤ c_upper``, ``lb ≤ z ≤ ub``.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    q = problem.qp
    arrays: dict[str, np.ndarray] = {}
    for key, mat in (("P", q.P), ("A", q.A), ("C", q.C)):
        arrays[f"{key}_data"] = mat.data
        arrays[f"{key}_indices"] = mat.indices
        arrays[f"{key}_indptr"] = mat.indptr
        arrays[f"shape_{key}"] = np.array(mat.shape)
    for key in ("q", "b", "c_lower", "c_upper", "lb", "ub"):
        arrays[key] = getattr(q, key)
    arrays["constant"] = np.array(q.constant)
    w = problem.warm
    if w is not None:
        for key in ("z", "y_eq", "y_ineq", "y_box"):
            val = getattr(w, key)
            if val is not None:
                arrays[f"warm_{key}"] = val
    path = d / (problem.name.replace("/", "__") + ".npz")
    np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
    return path
