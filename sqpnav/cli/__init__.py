"""The ``sqpnav`` command line: one module per subcommand.

:mod:`sqpnav.cli.main` builds the parser and dispatches; :mod:`sqpnav.cli.options`
holds the option types and output helpers every subcommand shares;
:mod:`sqpnav.cli.demo`, :mod:`sqpnav.cli.bench_qp`, :mod:`sqpnav.cli.bench_plan`
and :mod:`sqpnav.cli.sim` (``bench crowd``, ``bench guarantee``, ``render``)
register their subcommands. Library code never imports this package.
"""

from sqpnav.cli.main import build_parser, main
from sqpnav.cli.options import (
    CliParser,
    ParagraphFormatter,
    ProgressBar,
    fail,
    input_file,
    int_at_least,
    int_list,
    name_list,
    nonnegative_float,
    output_file,
    positive_float,
    risk_level,
    solver_name,
    write_json,
)

__all__ = [
    "CliParser",
    "ParagraphFormatter",
    "ProgressBar",
    "build_parser",
    "fail",
    "input_file",
    "int_at_least",
    "int_list",
    "main",
    "name_list",
    "nonnegative_float",
    "output_file",
    "positive_float",
    "risk_level",
    "solver_name",
    "write_json",
]
