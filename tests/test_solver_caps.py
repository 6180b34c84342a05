"""Every backend gets an iteration cap and a time limit; warm starts are checked (defect 3).

Before the fix ``Planner(PlannerConfig(solver="proxqp")).plan([0, 0, 0], [6, 0],
previous_control=[1.5, 0])`` ran two ProxQP solves of 58 000 iterations each
(25-80 s), and ``restore()`` accepted a NaN or 1e300 warm start, after which a
plan ran over 90 s. No wall-clock assertion here: the caps are checked through
the iteration counts the solvers report and the options the backends hold.
"""

from __future__ import annotations

import numpy as np
import pytest

from sqpnav import Planner, PlannerConfig
from sqpnav.errors import ConfigError, InputError
from sqpnav.planner import PlannerMemory
from sqpnav.solvers import WarmStart, make_backend
from sqpnav.solvers.base import MAX_WARM_MAGNITUDE, usable_warm_start
from sqpnav.solvers.tolerances import ITERATION_CAPS, limit_options

SOLVERS = ["piqp", "osqp", "clarabel", "proxqp", "scs"]
TIME_KEYS = {"osqp": "time_limit", "clarabel": "time_limit", "scs": "time_limit_secs"}


@pytest.mark.parametrize("solver", SOLVERS)
def test_planner_backend_has_an_iteration_cap_and_a_time_limit(solver):
    cfg = PlannerConfig(solver=solver, dt=0.1)
    opts = Planner(cfg).backend.options  # type: ignore[attr-defined]
    for key, cap in ITERATION_CAPS[solver].items():
        assert opts[key] == cap
    if solver in TIME_KEYS:
        assert opts[TIME_KEYS[solver]] == pytest.approx(cfg.qp_time_limit_s)
    assert limit_options(solver, 2.5).get(TIME_KEYS.get(solver, "none"), 2.5) == 2.5


def test_qp_time_limit_default_and_validation():
    assert PlannerConfig(dt=0.1).qp_time_limit_s == pytest.approx(1.0)
    assert PlannerConfig(dt=0.01).qp_time_limit_s == pytest.approx(0.5)  # at least 0.5 s
    assert PlannerConfig(qp_time_limit=0.05).qp_time_limit_s == pytest.approx(0.05)
    for bad in (0.0, -1.0, float("nan"), 1e200, 10**400, True, "1"):
        with pytest.raises(ConfigError, match="qp_time_limit"):
            PlannerConfig(qp_time_limit=bad)


def test_proxqp_unsolvable_qp_stops_at_its_cap():
    """The issue's 25 s reproduction: every ProxQP solve now stops at max_iter."""
    p = Planner(PlannerConfig(solver="proxqp"))
    iterations: list[int] = []
    solve = p.backend.solve

    def counted(qp, warm=None):
        res = solve(qp, warm)
        iterations.append(int(res.iterations or 0))
        return res

    p.backend.solve = counted  # type: ignore[method-assign]
    res = p.plan([0, 0, 0], [6, 0], previous_control=[1.5, 0])
    assert np.all(np.isfinite(res.control))
    cap = ITERATION_CAPS["proxqp"]["max_iter"]
    assert iterations and max(iterations) <= cap + 20  # ProxQP counts a few inner steps more
    assert max(iterations) < 58_000 // 10


@pytest.mark.parametrize("value", [np.nan, np.inf, 1e300, -1e13])
def test_restore_rejects_a_bad_warm_start(value):
    p = Planner(PlannerConfig(horizon=10))
    p.plan([0, 0, 0], [6, 0])
    mem = p.memory()
    assert mem.warm_start is not None and mem.warm_start.z is not None
    z = np.array(mem.warm_start.z)
    z[3] = value
    bad = PlannerMemory(mem.previous_controls, mem.previous_control, WarmStart(z))
    with pytest.raises(InputError, match=r"memory\.warm_start\.z"):
        p.restore(bad)
    p.restore(mem)  # the good snapshot still restores, and plans as before
    a = p.plan([0.1, 0, 0], [6, 0])
    p.restore(mem)
    b = p.plan([0.1, 0, 0], [6, 0])
    np.testing.assert_array_equal(a.controls, b.controls)


def test_restore_copies_the_warm_start():
    p = Planner(PlannerConfig(horizon=10))
    p.plan([0, 0, 0], [6, 0])
    mem = p.memory()
    z = np.array(mem.warm_start.z)
    p.restore(PlannerMemory(mem.previous_controls, mem.previous_control, WarmStart(z)))
    z[:] = np.nan  # the caller's array changes afterwards: the planner's copy does not
    assert np.all(np.isfinite(p.memory().warm_start.z))


@pytest.mark.parametrize(
    ("solver", "mode"), [("osqp", "auto"), ("proxqp", "auto"), ("proxqp", "oneshot")]
)
def test_backends_ignore_non_finite_or_huge_warm_starts(solver, mode):
    """Handed straight to a backend, a 1e300 / NaN guess is a cold start (same solution)."""
    from test_qp_validation import planner_qp

    qp = planner_qp()
    cold = make_backend(solver, mode).solve(qp)
    for value in (np.nan, 1e300):
        warm = WarmStart(np.full(qp.n, value), np.full(qp.A.shape[0], value))
        res = make_backend(solver, mode).solve(qp, warm)
        assert res.status.ok
        np.testing.assert_allclose(res.z, cold.z, atol=1e-6)
        assert res.iterations == cold.iterations


def test_usable_warm_start_keeps_good_parts_only():
    from test_qp_validation import planner_qp

    qp = planner_qp()
    z = np.linspace(-1, 1, qp.n)
    good = usable_warm_start(WarmStart(z, np.zeros(qp.A.shape[0]), np.zeros(3)), qp)
    assert good is not None and good.z is z
    assert good.y_eq is not None and good.y_ineq is None  # wrongly sized dual dropped
    assert usable_warm_start(WarmStart(np.full(qp.n, 2 * MAX_WARM_MAGNITUDE)), qp) is None
    assert usable_warm_start(WarmStart(z[:-1]), qp) is None
    assert usable_warm_start(WarmStart(z.astype(complex)), qp) is None
    assert usable_warm_start("not a warm start", qp) is None
