"""Guarantee check: the chance constraints against the model they assume.

Humans move exactly as the predictor assumes — constant velocity with the
default diagonal per-step process noise, ``p ← p + dt·v + w_p``, ``v ← v + w_v``,
``w_p ~ N(0, q_pos² I)``, ``w_v ~ N(0, q_vel² I)`` — and the robot senses
their true states. The prediction handed to the planner is then the exact
distribution of their future positions (``P_0 = 0``, same ``Q``), so:

* **per stage** (open loop): for every planned stage ``k`` and person ``j``
  whose margin is ≥ 0, the probability that the person's disc overlaps the
  robot's disc at that stage must be ≤ ``δ_kj``. It is estimated by Monte
  Carlo: ``samples`` futures of the crowd are simulated *step by step with
  the noise model* (not with the predictor's closed form) from the true state
  at planning time;
* **closed loop**: the share of episodes with a collision (discs overlapping
  at a step) is reported against ``δ_total``, the risk one plan spends on one
  person over its horizon (``Σ_k δ_kj``; the union bound makes that the
  per-person bound of the plan, not of the closed loop, which re-plans).

Initial positions and goals are CrowdNav's circle crossing (seeds ``1000 + i``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from scipy.stats import beta

from sqpnav._validation import nonnegative, positive, positive_int
from sqpnav.config import PlannerConfig
from sqpnav.errors import ConfigError
from sqpnav.models.unicycle import Unicycle
from sqpnav.planner import Planner
from sqpnav.prediction.gaussian import GaussianPrediction
from sqpnav.sim.scenarios import get_scenario

__all__ = ["GuaranteeConfig", "GuaranteeReport", "run_guarantee_check"]


@dataclass(frozen=True)
class GuaranteeConfig:
    """Parameters of the guarantee check.

    ``q_pos`` [m] and ``q_vel`` [m/s] are the per-step noise of the humans and
    of the prediction alike; ``delta`` the per-constraint risk; ``samples``
    the Monte Carlo futures per planning step; ``check_every`` plans whose
    stages are checked (every ``check_every``-th step).
    """

    episodes: int = 20
    humans: int = 5
    delta: float = 0.05
    horizon: int = 10
    dt: float = 0.25
    q_pos: float = 0.02
    q_vel: float = 0.05
    robot_radius: float = 0.3
    human_radius: float = 0.3
    samples: int = 4000
    check_every: int = 2
    max_steps: int = 96
    solver: str = "piqp"
    seed_offset: int = 0
    #: the humans' true noise, when it should differ from the prediction's (a negative control)
    human_noise_scale: float = 1.0

    def __post_init__(self) -> None:
        positive_int("episodes", self.episodes)
        positive_int("humans", self.humans)
        if not 0.0 < self.delta <= 0.5:
            raise ConfigError(f"delta must be in (0, 0.5], got {self.delta!r}")
        positive_int("horizon", self.horizon)
        positive("dt", self.dt)
        nonnegative("q_pos", self.q_pos)
        nonnegative("q_vel", self.q_vel)
        nonnegative("robot_radius", self.robot_radius)
        nonnegative("human_radius", self.human_radius)
        positive_int("samples", self.samples)
        positive_int("check_every", self.check_every)
        positive_int("max_steps", self.max_steps)
        nonnegative("human_noise_scale", self.human_noise_scale)


@dataclass
class GuaranteeReport:
    """Outcome of :func:`run_guarantee_check`.

    ``checked`` constraints (stage, person) with margin ≥ 0 were tested with
    ``samples`` futures each; ``hits`` collisions were seen in total.
    ``mean_frequency`` = hits / (checked·samples) must be ≤ δ;
    ``max_frequency`` is the worst single constraint and ``max_lower_bound``
    its one-sided 99.9 % Clopper–Pearson lower bound, which must be ≤ δ too.
    """

    config: dict[str, Any]
    checked: int
    hits: int
    mean_frequency: float
    max_frequency: float
    max_lower_bound: float
    per_stage_frequency: list[float]
    episodes: int
    collision_episodes: int
    collision_rate: float
    collision_rate_ci: tuple[float, float]
    success_episodes: int
    delta: float
    delta_total: float
    unsolved_steps: int
    steps: int
    passed: bool = field(default=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly dict."""
        return asdict(self)


def _wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return (0.0, 1.0)
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    h = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (float(max(0.0, c - h)), float(min(1.0, c + h)))


def _futures(
    states: np.ndarray,
    steps: int,
    dt: float,
    q_pos: float,
    q_vel: float,
    rng: np.random.Generator,
    n: int,
) -> np.ndarray:
    """Positions (n, M, steps, 2) of ``n`` simulated futures of the crowd, step by step."""
    m = states.shape[0]
    pos = np.broadcast_to(states[:, :2], (n, m, 2)).copy()
    vel = np.broadcast_to(states[:, 2:], (n, m, 2)).copy()
    out = np.empty((n, m, steps, 2))
    for k in range(steps):
        noise = rng.standard_normal((n, m, 4))
        pos = pos + dt * vel + q_pos * noise[..., :2]
        vel = vel + q_vel * noise[..., 2:]
        out[:, :, k] = pos
    return out


def run_guarantee_check(
    config: GuaranteeConfig | None = None, progress: Any = None
) -> GuaranteeReport:
    """Run the check; ``progress(i, n)`` is called after each episode when given."""
    cfg = config if config is not None else GuaranteeConfig()
    N, dt = cfg.horizon, cfg.dt
    pcfg = PlannerConfig(
        horizon=N,
        dt=dt,
        robot_radius=cfg.robot_radius,
        delta=cfg.delta,
        v_bounds=(0.0, 1.0),
        w_bounds=(-1.8, 1.8),
        a_max=1.0 / dt,
        solver=cfg.solver,
        time_budget_ms=None,  # converged plans: the check must not depend on the load
    )
    scenario = get_scenario("circle_crossing", humans=cfg.humans)
    model = Unicycle()
    R = cfg.robot_radius + cfg.human_radius
    hq_pos, hq_vel = cfg.human_noise_scale * cfg.q_pos, cfg.human_noise_scale * cfg.q_vel
    zero_cov = np.zeros((cfg.humans, 4, 4))
    checked = hits = 0
    max_freq = max_lb = 0.0
    stage_hits = np.zeros(N)
    stage_trials = np.zeros(N)
    collisions = successes = unsolved = steps_total = 0
    for e in range(cfg.episodes):
        index = cfg.seed_offset + e
        init = scenario.generate(index)
        rng = np.random.default_rng(init.seed)
        goals = init.human_goals
        dirs = goals - init.human_positions
        speed = np.linalg.norm(dirs, axis=1, keepdims=True)
        vel = dirs / np.maximum(speed, 1e-9) * init.human_v_pref[:, None]
        humans = np.hstack([init.human_positions, vel])
        x = np.array(init.robot_start, dtype=float)
        goal = np.array(init.robot_goal, dtype=float)
        planner = Planner(pcfg)
        collided = False
        for step in range(cfg.max_steps):
            pred = GaussianPrediction.constant_velocity(
                humans, zero_cov, np.full(cfg.humans, cfg.human_radius), N, dt, cfg.q_pos, cfg.q_vel
            )
            res = planner.plan(x, goal, pred)
            steps_total += 1
            unsolved += int(res.status.value not in ("solved", "deadline"))
            if step % cfg.check_every == 0:
                fut = _futures(humans, N, dt, hq_pos, hq_vel, rng, cfg.samples)
                d = np.linalg.norm(fut - res.states[None, None, 1:, :2], axis=-1)  # (S, M, N)
                coll = (d <= R).sum(axis=0).T  # (N, M)
                ok = res.margins >= 0.0
                n_ok = int(ok.sum())
                checked += n_ok
                hits += int(coll[ok].sum())
                stage_hits += np.where(ok, coll, 0).sum(axis=1)
                stage_trials += ok.sum(axis=1) * cfg.samples
                if n_ok:
                    f = coll[ok] / cfg.samples
                    i = int(np.argmax(f))
                    k_hits = int(coll[ok][i])
                    lb = (
                        0.0
                        if k_hits == 0
                        else float(beta.ppf(1e-3, k_hits, cfg.samples - k_hits + 1))
                    )
                    max_freq = max(max_freq, float(f[i]))
                    max_lb = max(max_lb, lb)
            # the world moves: humans by the noise model, the robot by its command
            noise = rng.standard_normal((cfg.humans, 4))
            humans = humans.copy()
            humans[:, :2] += dt * humans[:, 2:] + hq_pos * noise[:, :2]
            humans[:, 2:] += hq_vel * noise[:, 2:]
            x = model.step(x, res.control, dt)
            if np.any(np.linalg.norm(humans[:, :2] - x[:2], axis=1) < R):
                collided = True
                break
            if np.linalg.norm(x[:2] - goal) <= cfg.robot_radius:
                successes += 1
                break
        collisions += int(collided)
        if progress is not None:
            progress(e + 1, cfg.episodes)
    trials = checked * cfg.samples
    mean_f = hits / trials if trials else 0.0
    report = GuaranteeReport(
        config=asdict(cfg),
        checked=checked,
        hits=hits,
        mean_frequency=mean_f,
        max_frequency=max_freq,
        max_lower_bound=max_lb,
        per_stage_frequency=[
            float(h / t) if t else 0.0 for h, t in zip(stage_hits, stage_trials, strict=True)
        ],
        episodes=cfg.episodes,
        collision_episodes=collisions,
        collision_rate=collisions / cfg.episodes,
        collision_rate_ci=_wilson(collisions, cfg.episodes),
        success_episodes=successes,
        delta=cfg.delta,
        delta_total=cfg.delta * N,
        unsolved_steps=unsolved,
        steps=steps_total,
    )
    report.passed = bool(mean_f <= cfg.delta and max_lb <= cfg.delta)
    return report
