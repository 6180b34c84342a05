"""A malformed QuadraticProgram never reaches a solver (issue 17, defect 1).

On the unvalidated code a ``q`` one entry longer killed the process inside PIQP
(exit 139), and OSQP and Clarabel sessions reported ``solved`` for a ``c_lower``
one entry short. Construction (``dataclasses.replace`` included) must now raise
sqpnav's ``InputError`` naming the field, and every backend must check the QP it
is handed again (arrays changed after construction). The backend checks run in a
subprocess: on a regression they segfault.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.sparse as sp

from sqpnav import GaussianPrediction, Planner, PlannerConfig
from sqpnav.errors import InputError
from sqpnav.qp import QuadraticProgram
from sqpnav.solvers import make_backend

BACKENDS = [("piqp", "auto"), ("osqp", "auto"), ("clarabel", "auto"), ("proxqp", "auto")]
BACKENDS += [("proxqp", "oneshot"), ("osqp", "oneshot"), ("scs", "oneshot")]


def planner_qp() -> QuadraticProgram:
    """A real planner QP (N = 5, one person crossing)."""
    pred = GaussianPrediction.constant_velocity(
        [[2.0, 0.1, -0.5, 0.0]], [np.eye(4) * 0.01], [0.3], horizon=5, dt=0.1
    )
    res = Planner(PlannerConfig(horizon=5)).plan([0, 0, 0], [4, 0], pred)
    assert res.qp is not None
    return res.qp


def _nan_at0(v: np.ndarray) -> np.ndarray:
    out = v.astype(np.float64).copy()
    out[0] = np.nan
    return out


#: field → (malformed value builder, text the error must contain)
MALFORMED = {
    "q+1": ("q", lambda v: np.zeros(v.size + 1), "q must have shape"),
    "q-1": ("q", lambda v: np.zeros(v.size - 1), "q must have shape"),
    "b short": ("b", lambda v: v[:-1].copy(), "b must have shape"),
    "c_lower short": ("c_lower", lambda v: v[:-1].copy(), "c_lower must have shape"),
    "c_upper short": ("c_upper", lambda v: v[:-1].copy(), "c_upper must have shape"),
    "lb short": ("lb", lambda v: v[:-1].copy(), "lb must have shape"),
    "ub short": ("ub", lambda v: v[:-1].copy(), "ub must have shape"),
    "q NaN": ("q", _nan_at0, "q[0] must be finite"),
    "b inf": ("b", lambda v: np.full_like(v, np.inf), "b[0] must be finite"),
    "c_lower NaN": ("c_lower", _nan_at0, "c_lower[0]"),
    "lb +inf": ("lb", lambda v: np.full_like(v, np.inf), "lb[0]"),
    "ub -inf": ("ub", lambda v: np.full_like(v, -np.inf), "ub[0]"),
    "q complex": ("q", lambda v: v.astype(np.complex128), "q must be real"),
    "q strings": ("q", lambda v: np.array([str(x) for x in v]), "q must be real"),
    "q 2-D": ("q", lambda v: v.reshape(1, -1), "q must be 1-D"),
    "q list": ("q", lambda v: list(v), "q must be a numpy array"),
    "P short": ("P", lambda m: sp.csc_matrix(m[:-1, :-1]), "P must have shape"),
    "A columns": ("A", lambda m: sp.csc_matrix(m[:, :-1]), "A must have shape"),
    "P NaN": (
        "P",
        lambda m: sp.csc_matrix((np.full(m.nnz, np.nan), m.indices, m.indptr), m.shape),
        "P must have finite entries",
    ),
    "P negative": ("P", lambda m: -1.0 * sp.identity(m.shape[0], format="csc"), "semidefinite"),
    "P asymmetric": ("P", lambda m: sp.csc_matrix(sp.triu(m) * 2.0), "symmetric"),
    "P dense": ("P", lambda m: m.toarray(), "CSC matrix"),
    "C csr": ("C", lambda m: m.tocsr(), "CSC matrix"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_construction_rejects_malformed_fields(case):
    qp = planner_qp()
    name, make, message = MALFORMED[case]
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        dataclasses.replace(qp, **{name: make(getattr(qp, name))})


def test_valid_qp_is_kept_as_is_and_integers_become_float64():
    qp = planner_qp()
    again = dataclasses.replace(qp)
    for name in ("P", "q", "A", "b", "C", "c_lower", "c_upper", "lb", "ub"):
        assert getattr(again, name) is getattr(qp, name)  # no copies on the hot path
    ints = dataclasses.replace(qp, q=np.rint(qp.q).astype(np.int64))
    assert ints.q.dtype == np.float64
    np.testing.assert_array_equal(ints.q, np.rint(qp.q))
    with pytest.raises(InputError, match="constant must be finite"):
        dataclasses.replace(qp, constant=float("nan"))
    with pytest.raises(InputError, match="layout must be a QPLayout"):
        dataclasses.replace(qp, layout="N=5")


@pytest.mark.parametrize(("solver", "mode"), BACKENDS)
def test_backend_rejects_a_qp_changed_after_construction(solver, mode):
    """Arrays written in place (or swapped past the frozen dataclass) are checked at the solve."""
    qp = planner_qp()
    backend = make_backend(solver, mode)
    assert backend.solve(qp).status.ok  # the valid QP solves
    nan_q = dataclasses.replace(qp, q=qp.q.copy())
    nan_q.q[3] = np.nan
    with pytest.raises(InputError, match=r"q\[3\] must be finite"):
        backend.solve(nan_q)
    with pytest.raises(InputError, match="qp must be a QuadraticProgram"):
        backend.solve(qp.to_qpsolvers())  # type: ignore[arg-type]


_SUBPROCESS = textwrap.dedent(
    """
    import dataclasses, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_qp_validation import MALFORMED, planner_qp
    from sqpnav.errors import InputError
    from sqpnav.solvers import make_backend

    qp = planner_qp()
    for solver, mode in {backends!r}:
        backend = make_backend(solver, mode)
        for case, (name, make, _msg) in sorted(MALFORMED.items()):
            bad = dataclasses.replace(qp)
            try:
                value = make(getattr(qp, name))
            except Exception:
                continue
            object.__setattr__(bad, name, value)  # past the constructor's checks
            try:
                res = backend.solve(bad)
            except InputError:
                print("rejected", solver, mode, case, flush=True)
                continue
            print("SOLVED" if res.status.ok else "status", solver, mode, case, flush=True)
    print("done", flush=True)
    """
)


def test_no_backend_segfaults_or_solves_a_malformed_qp(tmp_path):
    """Every malformed field handed straight to every backend: rejected, never a crash."""
    import pathlib

    code = _SUBPROCESS.format(tests=str(pathlib.Path(__file__).parent), backends=BACKENDS)
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=tmp_path
    )
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-2000:]}"
    lines = proc.stdout.split("\n")
    assert "done" in lines
    outcomes = [ln.split()[0] for ln in lines if ln and ln != "done"]
    assert len(outcomes) >= len(BACKENDS) * (len(MALFORMED) - 2)
    assert set(outcomes) == {"rejected"}, [ln for ln in lines if not ln.startswith("rejected")]
