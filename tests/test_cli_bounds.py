"""Absurd numbers and special files on the command line (issue 17, defects 2, 7 and 9).

Before the fix: ``--q-pos 1e308`` raised OverflowError, ``--seed-offset`` /
``render --seed 99999999999`` ValueError, ``--workers 99999999999``
OverflowError, ``--horizon`` / ``--obstacles`` / ``--humans`` / ``--samples
99999999999`` ArrayMemoryError, ``demo --plot x.txt`` ValueError after the whole
run, ``bench plan --json /dev/full`` OSError with exit 1; ``bench qp --json
/dev/zero`` read the resume file until the kernel killed it; ``bench qp | head``
exited 1 (rich's SystemExit) instead of 141. Each must now be one line on stderr
naming the option, exit code 2, and the bound must be in ``--help``.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys

import pytest

from sqpnav.cli import main

pytest.importorskip("rich")

BIG = "99999999999"
CROWD = ["bench", "crowd", "--episodes", "1", "--planner", "straight", "--workers", "1"]
GUAR = ["bench", "guarantee", "--episodes", "1", "--humans", "1", "--samples", "20"]
PLAN = ["bench", "plan", "--steps", "1", "--horizon", "5", "--obstacles", "1"]
QP = ["bench", "qp", "--quick", "--problems", "step-N10-M2", "--solver", "piqp", "--no-cross-check"]

#: (argv, option the error names, the bound the option's --help must state)
ABSURD = [
    (["demo", "--q-pos", "1e308"], "--q-pos", "[0, 100]"),
    (["demo", "--q-vel", "1e308"], "--q-vel", "[0, 100]"),
    (["demo", "--horizon", BIG], "--horizon", "1..1000"),
    (["demo", "--max-steps", BIG], "--max-steps", "1..1000000"),
    (["demo", "--max-iterations", BIG], "--max-iterations", "1..1000"),
    ([*CROWD, "--q-pos", "1e308"], "--q-pos", "[0, 100]"),
    ([*CROWD, "--q-vel", "1e200"], "--q-vel", "[0, 100]"),
    ([*CROWD, "--seed-offset", BIG], "--seed-offset", "0..2147483647"),
    ([*CROWD, "--workers", BIG], "--workers", "(4 per CPU)"),
    ([*CROWD, "--humans", BIG], "--humans", "0..1000"),
    ([*CROWD, "--humans", f"5,{BIG}"], "--humans", "0..1000"),
    ([*CROWD, "--episodes", BIG], "--episodes", "1..1000000"),
    ([*GUAR, "--samples", BIG], "--samples", "1..1000000"),
    ([*GUAR, "--horizon", BIG], "--horizon", "1..1000"),
    ([*GUAR, "--humans", BIG], "--humans", "1..1000"),
    ([*GUAR, "--q-vel", "1e308"], "--q-vel", "[0, 100]"),
    ([*GUAR, "--seed-offset", BIG], "--seed-offset", "0..2147483647"),
    (["render", "--seed", BIG], "--seed", "0..2147483647"),
    (["render", "--fps", BIG], "--fps", "1..240"),
    ([*PLAN, "--horizon", BIG], "--horizon", "1..1000"),
    ([*PLAN, "--obstacles", BIG], "--obstacles", "0..1000"),
    ([*PLAN, "--steps", BIG], "--steps", "1..1000000"),
    ([*PLAN, "--density", "1e308"], "--density", "(0, 10]"),
    ([*PLAN, "--seed", BIG], "--seed", "0..2147483647"),
    ([*QP, "--time-limit", "1e308"], "--time-limit", "(0, 86400]"),
    ([*QP, "--limit", BIG], "--limit", "1000000"),
]


def _help_text(argv: list[str], capsys) -> str:
    cmd = argv[:2] if argv[0] == "bench" else argv[:1]
    assert main([*cmd, "--help"]) == 0
    return " ".join(capsys.readouterr().out.split())


def _one_line_error(code: int, capsys, option: str) -> str:
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and option in lines[0] and "error:" in lines[0]
    return lines[0]


@pytest.mark.parametrize(("argv", "option", "bound"), ABSURD, ids=[" ".join(a[0]) for a in ABSURD])
def test_absurd_number_is_a_one_line_error_with_the_bound_in_help(argv, option, bound, capsys):
    line = _one_line_error(main(argv), capsys, option)
    assert BIG in line or "1e" in line
    assert bound in _help_text(argv, capsys)


@pytest.mark.parametrize(
    "argv",
    [
        ["demo", "--max-steps", "1", "--plot", "{tmp}/x.txt"],
        [*CROWD, "--plot", "{tmp}/chart.json"],
        [*QP, "--plot", "{tmp}/profile.csv"],
    ],
)
def test_plot_needs_an_image_suffix_before_the_run(argv, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    argv = [a.format(tmp=tmp_path) for a in argv]
    line = _one_line_error(main(argv), capsys, "--plot")
    assert "image format" in line and "png" in line
    assert list(tmp_path.iterdir()) == []


SPECIAL = ["/dev/zero", "/dev/full", "fifo", "directory"]


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero and /dev/full")
@pytest.mark.parametrize("kind", SPECIAL)
@pytest.mark.parametrize(
    ("argv", "option"),
    [(QP, "--json"), (PLAN, "--json"), (QP, "--csv"), (CROWD, "--json")],
)
def test_only_regular_files_are_output_files(kind, argv, option, tmp_path):
    """In a subprocess with a timeout: before the fix a FIFO blocked and /dev/zero was read
    until the memory ran out."""
    if kind == "fifo":
        path = str(tmp_path / "results.json")
        os.mkfifo(path)
    elif kind == "directory":
        path = str(tmp_path)
    else:
        path = kind
    code = "import sys; from sqpnav.cli import main; sys.exit(main(sys.argv[1:]))"
    proc = subprocess.run(
        [sys.executable, "-c", code, *argv, option, path],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr[-500:]
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert (option in lines[0] and path in lines[0] and "not a regular file" in lines[0]) or (
        kind == "directory" and "is a directory" in lines[0]
    )


def test_load_results_refuses_special_files(tmp_path):
    from sqpnav.bench.runner import load_results
    from sqpnav.errors import InputError

    with pytest.raises(InputError, match="not a regular file"):
        load_results("/dev/zero")
    fifo = tmp_path / "f.json"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        load_results(fifo)
    assert load_results(os.devnull) == {}


def test_devnull_is_still_an_output(capsys):
    assert main([*QP, "--json", os.devnull]) == 0
    assert "rows in" in capsys.readouterr().out


@pytest.mark.parametrize(
    "cmd",
    [
        "bench qp list",
        "bench qp --quick --problems step-N10-M2 --solver piqp --no-cross-check",
    ],
)
def test_closed_stdout_exits_141(cmd, tmp_path):
    """``sqpnav ... | head``: the shell sees 141 (SIGPIPE), as for any Unix tool."""
    code = "import sys; from sqpnav.cli import main; sys.exit(main())"
    # `| true` closes the pipe at once (the command writes seconds later, after its
    # imports); with `| head` a small output can fit the pipe buffer before head exits
    shell = f"{sys.executable} -c {shlex.quote(code)} {cmd} | true; "
    shell += "echo ${PIPESTATUS[0]}"
    out = subprocess.run(
        ["bash", "-c", shell], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert out.stdout.strip().splitlines()[-1] == "141", out.stderr[-500:]
    assert "Traceback" not in out.stderr
