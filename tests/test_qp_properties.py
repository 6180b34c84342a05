"""Property-based tests over QuadraticProgram construction and every backend (issue 17).

Hypothesis draws small QPs, well-formed and malformed (sizes off by one, NaN and
infinite entries, integer / complex / string dtypes, dense or CSR matrices, bounds
the wrong way round, huge and tiny magnitudes, asymmetric or indefinite ``P``), and
solves every one that constructs with every backend, through the planner's caps.
Properties: construction either succeeds or raises sqpnav's ``InputError``; a
solve returns a ``QPResult`` (or raises ``InputError``), never another exception,
never a NaN in ``z`` or the duals; a reported success has a finite solution of the
right size. The solves run in a subprocess: a regression there is a segfault, which
must fail this test instead of killing the test run.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

pytest.importorskip("hypothesis")

BACKENDS = [
    ("piqp", "auto"),
    ("osqp", "auto"),
    ("clarabel", "auto"),
    ("proxqp", "auto"),
    ("proxqp", "oneshot"),
    ("osqp", "oneshot"),
    ("scs", "oneshot"),
]

_SCRIPT = textwrap.dedent(
    """
    import sys, warnings
    import numpy as np
    import scipy.sparse as sp
    from hypothesis import given, settings, strategies as st, HealthCheck

    from sqpnav.errors import InputError, SqpnavError
    from sqpnav.qp import QPLayout, QuadraticProgram
    from sqpnav.solvers import QPResult, SolveStatus, make_backend
    from sqpnav.solvers.tolerances import limit_options

    warnings.simplefilter("ignore")
    BACKENDS = {backends!r}
    backends = {{
        (s, m): make_backend(s, m, "default", limit_options(s, 2.0)) for s, m in BACKENDS
    }}
    stats = {{"built": 0, "rejected": 0, "solves": 0, "ok": 0}}

    SPECIAL = [0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, np.inf, -np.inf, np.nan]
    values = st.one_of(
        st.floats(-1e3, 1e3, allow_nan=False), st.sampled_from(SPECIAL)
    )

    def vec(draw, n, bad):
        size = n + (draw(st.sampled_from([-1, 0, 1])) if bad else 0)
        draw_one = (lambda: draw(values)) if bad else (lambda: draw(st.floats(-10, 10)))
        v = np.array([draw_one() for _ in range(max(size, 0))])
        kind = draw(st.sampled_from(["f8"] * 6 + (["i8", "c16", "U3", "list"] if bad else [])))
        if kind == "list":
            return list(v)
        if kind == "i8":
            return np.nan_to_num(v, nan=0.0, posinf=9, neginf=-9).clip(-9, 9).astype(np.int64)
        return v.astype(kind) if kind != "U3" else v.astype("U3")

    def mat(draw, rows, cols, bad, psd=False):
        r = rows + (draw(st.sampled_from([-1, 0, 1])) if bad else 0)
        c = cols + (draw(st.sampled_from([-1, 0, 1])) if bad else 0)
        r, c = max(r, 0), max(c, 0)
        dense = np.array(
            [[draw(values) if bad else draw(st.floats(-5, 5)) for _ in range(c)] for _ in range(r)]
        ).reshape(r, c)
        if psd and not bad and r == c:
            dense = dense @ dense.T + np.eye(r) * draw(st.sampled_from([0.0, 1e-6, 1.0]))
        fmt = draw(st.sampled_from(["csc"] * 6 + (["csr", "dense"] if bad else [])))
        if fmt == "dense":
            return dense
        return sp.csc_matrix(dense) if fmt == "csc" else sp.csr_matrix(dense)

    @st.composite
    def qps(draw):
        nx, nu, cap = draw(st.integers(1, 3)), draw(st.integers(1, 2)), draw(st.integers(0, 2))
        n = nx + nu + cap
        layout = QPLayout(1, cap, nx=nx, nu=nu, rate_rows=False)
        n_eq, m = nx, draw(st.integers(0, 4))
        bad = draw(st.booleans())
        field = lambda: bad and draw(st.booleans())
        lb = vec(draw, n, field())
        ub = vec(draw, n, field())
        if not bad:
            lo, hi = np.minimum(lb, ub) - 1.0, np.maximum(lb, ub) + 1.0
            lb, ub = lo, hi
        return dict(
            P=mat(draw, n, n, field(), psd=True),
            q=vec(draw, n, field()),
            A=mat(draw, n_eq, n, field()),
            b=vec(draw, n_eq, field()),
            C=mat(draw, m, n, field()),
            c_lower=np.full(m, -np.inf) if not bad else vec(draw, m, field()),
            c_upper=vec(draw, m, field()) if bad else np.abs(vec(draw, m, False)) + 1.0,
            lb=lb,
            ub=ub,
            layout=layout,
            constant=draw(values) if bad else 0.0,
        )

    @settings(
        max_examples={examples}, deadline=None, derandomize=True, database=None,
        suppress_health_check=list(HealthCheck),
    )
    @given(qps())
    def check(fields):
        try:
            qp = QuadraticProgram(**fields)
        except InputError:
            stats["rejected"] += 1
            return
        stats["built"] += 1
        for key, backend in backends.items():
            try:
                res = backend.solve(qp)
            except InputError:
                continue
            except SqpnavError as exc:
                raise AssertionError(f"{{key}}: unexpected {{exc!r}}")
            stats["solves"] += 1
            assert isinstance(res, QPResult) and isinstance(res.status, SolveStatus), key
            for name in ("z", "y_eq", "y_ineq", "y_box"):
                v = getattr(res, name)
                assert v is None or np.all(np.isfinite(v)), (key, name, v)
            if res.status.ok:
                stats["ok"] += 1
                assert res.z is not None and res.z.shape == (qp.n,), key

    check()
    print("stats", stats, flush=True)
    print("done", flush=True)
    """
)


def test_random_qps_on_every_backend_in_a_subprocess(tmp_path):
    code = _SCRIPT.format(backends=BACKENDS, examples=120)
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=tmp_path
    )
    assert proc.returncode == 0, (
        f"exit {proc.returncode}\n{proc.stdout[-1500:]}\n{proc.stderr[-3000:]}"
    )
    assert "done" in proc.stdout.split("\n")
    stats = eval(proc.stdout.split("stats ", 1)[1].split("\n", 1)[0])
    # both branches were exercised: malformed QPs rejected, well-formed ones solved
    assert stats["rejected"] >= 10 and stats["built"] >= 10 and stats["ok"] >= 10, stats
