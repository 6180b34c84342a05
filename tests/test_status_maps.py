"""Every backend's documented statuses map to the right SolveStatus (issue 17, defect 4).

The tables below are written from each solver's documentation (OSQP's status
values page, Clarabel's ``SolverStatus``, ProxSuite's ``QPSolverOutput``, PIQP's
``Status``, SCS's exit flags), not from sqpnav's maps; each test also walks the
installed binding's own enum, so a status added by a new release cannot fall
through to a success. Before the fix ``map_status_text("infeasible_inaccurate",
True)`` gave ``solved_inaccurate`` and ``"Not solved"`` gave ``solved``.
"""

from __future__ import annotations

import pytest

from sqpnav.solvers import SolveStatus
from sqpnav.solvers.base import map_status_text
from sqpnav.solvers.clarabel_ import clarabel_status
from sqpnav.solvers.osqp_ import osqp_status
from sqpnav.solvers.piqp_ import piqp_status
from sqpnav.solvers.proxsuite_ import proxqp_status
from sqpnav.solvers.qpsolvers_ import scs_status

S = SolveStatus

OSQP = {  # osqp.SolverStatus value: name, expected
    1: ("OSQP_SOLVED", S.SOLVED),
    2: ("OSQP_SOLVED_INACCURATE", S.SOLVED_INACCURATE),
    3: ("OSQP_PRIMAL_INFEASIBLE", S.PRIMAL_INFEASIBLE),
    4: ("OSQP_PRIMAL_INFEASIBLE_INACCURATE", S.PRIMAL_INFEASIBLE),
    5: ("OSQP_DUAL_INFEASIBLE", S.DUAL_INFEASIBLE),
    6: ("OSQP_DUAL_INFEASIBLE_INACCURATE", S.DUAL_INFEASIBLE),
    7: ("OSQP_MAX_ITER_REACHED", S.MAX_ITERATIONS),
    8: ("OSQP_TIME_LIMIT_REACHED", S.TIME_LIMIT),
    9: ("OSQP_NON_CVX", S.NUMERICAL_ERROR),
    10: ("OSQP_SIGINT", S.UNKNOWN),
    11: ("OSQP_UNSOLVED", S.UNKNOWN),
}
CLARABEL = {
    "Unsolved": S.UNKNOWN,
    "Solved": S.SOLVED,
    "PrimalInfeasible": S.PRIMAL_INFEASIBLE,
    "DualInfeasible": S.DUAL_INFEASIBLE,
    "AlmostSolved": S.SOLVED_INACCURATE,
    "AlmostPrimalInfeasible": S.PRIMAL_INFEASIBLE,
    "AlmostDualInfeasible": S.DUAL_INFEASIBLE,
    "MaxIterations": S.MAX_ITERATIONS,
    "MaxTime": S.TIME_LIMIT,
    "NumericalError": S.NUMERICAL_ERROR,
    "InsufficientProgress": S.NUMERICAL_ERROR,
    "CallbackTerminated": S.TIME_LIMIT,  # the sessions' one callback is the time limit
}
PROXQP = {
    "PROXQP_SOLVED": S.SOLVED,
    "PROXQP_MAX_ITER_REACHED": S.MAX_ITERATIONS,
    "PROXQP_PRIMAL_INFEASIBLE": S.PRIMAL_INFEASIBLE,
    # "the closest (in L2 sense) feasible problem is solved": the QP itself is infeasible
    "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE": S.PRIMAL_INFEASIBLE,
    "PROXQP_DUAL_INFEASIBLE": S.DUAL_INFEASIBLE,
    "PROXQP_NOT_RUN": S.UNKNOWN,
}
PIQP = {
    "PIQP_SOLVED": S.SOLVED,
    "PIQP_MAX_ITER_REACHED": S.MAX_ITERATIONS,
    "PIQP_PRIMAL_INFEASIBLE": S.PRIMAL_INFEASIBLE,
    "PIQP_DUAL_INFEASIBLE": S.DUAL_INFEASIBLE,
    "PIQP_NUMERICS": S.NUMERICAL_ERROR,
    "PIQP_UNSOLVED": S.UNKNOWN,
    "PIQP_INVALID_SETTINGS": S.NUMERICAL_ERROR,
}
SCS = {  # exit flag: (scs constant, status text, expected)
    1: ("SOLVED", "solved", S.SOLVED),
    2: ("SOLVED_INACCURATE", "solved (inaccurate - reached max_iters)", S.SOLVED_INACCURATE),
    0: ("UNFINISHED", "unfinished", S.UNKNOWN),
    -1: ("UNBOUNDED", "unbounded", S.DUAL_INFEASIBLE),
    -2: ("INFEASIBLE", "infeasible", S.PRIMAL_INFEASIBLE),
    -3: ("INDETERMINATE", "indeterminate", S.UNKNOWN),
    -4: ("FAILED", "failure", S.NUMERICAL_ERROR),
    -5: ("SIGINT", "interrupted", S.UNKNOWN),
    -6: ("UNBOUNDED_INACCURATE", "unbounded (inaccurate - reached max_iters)", S.DUAL_INFEASIBLE),
    -7: (
        "INFEASIBLE_INACCURATE",
        "infeasible (inaccurate - reached max_iters)",
        S.PRIMAL_INFEASIBLE,
    ),
}
#: qpsolvers-style texts (cvxpy / CVXR status names and the issue's examples)
TEXTS = {
    "optimal": S.SOLVED,
    "optimal_inaccurate": S.SOLVED_INACCURATE,
    "infeasible_inaccurate": S.PRIMAL_INFEASIBLE,
    "unbounded_inaccurate": S.DUAL_INFEASIBLE,
    "primal infeasible inaccurate": S.PRIMAL_INFEASIBLE,
    "dual infeasible inaccurate": S.DUAL_INFEASIBLE,
    "Not solved": S.UNKNOWN,
    "solver_error": S.NUMERICAL_ERROR,
    "maximum iterations reached": S.MAX_ITERATIONS,
    "run time limit reached": S.TIME_LIMIT,
    "problem non convex": S.NUMERICAL_ERROR,
    "user_limit": S.UNKNOWN,
    "sigint": S.UNKNOWN,
    "kOptimal": S.SOLVED,
    "suboptimal": S.SOLVED_INACCURATE,
}


def _names(enum_type) -> list[str]:
    members = getattr(enum_type, "__members__", None)
    if members is not None:
        return list(members)
    return [n for n in dir(enum_type) if not n.startswith("_") and n[0].isupper()]


def test_osqp_status_values():
    osqp = pytest.importorskip("osqp")
    for val, (name, want) in OSQP.items():
        assert osqp_status(val) is want, name
    assert {m.value: n for n, m in osqp.SolverStatus.__members__.items()} == {
        v: n for v, (n, _) in OSQP.items()
    }
    assert osqp_status(99) is S.UNKNOWN
    assert osqp_status("nonsense") is S.UNKNOWN  # type: ignore[arg-type]


def test_clarabel_statuses():
    clarabel = pytest.importorskip("clarabel")
    for name, want in CLARABEL.items():
        assert clarabel_status(name) is want, name
        assert clarabel_status(f"SolverStatus.{name}") is want
    assert set(_names(clarabel.SolverStatus)) == set(CLARABEL)


def test_proxqp_statuses():
    proxsuite = pytest.importorskip("proxsuite")
    for name, want in PROXQP.items():
        assert proxqp_status(f"QPSolverOutput.{name}") is want, name
    assert set(_names(proxsuite.proxqp.QPSolverOutput)) == set(PROXQP)
    for member in proxsuite.proxqp.QPSolverOutput.__members__.values():
        assert proxqp_status(str(member)) is PROXQP[str(member).split(".")[-1]]


def test_piqp_statuses():
    piqp = pytest.importorskip("piqp")
    for name, want in PIQP.items():
        assert piqp_status(name) is want, name
    installed = {n for n in dir(piqp) if n.startswith("PIQP_")}
    assert installed == set(PIQP)


def test_scs_exit_flags_and_texts():
    scs = pytest.importorskip("scs")
    for val, (const, text, want) in SCS.items():
        assert scs_status(val) is want, const
        assert getattr(scs, const) == val
        for found in (False, True):  # the text alone gives the same answer
            assert map_status_text(text, found) is want, text


@pytest.mark.parametrize("text", sorted(TEXTS))
def test_status_texts(text):
    for found in (False, True):
        assert map_status_text(text, found) is TEXTS[text]


def test_no_failure_text_maps_to_a_success():
    failures = [t for t, s in TEXTS.items() if not s.ok]
    failures += [t for _c, t, s in SCS.values() if not s.ok]
    failures += [n for n, s in PROXQP.items() if not s.ok]
    for text in failures:
        for variant in (text, text.upper(), text.replace(" ", "_"), text.replace("_", " ")):
            assert not map_status_text(variant, True).ok, variant
    assert map_status_text("", True) is S.SOLVED  # no text: qpsolvers' strict found decides
    assert map_status_text("", False) is S.UNKNOWN
    assert map_status_text("something new", True) is S.UNKNOWN
