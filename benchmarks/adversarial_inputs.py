"""Adversarial inputs against sqpnav: what crashes, hangs or escapes as a raw exception.

Runs a fixed list of bad inputs (malformed QPs for every backend, status texts,
special files as results files, absurd command-line numbers, extreme magnitudes,
planner memory and copies, interrupted benchmarks) and prints, per category, how
many inputs were tried and how they ended:

* ``handled``: sqpnav's own error (or exit code 2 and one line on stderr), or the
  documented correct behaviour;
* ``wrong``: no error, but a wrong answer (a success status for a failed or
  malformed solve, a NaN, an orphan process, a lost result, a wrong exit code);
* ``raw``: an exception that is not sqpnav's (a traceback on the command line);
* ``crash``: the process died from a signal (segfault);
* ``hang``: it ran past the case's limit (10 s for a solve or a plan).

Every case runs in a worker process under a 6 GiB address-space limit; a worker
that dies or hangs is replaced and the next case goes on. Usage::

    python benchmarks/adversarial_inputs.py            # the table
    python benchmarks/adversarial_inputs.py --verbose  # also one line per case
    python benchmarks/adversarial_inputs.py --only qp  # one category

It measures the code it imports (run it in the checkout to measure).
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import json
import os
import pickle
import resource
import select
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

#: seconds a library case may take before it counts as a hang
LIMIT_S = 10.0
#: address-space limit of every worker and command [bytes]
MEMORY_LIMIT = 6 * 2**30

ROOT = Path(__file__).resolve().parents[1]


class Wrong(Exception):
    """The case ran without an error but gave a wrong answer."""


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    os.setsid()


# ------------------------------------------------------------------ fixtures


def _base_qp():
    from sqpnav import GaussianPrediction, Planner, PlannerConfig

    pred = GaussianPrediction.constant_velocity(
        [[2.0, 0.1, -0.5, 0.0]], [np.eye(4) * 0.01], [0.3], horizon=5, dt=0.1
    )
    res = Planner(PlannerConfig(horizon=5)).plan([0, 0, 0], [4, 0], pred)
    return res.qp


def _qp_variants():
    """name → function(qp) building a malformed variant (it may raise sqpnav's error)."""
    import scipy.sparse as sp

    def rep(**kw):
        return lambda qp: dataclasses.replace(qp, **kw(qp) if callable(kw) else kw)

    def field(name, fn):
        return name, lambda qp: dataclasses.replace(qp, **{name: fn(getattr(qp, name))})

    out = [
        field("q", lambda v: np.zeros(v.size + 1)),
        field("q", lambda v: np.zeros(v.size - 1)),
        field("b", lambda v: v[:-1].copy()),
        field("c_lower", lambda v: v[:-1].copy()),
        field("c_upper", lambda v: v[:-1].copy()),
        field("lb", lambda v: v[:-1].copy()),
        field("ub", lambda v: v[:-1].copy()),
        field("q", lambda v: np.where(np.arange(v.size) == 0, np.nan, v)),
        field("b", lambda v: np.full_like(v, np.inf)),
        field("c_lower", lambda v: np.full_like(v, np.nan)),
        field("q", lambda v: v.astype(np.complex128)),
        field("q", lambda v: np.array([str(x) for x in v])),
        field("q", lambda v: v.reshape(1, -1)),
        field("lb", lambda v: np.full_like(v, 5.0)),  # lb > ub
        field("P", lambda m: sp.csc_matrix(m[:-1, :-1])),
        field("A", lambda m: sp.csc_matrix(m[:, :-1])),
        field("P", lambda m: sp.csc_matrix((np.full(m.nnz, np.nan), m.indices, m.indptr), m.shape)),
        field("P", lambda m: (-1.0) * sp.identity(m.shape[0], format="csc")),
        field("P", lambda m: m.toarray()),
    ]
    return [(f"{n}#{i}", f) for i, (n, f) in enumerate(out)]


QP_BACKENDS = [
    ("piqp", "auto"),
    ("osqp", "auto"),
    ("clarabel", "auto"),
    ("proxqp", "auto"),
    ("proxqp", "oneshot"),
    ("osqp", "oneshot"),
    ("scs", "oneshot"),
]


def _qp_case(solver: str, mode: str, make: Callable):
    def run():
        from sqpnav.errors import SqpnavError
        from sqpnav.solvers.registry import make_backend

        qp = _base_qp()
        try:
            bad = make(qp)
        except SqpnavError:
            return "handled"
        res = make_backend(solver, mode).solve(bad)
        if res.status.ok:
            raise Wrong(f"status {res.status.value} on a malformed QP")
        if res.z is not None and not np.all(np.isfinite(res.z)):
            raise Wrong("NaN in the result")
        return "handled"

    return run


# documented failure statuses of each backend: none may map to a success
FAILURE_TEXTS = {
    "map_status_text": [
        "infeasible_inaccurate",
        "unbounded_inaccurate",
        "primal infeasible inaccurate",
        "dual infeasible inaccurate",
        "Not solved",
        "unbounded (inaccurate - reached max_iters)",
        "infeasible (inaccurate - reached max_iters)",
        "PROXQP_NOT_RUN",
        "PROXQP_MAX_ITER_REACHED",
        "PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE",
        "solver error",
        "sigint",
        "user_limit",
    ],
}


def _status_case(text: str):
    def run():
        from sqpnav.solvers.base import map_status_text

        for found in (False, True):
            st = map_status_text(text, found)
            if st.ok:
                raise Wrong(f"{text!r} (found={found}) maps to {st.value}")
        return "handled"

    return run


# ------------------------------------------------------------------ commands


#: the ``sqpnav`` command (``python -m sqpnav.cli.main`` adds a runpy warning on stderr)
SQPNAV = [sys.executable, "-c", "import sys; from sqpnav.cli import main; sys.exit(main())"]


def _run_cli(argv: list[str], timeout: float = 60.0, stdin=None) -> tuple[int, str, str]:
    proc = subprocess.Popen(
        [*SQPNAV, *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL if stdin is None else stdin,
        preexec_fn=_limit_memory,
        cwd=tempfile.gettempdir(),
        text=True,
    )
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise TimeoutError(f"{' '.join(argv)} ran past {timeout:g} s") from None
    return proc.returncode, out, err


def _cli_error_case(argv: list[str], timeout: float = 60.0, want: int = 2):
    """The command must fail with exit code ``want`` and a one-line error, no traceback."""

    def run():
        with tempfile.TemporaryDirectory() as tmp:
            args = [a.replace("{tmp}", tmp) for a in argv]
            rc, _out, err = _run_cli(args, timeout)
        if rc < 0:
            raise _Crash(f"signal {-rc}")
        if "Traceback" in err:
            last = err.strip().splitlines()[-1]
            raise _Raw(last)
        lines = [ln for ln in err.strip().splitlines() if ln.strip()]
        if rc != want or len(lines) != 1:
            raise Wrong(f"exit {rc}, {len(lines)} stderr lines: {err.strip()[:120]!r}")
        return "handled"

    return run


class _Raw(Exception):
    pass


class _Crash(Exception):
    pass


def _special_file_case(kind: str):
    def run():
        with tempfile.TemporaryDirectory() as tmp:
            if kind == "fifo":
                path = os.path.join(tmp, "fifo.json")
                os.mkfifo(path)
            elif kind == "directory":
                path = tmp
            else:
                path = kind
            argv = ["bench", "qp", "--quick", "--problems", "step-N10-M2", "--solver", "piqp"]
            argv += ["--no-cross-check", "--json", path]
            rc, _out, err = _run_cli(argv, timeout=30.0)
        if rc < 0:
            raise _Crash(f"signal {-rc}")
        if "Traceback" in err:
            raise _Raw(err.strip().splitlines()[-1])
        if rc != 2 or len(err.strip().splitlines()) != 1:
            raise Wrong(f"exit {rc}: {err.strip()[:120]!r}")
        return "handled"

    return run


def _pipe_head_case():
    def run():
        import shlex

        cmd = f"{shlex.join(SQPNAV)} bench qp list | head -1 >/dev/null; echo ${{PIPESTATUS[0]}}"
        out = subprocess.run(
            ["bash", "-c", cmd], capture_output=True, text=True, timeout=60, cwd=ROOT
        ).stdout
        rc = int(out.strip().splitlines()[-1])
        if rc != 141:
            raise Wrong(f"exit {rc}, expected 141")
        return "handled"

    return run


# ------------------------------------------------------------------ library


def _expect_sqpnav_error(fn: Callable[[], object]):
    def run():
        from sqpnav.errors import SqpnavError

        try:
            fn()
        except SqpnavError:
            return "handled"
        raise Wrong("accepted")

    return run


def _magnitude_cases():
    from sqpnav import GaussianPrediction, Planner, PlannerConfig

    def cv(states, covs=None, **kw):
        return lambda: GaussianPrediction.constant_velocity(
            states, covs if covs is not None else [np.eye(4) * 0.01], [0.3], horizon=5, dt=0.1, **kw
        )

    def plan_with_state(state):
        def run():
            res = Planner(PlannerConfig(horizon=5)).plan(state, [1, 0])
            return res

        return run

    def tracker(**kw):
        def run():
            from sqpnav.tracking import Tracker

            trk = Tracker(**kw)
            trk.update([[0.0, 0.0]])
            return trk

        return run

    def kf(**kw):
        def run():
            from sqpnav.tracking import ConstantVelocityKF

            f = ConstantVelocityKF(**kw)
            return f.initiate([0.0, 0.0])

        return run

    def psd2():
        return GaussianPrediction(
            np.zeros((1, 3, 2)),
            np.broadcast_to([[1e200, 2e200], [2e200, 1e200]], (1, 3, 2, 2)),
            [0.3],
        )

    def cv_plan_huge_state():
        pred = GaussianPrediction.constant_velocity(
            [[1.7e308, 0.0, 1.7e308, 0.0]], [np.eye(4) * 0.01], [0.3], horizon=5, dt=0.1
        )
        res = Planner(PlannerConfig(horizon=5)).plan([0, 0, 0], [1, 0], pred)
        if res.status.value == "solved" and not np.all(np.isfinite(res.margins)):
            raise Wrong("solved with NaN margins")
        return res

    def kf_initiate_p0():
        from sqpnav.prediction import GaussianPrediction as GP

        return GP.constant_velocity([[0, 0, 0, 0]], [np.eye(4) * 1.8e308], [0.3], horizon=5, dt=0.1)

    return [
        ("indefinite 2x2 covariance at 1e200", psd2),
        ("constant_velocity state 1.7e308, then plan", cv_plan_huge_state),
        ("constant_velocity P0 = 1.8e308 I", kf_initiate_p0),
        ("constant_velocity q_vel = 1e200", cv([[0, 0, 0, 0]], q_vel=1e200)),
        ("constant_velocity q_pos = 1e200", cv([[0, 0, 0, 0]], q_pos=1e200)),
        ("constant_velocity state int 10**400", cv([[10**400, 0, 0, 0]])),
        (
            "constant_velocity dt = 1e200",
            lambda: GaussianPrediction.constant_velocity(
                [[0, 0, 1, 0]], [np.eye(4)], [0.3], horizon=5, dt=1e200
            ),
        ),
        (
            "PlannerConfig dt = 1e200",
            lambda: Planner(PlannerConfig(dt=1e200)).plan([0, 0, 0], [1, 0]),
        ),
        ("PlannerConfig dt = 10**400", lambda: PlannerConfig(dt=10**400)),
        (
            "PlannerConfig v_bounds 1e308",
            lambda: Planner(PlannerConfig(v_bounds=(0, 1e308))).plan([0, 0, 0], [1, 0]),
        ),
        ("PlannerConfig horizon 10**400", lambda: PlannerConfig(horizon=10**400)),
        (
            "PlannerConfig robot_radius 1e300",
            lambda: Planner(PlannerConfig(robot_radius=1e300)).plan([0, 0, 0], [1, 0]),
        ),
        (
            "PlannerConfig weights 1e300",
            lambda: Planner(
                PlannerConfig(weights=__import__("sqpnav").CostWeights(position=1e300))
            ).plan([0, 0, 0], [1, 0]),
        ),
        ("plan state int 10**400", plan_with_state([10**400, 0, 0])),
        ("plan state 1e300", plan_with_state([1e300, 0, 0])),
        ("plan goal 1e300", lambda: Planner(PlannerConfig(horizon=5)).plan([0, 0, 0], [1e300, 0])),
        ("Tracker dt = 1e200", tracker(dt=1e200)),
        ("Tracker measurement_std = 1e200", tracker(dt=0.1, measurement_std=1e200)),
        (
            "Tracker detection 1e300",
            lambda: (
                __import__("sqpnav.tracking", fromlist=["Tracker"])
                .Tracker(dt=0.1)
                .update([[1e300, 0.0]])
            ),
        ),
        ("ConstantVelocityKF dt = 1e200", kf(dt=1e200)),
        ("ConstantVelocityKF measurement_std = 1e200", kf(dt=0.1, measurement_std=1e200)),
    ]


def _magnitude_case(fn):
    def run():
        from sqpnav.errors import SqpnavError

        try:
            out = fn()
        except SqpnavError:
            return "handled"
        _check_finite(out)
        return "handled"

    return run


def _check_finite(out):
    arrays = []
    if hasattr(out, "control"):  # PlanResult
        arrays = [out.control, out.states, out.controls]
    elif hasattr(out, "means"):
        arrays = [out.means, out.covariances]
    elif isinstance(out, tuple):
        arrays = [np.asarray(a) for a in out if isinstance(a, np.ndarray)]
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise Wrong("non-finite numbers in the result")


def _planner_cases():
    from sqpnav import GaussianPrediction, Planner, PlannerConfig
    from sqpnav.planner import PlannerMemory
    from sqpnav.solvers.base import WarmStart

    def crowd(m, n=25):
        rng = np.random.default_rng(0)
        st = np.column_stack(
            [rng.uniform(1, 6, m), rng.uniform(-2, 2, m), rng.normal(0, 0.5, (m, 2))]
        )
        return GaussianPrediction.constant_velocity(
            st, np.broadcast_to(np.eye(4) * 0.01, (m, 4, 4)), np.full(m, 0.3), horizon=n, dt=0.1
        )

    def timed(fn):
        def run():
            t0 = time.perf_counter()
            out = fn()
            if time.perf_counter() - t0 > LIMIT_S:
                raise TimeoutError("past the limit")
            return out

        return run

    def outside(u):
        def run():
            res = Planner(PlannerConfig()).plan([0, 0, 0], [6, 0], previous_control=u)
            if res.status.is_fallback:
                raise Wrong(f"{res.status.value} / {res.qp_status.value}")
            return "handled"

        return run

    def restore_warm(value):
        def run():
            from sqpnav.errors import SqpnavError

            p = Planner(PlannerConfig(solver="proxqp"))
            p.plan([0, 0, 0], [6, 0])
            mem = p.memory()
            bad = WarmStart(np.full_like(mem.warm_start.z, value), None, None, None)
            try:
                p.restore(PlannerMemory(mem.previous_controls, mem.previous_control, bad))
            except SqpnavError:
                return "handled"
            t0 = time.perf_counter()
            res = p.plan([0, 0, 0], [6, 0])
            if time.perf_counter() - t0 > LIMIT_S:
                raise TimeoutError("plan past the limit")
            _check_finite(res)
            return "handled"

        return run

    def copies(kind):
        def run():
            p = Planner(PlannerConfig(horizon=10))
            pred = crowd(3, 10)
            p.plan([0, 0, 0], [6, 0], pred)
            q = pickle.loads(pickle.dumps(p)) if kind == "pickle" else copy.deepcopy(p)
            a, b = p.plan([0.1, 0, 0], [6, 0], pred), q.plan([0.1, 0, 0], [6, 0], pred)
            if not np.array_equal(a.controls, b.controls):
                raise Wrong("the copy plans differently")
            return "handled"

        return run

    def max_obstacles_500():
        p = Planner(PlannerConfig(max_obstacles=500))
        p.plan([0, 0, 0], [6, 0], crowd(3))
        t0 = time.perf_counter()
        p.plan([0.05, 0, 0], [6, 0], crowd(3))
        dt = time.perf_counter() - t0
        if dt > 1.0:
            raise Wrong(f"one plan took {dt:.1f} s")
        return "handled"

    return [
        (
            "proxqp previous_control [1.5, 0]",
            timed(
                lambda: Planner(PlannerConfig(solver="proxqp")).plan(
                    [0, 0, 0], [6, 0], previous_control=[1.5, 0]
                )
            ),
        ),
        (
            "proxqp 40 people",
            timed(
                lambda: Planner(PlannerConfig(solver="proxqp")).plan([0, 0, 0], [6, 0], crowd(40))
            ),
        ),
        ("restore NaN warm start", restore_warm(np.nan)),
        ("restore 1e300 warm start", restore_warm(1e300)),
        ("previous_control [1.41, 0] (v_max 1.2)", outside([1.41, 0.0])),
        ("previous_control [-0.3, 0] (v_min 0)", outside([-0.3, 0.0])),
        ("previous_control [0.5, 2.5] (w_max 1.8)", outside([0.5, 2.5])),
        ("pickle after a plan", copies("pickle")),
        ("deepcopy after a plan", copies("deepcopy")),
        ("max_obstacles = 500", max_obstacles_500),
    ]


# ------------------------------------------------------------------ interruption


def _interrupt_case(command: str, sig: int, seed: int):
    """Interrupt a tiny benchmark at a seeded random point, check workers and files, rerun.

    A reference run measures the run time T and the row keys; a fresh run gets ``sig``
    at a time drawn in [0.2 T, 0.8 T]; then no worker may survive, the results file
    must be valid JSON (or absent), and a rerun of the same command must end with
    exactly the reference's keys, none twice, keeping the interrupted run's rows.
    """

    def run():
        rng = np.random.default_rng(seed)
        with tempfile.TemporaryDirectory() as tmp:
            ref, out = os.path.join(tmp, "ref.json"), os.path.join(tmp, "r.json")
            if command == "qp":
                argv = ["bench", "qp", "--quick", "--solver", "piqp,clarabel", "--no-cross-check"]
                argv += ["--preset", "low,default", "--no-progress", "--json"]
            else:
                argv = ["bench", "crowd", "--episodes", "4", "--planner", "straight,sqp"]
                argv += ["--workers", "2", "--no-progress", "--json"]
            t0 = time.monotonic()
            rc, _o, err = _run_cli([*argv, ref], timeout=300)
            if rc != 0:
                raise Wrong(f"reference run exit {rc}: {err.strip()[-120:]!r}")
            total = time.monotonic() - t0
            want = _row_keys(json.loads(Path(ref).read_text()))
            proc = subprocess.Popen(
                [*SQPNAV, *argv, out],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                cwd=tmp,
                start_new_session=True,
            )
            time.sleep(float(rng.uniform(0.2, 0.8)) * total)
            children = _children(proc.pid)
            os.kill(proc.pid, sig)
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                raise TimeoutError("did not stop") from None
            time.sleep(1.0)
            alive = [c for c in children if _alive(c)]
            for c in alive:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(c, signal.SIGKILL)
            if alive:
                raise Wrong(f"{len(alive)} orphan worker(s) survived {signal.Signals(sig).name}")
            partial: list = []
            if os.path.exists(out):
                try:
                    partial = _row_keys(json.loads(Path(out).read_text()))
                except ValueError:
                    raise Wrong("results file is not valid JSON") from None
            rc, _o, err = _run_cli([*argv, out], timeout=300)
            if rc != 0:
                raise Wrong(f"rerun exit {rc}: {err.strip()[-120:]!r}")
            got = _row_keys(json.loads(Path(out).read_text()))
            if len(got) != len(set(got)):
                raise Wrong("duplicated rows after the rerun")
            if set(got) != set(want):
                raise Wrong(f"rerun has {len(set(got))} rows, the full run {len(set(want))}")
            if not set(partial) <= set(got):
                raise Wrong("rows of the interrupted run were lost")
        return "handled"

    return run


def _row_keys(doc: dict) -> list:
    rows = doc.get("results") or doc.get("episodes") or []
    fields = ("problem", "solver", "preset", "planner", "scenario", "humans", "episode")
    return [tuple(r.get(k) for k in fields) for r in rows]


def _children(pid: int) -> list[int]:
    try:
        out = subprocess.run(["pgrep", "-P", str(pid)], capture_output=True, text=True).stdout
    except OSError:
        return []
    return [int(x) for x in out.split()]


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie is dead
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


# ------------------------------------------------------------------ the list


def cases() -> list[tuple[str, str, Callable[[], object], float]]:
    """(category, name, function, limit [s]) of every adversarial input."""
    out: list[tuple[str, str, Callable[[], object], float]] = []
    for solver, mode in QP_BACKENDS:
        for name, make in _qp_variants():
            out.append(("qp", f"{solver}/{mode} {name}", _qp_case(solver, mode, make), LIMIT_S))
    for text in FAILURE_TEXTS["map_status_text"]:
        out.append(("status", text, _status_case(text), LIMIT_S))
    for kind in ("/dev/zero", "/dev/full", "fifo", "directory"):
        out.append(("results-file", kind, _special_file_case(kind), 60.0))
    big = "99999999999"
    crowd = ["bench", "crowd", "--episodes", "1", "--planner", "straight", "--workers", "1"]
    guar = ["bench", "guarantee", "--episodes", "1", "--humans", "1", "--samples", "20"]
    cli = [
        ["demo", "--q-pos", "1e308"],
        ["demo", "--q-vel", "1e308"],
        ["demo", "--horizon", big],
        ["demo", "--max-steps", big, "--horizon", "5", "--quiet"],
        ["demo", "--max-iterations", big, "--max-steps", "1", "--quiet"],
        ["demo", "--plot", "x.txt"],
        [*crowd, "--q-pos", "1e308"],
        [*crowd, "--q-vel", "1e308"],
        [*crowd, "--seed-offset", big],
        [*crowd, "--workers", big],
        [*crowd, "--humans", big],
        [*crowd, "--episodes", big],
        [*guar, "--samples", big],
        [*guar, "--horizon", big],
        [*guar, "--q-vel", "1e308"],
        [*guar, "--seed-offset", big],
        ["render", "--seed", big, "--out", "{tmp}/x.gif"],
        ["render", "--fps", big, "--out", "{tmp}/x.gif"],
        ["bench", "plan", "--horizon", big, "--steps", "1"],
        ["bench", "plan", "--obstacles", big, "--steps", "1"],
        ["bench", "plan", "--steps", big, "--horizon", "5"],
        ["bench", "plan", "--density", "1e308", "--steps", "1"],
        [
            "bench",
            "plan",
            "--json",
            "/dev/full",
            "--steps",
            "1",
            "--horizon",
            "5",
            "--obstacles",
            "1",
        ],
        [
            "bench",
            "qp",
            "--quick",
            "--problems",
            "step-N10-M2",
            "--solver",
            "piqp",
            "--no-cross-check",
            "--plot",
            "/dev/full",
        ],
        ["bench", "qp", "--time-limit", "1e308", "--quick", "--limit", "1"],
    ]
    for argv in cli:
        out.append(("cli", " ".join(argv[:2] + argv[-2:]), _cli_error_case(argv), 60.0))
    out.append(("cli", "bench qp list | head -1", _pipe_head_case(), 60.0))
    for name, fn in _magnitude_cases():
        out.append(("magnitude", name, _magnitude_case(fn), LIMIT_S))
    for name, fn in _planner_cases():
        out.append(("planner", name, fn, 3 * LIMIT_S if "restore" in name else LIMIT_S))
    for command in ("qp", "crowd"):
        for k, sig in enumerate((signal.SIGKILL, signal.SIGINT, signal.SIGKILL, signal.SIGINT)):
            out.append(
                (
                    "interrupt",
                    f"bench {command} {signal.Signals(sig).name} #{k}",
                    _interrupt_case(command, sig, seed=k),
                    700.0,
                )
            )
    return out


# ------------------------------------------------------------------ running


def _worker(start: int, only: str | None) -> None:
    from sqpnav.errors import SqpnavError

    todo = cases()
    for i in range(start, len(todo)):
        cat, _name, fn, _limit = todo[i]
        if only and cat != only:
            continue
        print(f"START {i}", flush=True)
        try:
            fn()
            outcome, detail = "handled", ""
        except SqpnavError as exc:
            outcome, detail = "handled", f"{type(exc).__name__}: {exc}"
        except Wrong as exc:
            outcome, detail = "wrong", str(exc)
        except _Raw as exc:
            outcome, detail = "raw", str(exc)
        except _Crash as exc:
            outcome, detail = "crash", str(exc)
        except TimeoutError as exc:
            outcome, detail = "hang", str(exc)
        except BaseException as exc:
            outcome, detail = "raw", f"{type(exc).__name__}: {str(exc)[:150]}"
        print("DONE " + json.dumps([i, outcome, detail[:200]]), flush=True)
    print("END", flush=True)


def _drive(only: str | None, verbose: bool) -> dict[str, dict[str, int]]:
    todo = cases()
    results: dict[int, tuple[str, str]] = {}
    start = 0
    while start < len(todo):
        proc = subprocess.Popen(
            [sys.executable, __file__, "--worker", str(start), *(["--only", only] if only else [])],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            preexec_fn=_limit_memory,
            cwd=ROOT,
        )
        assert proc.stdout is not None
        fd = proc.stdout.fileno()
        buf = b""
        current, deadline = None, time.monotonic() + 120.0  # imports first
        done = False
        while not done:
            ready, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:  # the current case hangs
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
                if current is None:
                    raise SystemExit("the worker did not start")
                results[current] = ("hang", f"past {todo[current][3]:g} s")
                start = current + 1
                break
            chunk = os.read(fd, 65536)
            if not chunk:  # the worker died
                rc = proc.wait()
                if current is None:
                    raise SystemExit(f"the worker died before any case (exit {rc})")
                results[current] = ("crash", f"exit {rc}")
                start = current + 1
                break
            buf += chunk
            *lines, buf = buf.split(b"\n")
            for raw in lines:
                line = raw.decode("utf-8", "replace")
                if line.startswith("START "):
                    current = int(line.split()[1])
                    deadline = time.monotonic() + todo[current][3] + 5.0
                elif line.startswith("DONE "):
                    i, outcome, detail = json.loads(line[5:])
                    results[i] = (outcome, detail)
                    current, deadline = None, time.monotonic() + 60.0
                elif line.startswith("END"):
                    proc.wait()
                    start, done = len(todo), True
                    break
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    table: dict[str, dict[str, int]] = {}
    for i, (cat, name, _fn, _lim) in enumerate(todo):
        if i not in results:
            continue
        outcome, detail = results[i]
        row = table.setdefault(
            cat, dict.fromkeys(("inputs", "handled", "wrong", "raw", "crash", "hang"), 0)
        )
        row["inputs"] += 1
        row[outcome] += 1
        if verbose and outcome != "handled":
            print(f"  {outcome:5s} {cat:12s} {name}: {detail}")
    return table


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument(
        "--only", default=None, help="one category (qp, status, results-file, cli, ...)"
    )
    ap.add_argument("--verbose", action="store_true", help="one line per input not handled")
    ap.add_argument("--json", default=None, help="also write the table as JSON")
    args = ap.parse_args()
    if args.worker is not None:
        _worker(args.worker, args.only)
        return
    t0 = time.perf_counter()
    table = _drive(args.only, args.verbose)
    cols = ("inputs", "handled", "wrong", "raw", "crash", "hang")
    print(f"{'category':14s}" + "".join(f"{c:>9s}" for c in cols))
    total = dict.fromkeys(cols, 0)
    for cat, row in table.items():
        print(f"{cat:14s}" + "".join(f"{row[c]:9d}" for c in cols))
        for c in cols:
            total[c] += row[c]
    print(f"{'total':14s}" + "".join(f"{total[c]:9d}" for c in cols))
    print(f"({time.perf_counter() - t0:.0f} s)")
    if args.json:
        Path(args.json).write_text(json.dumps({"table": table, "total": total}, indent=1))


if __name__ == "__main__":
    main()
