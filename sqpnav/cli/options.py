"""Option types and output helpers shared by every ``sqpnav`` subcommand.

Each option type parses one command-line value and raises
:class:`argparse.ArgumentTypeError` with a one-line message naming the value,
so that a bad value stops the command with exit code 2 before any solver
starts. :func:`write_json` writes strict JSON (non-finite numbers as ``null``),
:class:`ProgressBar` draws a rich progress bar on stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

__all__ = [
    "CliParser",
    "ParagraphFormatter",
    "ProgressBar",
    "console",
    "fail",
    "float_in",
    "input_file",
    "int_at_least",
    "int_list",
    "is_regular_output",
    "max_workers",
    "name_list",
    "nonnegative_float",
    "output_file",
    "positive_float",
    "risk_level",
    "solver_name",
    "write_json",
]


class CliParser(argparse.ArgumentParser):
    """An :class:`argparse.ArgumentParser` whose usage errors are one line.

    ``<prog>: error: <message> (see '<prog> --help')`` on stderr and exit
    code 2; subparsers created from it are of the same class.
    """

    def error(self, message: str) -> NoReturn:
        """Print the one-line error and exit with status 2."""
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


class ParagraphFormatter(argparse.HelpFormatter):
    """Help formatter that re-wraps each blank-line separated paragraph of a description.

    Unlike the default formatter it keeps paragraphs apart, so a description
    can have separate paragraphs for what the command does, its outputs and
    its exit codes.
    """

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        paragraphs = [p for p in text.split("\n\n") if p.strip()]
        return "\n\n".join(
            super(ParagraphFormatter, self)._fill_text(p, width, indent) for p in paragraphs
        )


# ---------------------------------------------------------------- option types
# Each returns a function for ``add_argument(type=...)``; argparse prefixes the
# message with ``argument --option:``, so errors name both option and value.


#: largest seed or seed offset an option accepts: numpy's legacy ``RandomState`` (the
#: CrowdNav layouts) takes seeds below 2**32, and seed_base + offset + episode must fit
MAX_SEED = 2**31 - 1
#: largest horizon [steps] an option accepts (the QP grows linearly with it)
MAX_HORIZON = 1000
#: largest number of people / obstacles an option accepts
MAX_PEOPLE = 1000
#: largest count of episodes, steps or samples an option accepts
MAX_COUNT = 10**6
#: largest per-step noise an option accepts [m] or [m/s] (larger ones overflow the
#: covariances within a long horizon)
MAX_NOISE = 100.0


def max_workers() -> int:
    """Largest ``--workers`` accepted: 4 processes per CPU (at least 4)."""
    return 4 * max(1, os.cpu_count() or 1)


def int_at_least(low: int, high: int | None = None) -> Callable[[str], int]:
    """Option type: an integer ``>= low`` (and ``<= high`` when given).

    Errors: ``must be an integer >= low, got '…'`` or ``must be an integer in
    [low, high], got '…'``. Put the bound in the option's help (``bound_text``).
    """
    what = f"an integer >= {low}" if high is None else f"an integer in [{low}, {high}]"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = f"int>={low}" if high is None else f"int[{low},{high}]"
    return parse


def int_list(low: int, high: int | None = None) -> Callable[[str], list[int]]:
    """Option type: comma-separated integers ``>= low`` (and ``<= high``), no empty items."""
    one = int_at_least(low, high)
    what = f"integers >= {low}" if high is None else f"integers in [{low}, {high}]"

    def parse(text: str) -> list[int]:
        items = [s.strip() for s in text.split(",")]
        if not items or any(not s for s in items):
            raise argparse.ArgumentTypeError(
                f"must be comma-separated {what} (e.g. 5,10,20), got {text!r}"
            )
        try:
            return [one(s) for s in items]
        except argparse.ArgumentTypeError:
            raise argparse.ArgumentTypeError(
                f"must be comma-separated {what} (e.g. 5,10,20), got {text!r}"
            ) from None

    parse.__name__ = "int_list"
    return parse


def float_in(low: float, high: float, *, low_open: bool = False) -> Callable[[str], float]:
    """Option type: a finite number in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    what = f"a number in {'(' if low_open else '['}{low:g}, {high:g}]"

    def parse(text: str) -> float:
        value = _finite_float(text, what)
        if value < low or (low_open and value == low) or value > high:
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    parse.__name__ = "float"
    return parse


def name_list(known: Callable[[], Sequence[str]], what: str) -> Callable[[str], list[str]]:
    """Option type: comma-separated names, each in ``known()`` (no empty items).

    Errors: ``must be comma-separated <what>s, got '…'`` and ``unknown <what> '…';
    available: …``.
    """

    def parse(text: str) -> list[str]:
        names = [s.strip() for s in text.split(",")]
        if any(not s for s in names):
            raise argparse.ArgumentTypeError(f"must be comma-separated {what}s, got {text!r}")
        avail = list(known())
        bad = [s for s in names if s not in avail]
        if bad:
            raise argparse.ArgumentTypeError(
                f"unknown {what} {', '.join(map(repr, bad))}; available: {', '.join(avail)}"
            )
        return names

    parse.__name__ = f"{what}_list"
    return parse


def _finite_float(text: str, what: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def positive_float(text: str) -> float:
    """Option type: a finite number ``> 0``."""
    value = _finite_float(text, "a number > 0")
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """Option type: a finite number ``>= 0``."""
    value = _finite_float(text, "a number >= 0")
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def risk_level(text: str) -> float:
    """Option type: a per-constraint collision probability in ``(0, 0.5]``."""
    value = _finite_float(text, "a probability in (0, 0.5]")
    if not 0.0 < value <= 0.5:
        raise argparse.ArgumentTypeError(f"must be in (0, 0.5], got {text!r}")
    return value


def solver_name(text: str) -> str:
    """Option type: an installed QP solver the planner can use (``piqp``, ``osqp``, ...)."""
    from sqpnav.solvers.registry import available_solvers

    names = available_solvers()
    if text not in names:
        raise argparse.ArgumentTypeError(
            f"unknown or not installed solver {text!r}; available: {', '.join(names)}"
        )
    return text


def output_file(
    stdout_ok: bool = False, needs: str | None = None, image: bool = False
) -> Callable[[str], str]:
    """Option type: a file path that can be written now (``-`` = stdout when ``stdout_ok``).

    The directory must exist (it is not created); the check opens the file for
    appending, so an existing file is kept as it is and a new one is removed
    again. ``needs`` names a module the output needs (``"matplotlib"``),
    checked too. ``image``: the suffix must be an image format matplotlib writes
    (``x.txt`` is refused while parsing, not after the run).
    """

    def parse(text: str) -> str:
        if stdout_ok and text == "-":
            return text
        if not text:
            raise argparse.ArgumentTypeError("must be a file path, got ''")
        if needs is not None and importlib.util.find_spec(needs) is None:
            raise argparse.ArgumentTypeError(
                f"writing {text!r} needs {needs}: pip install 'sqpnav[plot]'"
            )
        path = Path(text)
        parent = path.parent
        if image:
            formats = _image_formats()
            suffix = path.suffix.lower().lstrip(".")
            if suffix not in formats:
                raise argparse.ArgumentTypeError(
                    f"cannot write {text!r}: the suffix must be an image format "
                    f"({', '.join(sorted(formats))})"
                )
        if path.is_dir():
            raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
        if path.exists() and not is_regular_output(path):
            # a FIFO blocks the writeability check, /dev/zero would be read forever as a
            # results file, /dev/full fails every write
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a regular file (only regular files, or {os.devnull}, "
                "can be output files)"
            )
        if not parent.exists():
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: directory {str(parent)!r} does not exist"
            )
        if not parent.is_dir():
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: {str(parent)!r} is not a directory"
            )
        existed = path.exists()
        try:
            with open(path, "a"):
                pass
        except OSError as exc:
            raise argparse.ArgumentTypeError(
                f"cannot write {text!r}: {exc.strerror or exc}"
            ) from None
        if not existed:
            path.unlink(missing_ok=True)
        return text

    parse.__name__ = "output_file"
    return parse


def _image_formats() -> set[str]:
    """File suffixes matplotlib can save figures as (``png``, ``pdf``, ``svg``, ...)."""
    from matplotlib.backend_bases import FigureCanvasBase

    return set(FigureCanvasBase.get_supported_filetypes())


def is_regular_output(path: str | Path) -> bool:
    """Whether ``path`` (which exists) may be an output file: a regular file or ``os.devnull``."""
    p = Path(path)
    return p.is_file() or os.path.realpath(p) == os.path.realpath(os.devnull)


def input_file(text: str) -> str:
    """Option type: an existing, readable file."""
    path = Path(text)
    if not path.is_file():
        why = "is a directory" if path.is_dir() else "does not exist"
        raise argparse.ArgumentTypeError(f"cannot read {text!r}: it {why}")
    if not os.access(path, os.R_OK):
        raise argparse.ArgumentTypeError(f"cannot read {text!r}: permission denied")
    return text


def _finite_or_none(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _finite_or_none(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite_or_none(v) for v in x]
    if isinstance(x, np.generic | np.ndarray):
        return _finite_or_none(x.tolist())
    return x


def write_json(doc: Any, path: str, indent: int = 2) -> None:
    """Write ``doc`` as strict JSON (non-finite numbers as ``null``) to ``path``, ``-`` = stdout.

    Files are written atomically (:func:`sqpnav.bench.atomic.write_atomic`): an
    interrupted write leaves the previous file whole.
    """
    from sqpnav.bench.atomic import write_atomic

    text = json.dumps(_finite_or_none(doc), indent=indent, allow_nan=False) + "\n"
    if path == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        write_atomic(path, text)


class ProgressBar:
    """A rich progress bar on stderr, or nothing when rich is missing or ``enabled`` is false.

    Use as a context manager; :meth:`advance` moves it on (and may replace the
    description). ``transient`` bars disappear when done.
    """

    def __init__(
        self, total: int, enabled: bool, description: str = "", transient: bool = False
    ) -> None:
        self._bar: Any = None
        self._task: Any = None
        if not enabled:
            return
        try:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )
        except ImportError:
            return
        self._bar = Progress(
            "[progress.description]{task.description}",
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=console(stderr=True),
            transient=transient,
        )
        self._task = self._bar.add_task(description, total=total)

    def __enter__(self) -> ProgressBar:
        if self._bar is not None:
            self._bar.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._bar is not None:
            self._bar.stop()

    def advance(self, n: int = 1, description: str | None = None) -> None:
        """Advance by ``n`` steps; ``description`` replaces the label when given."""
        if self._bar is not None:
            if description is None:
                self._bar.advance(self._task, n)
            else:
                self._bar.update(self._task, advance=n, description=description)


def console(**kwargs: Any) -> Any:
    """A :class:`rich.console.Console` whose closed pipe raises :class:`BrokenPipeError`.

    rich's own console exits with status 1 when stdout is closed early (``| head``);
    this one lets the error reach :func:`sqpnav.cli.main.main`, which exits 141 as
    a shell does for SIGPIPE. ``kwargs`` go to ``Console``.
    """
    from rich.console import Console

    class _PipeConsole(Console):
        def on_broken_pipe(self) -> None:
            self.quiet = True
            raise BrokenPipeError("stdout was closed")

    return _PipeConsole(**kwargs)


def fail(prog: str, message: str) -> int:
    """Print ``<prog>: error: <message>`` on stderr and return the exit status 2."""
    sys.stderr.write(f"{prog}: error: {message}\n")
    return 2
