"""Reports of ``sqpnav bench qp``: terminal table, CSV, Markdown, runtime-profile PNG."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from sqpnav.bench.runner import SHIFT_MS

__all__ = ["markdown_report", "profile_png", "rich_table", "write_csv"]

_COLUMNS = (
    ("solver", "solver"),
    ("preset", "preset"),
    ("problems", "n"),
    ("success_rate", "success"),
    ("correct_rate", "correct"),
    ("median_ms", "median [ms]"),
    ("p95_ms", "p95 [ms]"),
    ("shifted_geomean_ms", f"sgm{SHIFT_MS:g} [ms]"),
    ("median_iterations", "median it"),
)


def _fmt(key: str, val: Any) -> str:
    """A table cell: rates as percentages, other numbers to 3 digits, – for none."""
    if val is None:
        return "–"
    if isinstance(val, float):
        if not math.isfinite(val):
            return "–"
        if key.endswith("rate"):
            return f"{100 * val:.1f}%"
        return f"{val:.3g}" if abs(val) < 100 else f"{val:.0f}"
    return str(val)


def rich_table(summary: list[dict[str, Any]]) -> Any:
    """A :class:`rich.table.Table` of the summary rows."""
    from rich.table import Table

    t = Table(title="sqpnav bench qp")
    for _, head in _COLUMNS:
        left = head in ("solver", "preset")
        t.add_column(
            head, justify="left" if left else "right", no_wrap=True, min_width=max(6, len(head))
        )
    for row in summary:
        t.add_row(*(_fmt(k, row.get(k, math.nan)) for k, _ in _COLUMNS))
    return t


def warm_cold_rich_table(rows: list[dict[str, Any]]) -> Any:
    """A :class:`rich.table.Table` of :func:`~sqpnav.bench.runner.warm_vs_cold` rows."""
    from rich.table import Table

    t = Table(title="warm vs cold starts (same closed-loop QPs)")
    for head in ("solver", "preset", "pairs", "it cold", "it warm", "ms cold", "ms warm"):
        t.add_column(head, justify="left" if head in ("solver", "preset") else "right")
    for w in rows:
        t.add_row(
            w["solver"],
            w["preset"],
            str(w["pairs"]),
            *(
                _fmt(k, w[k])
                for k in (
                    "median_iterations_cold",
                    "median_iterations_warm",
                    "median_ms_cold",
                    "median_ms_warm",
                )
            ),
        )
    return t


def markdown_table(summary: list[dict[str, Any]]) -> str:
    """The summary as a Markdown table."""
    lines = [
        "| " + " | ".join(h for _, h in _COLUMNS) + " |",
        "|" + "|".join("---" for _ in _COLUMNS) + "|",
    ]
    for row in summary:
        lines.append("| " + " | ".join(_fmt(k, row.get(k, math.nan)) for k, _ in _COLUMNS) + " |")
    return "\n".join(lines)


def markdown_report(doc: dict[str, Any], command: str = "") -> str:
    """A Markdown report: summary table, definitions, failures."""
    meta = doc.get("meta", {})
    rows = doc["results"]
    problems = sorted({r["problem"] for r in rows})
    out = ["# sqpnav bench qp", ""]
    if command:
        out += [f"Command: `{command}`", ""]
    out += [
        f"{len(problems)} problems, {len(rows)} solves. Success: solver reports solved and "
        "primal/dual residuals and duality gap within the preset tolerance (relative; see "
        "`sqpnav/bench/metrics.py`); correct: success with objective within 10·ε of the "
        f"reference (Clarabel at 1e-10, cross-checked with cvxpy). Shifted geometric mean with "
        f"shift {meta.get('shift_ms', SHIFT_MS)} ms.",
        "",
        markdown_table(doc["summary"]),
        "",
    ]
    if doc.get("config"):
        import json

        out += [
            "## Configuration",
            "",
            "The options and parameters this run used (`--config` / `--set` included):",
            "",
            "```json",
            json.dumps(doc["config"], indent=1, sort_keys=True, default=str),
            "```",
            "",
        ]
    wc = doc.get("warm_vs_cold") or []
    if wc:
        out += [
            "## Warm vs cold starts",
            "",
            "The same closed-loop QPs from zero and from the shifted previous solution; "
            "medians over the pairs where both succeeded.",
            "",
            "| solver | preset | pairs | success cold / warm | median it cold / warm "
            "| median ms cold / warm |",
            "|---|---|---|---|---|---|",
        ]
        for w in wc:
            out.append(
                f"| {w['solver']} | {w['preset']} | {w['pairs']} | "
                f"{_fmt('success_rate', w['success_rate_cold'])} / "
                f"{_fmt('success_rate', w['success_rate_warm'])} | "
                f"{_fmt('it', w['median_iterations_cold'])} / "
                f"{_fmt('it', w['median_iterations_warm'])} | "
                f"{_fmt('ms', w['median_ms_cold'])} / {_fmt('ms', w['median_ms_warm'])} |"
            )
        out.append("")
    refs = doc.get("references", {})
    disagree = [k for k, v in refs.items() if v.get("agree") is False]
    out.append(f"Reference cross-check: {len(refs) - len(disagree)}/{len(refs)} agree with cvxpy.")
    fails = [r for r in rows if not r["success"]]
    if fails:
        out += ["", "## Failures", "", "| problem | solver | preset | status | r_p | r_d | gap |"]
        out.append("|---|---|---|---|---|---|---|")
        for r in fails[:200]:
            out.append(
                f"| {r['problem']} | {r['solver']} | {r['preset']} | {r['status']} | "
                f"{r['primal_residual']:.1e} | {r['dual_residual']:.1e} | {r['duality_gap']:.1e} |"
            )
    return "\n".join(out) + "\n"


def write_csv(rows: list[dict[str, Any]], path: str | Path) -> None:
    """All result rows as CSV."""
    if not rows:
        Path(path).write_text("")
        return
    keys = list(rows[0])
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)


def profile_png(rows: list[dict[str, Any]], path: str | Path, preset: str | None = None) -> None:
    """Runtime profile: share of problems solved successfully within time ``t``, per solver."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    presets = sorted({r["preset"] for r in rows}) if preset is None else [preset]
    fig, axes = plt.subplots(1, len(presets), figsize=(5 * len(presets), 4), squeeze=False)
    for ax, pre in zip(axes[0], presets, strict=True):
        rs = [r for r in rows if r["preset"] == pre]
        for solver in sorted({r["solver"] for r in rs}):
            mine = [r for r in rs if r["solver"] == solver]
            t = np.sort([r["runtime_ms"] for r in mine if r["success"]])
            if t.size == 0:
                continue
            share = np.arange(1, t.size + 1) / len(mine)
            ax.step(t, share, where="post", label=solver)
        ax.set_xscale("log")
        ax.set_xlabel("runtime [ms]")
        ax.set_ylabel("share of problems solved")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"preset {pre}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
