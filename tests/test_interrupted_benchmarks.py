"""Interrupted benchmarks lose nothing (issue 17 defect 6, issue 16 item 4).

``sqpnav bench qp`` and ``sqpnav bench crowd --workers 2`` get SIGKILL or SIGINT at
a seeded random point of a tiny run; then no pool worker may survive, the results
file must be valid JSON (or absent: killed before the first save), and a rerun of
the same command must complete it: exactly the rows of an uninterrupted run, none
twice, the interrupted run's rows kept as they were (not run again). Before the
fix a SIGKILLed ``bench crowd`` left both workers running, ``bench qp`` saved only
at the end (non-atomically) and ``bench crowd`` could not resume at all.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux /proc")

SQPNAV = [sys.executable, "-c", "import sys; from sqpnav.cli import main; sys.exit(main())"]
COMMANDS = {
    "qp": [
        "bench",
        "qp",
        "--quick",
        "--solver",
        "piqp,clarabel",
        "--preset",
        "low,default",
        "--no-cross-check",
        "--no-progress",
        "--json",
    ],
    "crowd": [
        "bench",
        "crowd",
        "--episodes",
        "6",
        "--planner",
        "straight,orca",
        "--workers",
        "2",
        "--no-progress",
        "--json",
    ],
}


def _rows(path: Path) -> list[dict]:
    doc = json.loads(path.read_text())
    return doc.get("results") or doc.get("episodes") or []


def _key(row: dict) -> tuple:
    fields = ("problem", "solver", "preset", "planner", "scenario", "humans", "episode")
    return tuple(row.get(k) for k in fields)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _run(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([*SQPNAV, *argv], capture_output=True, text=True, timeout=900, cwd=cwd)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """One uninterrupted run per command: its run time and its rows."""
    out = {}
    for name, argv in COMMANDS.items():
        d = tmp_path_factory.mktemp(f"ref-{name}")
        t0 = time.monotonic()
        proc = _run([*argv, str(d / "r.json")], d)
        assert proc.returncode == 0, proc.stderr[-1000:]
        out[name] = (time.monotonic() - t0, _rows(d / "r.json"))
    return out


@pytest.mark.parametrize("command", sorted(COMMANDS))
@pytest.mark.parametrize(("sig", "seed"), [(signal.SIGKILL, 1), (signal.SIGINT, 2)])
def test_interrupt_then_rerun_completes_without_lost_or_duplicated_rows(
    command, sig, seed, reference, tmp_path
):
    total, ref_rows = reference[command]
    path = tmp_path / "r.json"
    argv = [*COMMANDS[command], str(path)]
    proc = subprocess.Popen(
        [*SQPNAV, *argv],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        cwd=tmp_path,
        start_new_session=True,
    )
    # a seeded point of the run once it is under way (the first rows saved, or the
    # pool's workers started), before its end
    t0 = time.monotonic()
    while time.monotonic() - t0 < 300 and proc.poll() is None:
        if path.exists() or _children(proc.pid):
            break
        time.sleep(0.05)
    time.sleep(float(np.random.default_rng(seed).uniform(0.0, 0.3)) * total)
    workers = _children(proc.pid)
    os.kill(proc.pid, sig)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"{signal.Signals(sig).name} did not stop the command")
    if sig == signal.SIGINT:
        # 130: sqpnav's "interrupted"; 0: it had finished already; -2: the signal's
        # default action (seen once in a loaded full run, not reproduced alone)
        assert proc.returncode in (130, 0, -2), err[-500:]
        assert "Traceback" not in err.decode()
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    survivors = [w for w in workers if _alive(w)]
    for w in survivors:
        os.kill(w, signal.SIGKILL)
    assert not survivors, f"{len(survivors)} worker(s) survived {signal.Signals(sig).name}"

    partial = _rows(path) if path.exists() else []  # valid JSON (json.loads raises else)
    assert len({_key(r) for r in partial}) == len(partial)
    rerun = _run(argv, tmp_path)
    assert rerun.returncode == 0, rerun.stderr[-1000:]
    final = _rows(path)
    keys = [_key(r) for r in final]
    assert len(keys) == len(set(keys)), "a row appears twice"
    assert set(keys) == {_key(r) for r in ref_rows}, "rows lost or added by the resume"
    by_key = {_key(r): r for r in final}
    for r in partial:  # kept as saved (a timing field proves they were not run again)
        assert by_key[_key(r)] == r
