"""The README and docs/ against the code: snippets run, commands parse, names and paths exist.

* the README's quick start runs as written, and its test command is what .ci/run runs;
* every ```python block of docs/*.md runs;
* every ``sqpnav ...`` command in the README and docs/*.md (code blocks and inline code)
  is accepted by the ``sqpnav`` argument parser (nothing is run);
* every ``--option`` of a ``python benchmarks/….py`` or ``python examples/….py`` command
  appears in that script's ``--help``;
* every repository path the docs name exists;
* every public name (a module's ``__all__``) appears in the README or docs/*.md.
"""

from __future__ import annotations

import importlib
import pkgutil
import re
import runpy
import shlex
import sys
from pathlib import Path

import pytest

import sqpnav
from sqpnav import InputError, Planner

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _all_docs() -> str:
    return "\n".join(_text(p) for p in PAGES)


def _blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced code block, in order."""
    out, lang, body = [], None, []
    for line in text.splitlines():
        if line.startswith("```"):
            if lang is None:
                lang, body = line[3:].strip(), []
            else:
                out.append((lang, "\n".join(body) + "\n"))
                lang = None
        elif lang is not None:
            body.append(line)
    return out


def _prose(text: str) -> str:
    """``text`` without its fenced code blocks."""
    return re.sub(r"^```.*?^```[^\n]*$", "", text, flags=re.S | re.M)


def _commands(prefix: str) -> list[tuple[str, str]]:
    """(page, command) for every command starting with ``prefix`` in the docs.

    Code blocks: lines joined at trailing backslashes, comments dropped, ``&&`` chains
    split, a leading ``.venv/bin/`` removed. Inline code: spans starting with ``prefix``.
    Synopses (``[...]``, ``|``, ``<...>``, ``...``) are skipped.
    """
    out = []
    for page in PAGES:
        text = _text(page)
        lines = []
        for lang, block in _blocks(text):
            if lang not in ("", "bash"):
                continue
            joined = re.sub(r"\\\n\s*", " ", block)
            for line in joined.splitlines():
                for part in line.split("#")[0].split("&&"):
                    lines.append(part.strip().removeprefix(".venv/bin/"))
        lines += re.findall(r"`([^`\n]+)`", _prose(text))
        for cmd in lines:
            if not cmd.startswith(prefix + " ") and cmd != prefix:
                continue
            if any(tok in cmd for tok in ("[", "|", "<", "...", "…")):
                continue
            out.append((page.name, cmd))
    return out


def test_readme_quick_start_runs(capsys):
    blocks = [body for lang, body in _blocks(_text(ROOT / "README.md")) if lang == "python"]
    assert blocks, "README has no python block"
    namespace: dict = {}
    exec(compile(blocks[0], "README.md", "exec"), namespace)
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "solved"
    assert namespace["result"].margins.min() >= 0.0
    assert namespace["result"].states.shape == (26, 3)


def test_ci_runs_the_readme_test_command():
    bash = [body for lang, body in _blocks(_text(ROOT / "README.md")) if lang == "bash"]
    assert len(bash) >= 2 and "sqpnav demo" in bash[0] and "pytest" in bash[1]
    ci = _text(ROOT / ".ci" / "run")
    assert bash[1].strip() in ci


@pytest.mark.parametrize("page", sorted((ROOT / "docs").glob("*.md")), ids=lambda p: p.name)
def test_docs_python_blocks_run(page, capsys):
    blocks = [body for lang, body in _blocks(_text(page)) if lang == "python"]
    for i, block in enumerate(blocks):
        exec(compile(block, f"{page.name} block {i}", "exec"), {})
    capsys.readouterr()


def test_docs_sqpnav_commands_parse(tmp_path, monkeypatch):
    from sqpnav.cli import build_parser

    commands = _commands("sqpnav")
    assert len(commands) >= 10
    monkeypatch.chdir(tmp_path)
    bad = []
    for page, cmd in commands:
        argv = shlex.split(cmd)[1:]
        for i, tok in enumerate(argv[:-1]):  # input files (--metrics X) must exist
            if tok == "--metrics":
                Path(argv[i + 1]).write_text('{"summary": []}', encoding="utf-8")
            if tok == "--replay-file":
                Path(argv[i + 1]).write_text("0 1 0.0 0.0\n", encoding="utf-8")
        try:
            build_parser().parse_args(argv)
        except SystemExit as exc:
            if exc.code:
                bad.append(f"{page}: {cmd}")
    assert not bad, "commands the parser rejects:\n" + "\n".join(bad)


def test_docs_script_options_exist(capsys, monkeypatch):
    scripts: dict[str, set[str]] = {}
    for _, cmd in _commands("python"):
        argv = shlex.split(cmd)
        if len(argv) < 2 or not argv[1].endswith(".py"):
            continue
        scripts.setdefault(argv[1], set()).update(a for a in argv[2:] if a.startswith("--"))
    assert any(s.startswith("benchmarks/") for s in scripts)
    assert any(s.startswith("examples/") for s in scripts)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    bad = []
    for script, options in sorted(scripts.items()):
        path = ROOT / script
        assert path.is_file(), script
        monkeypatch.setattr(sys, "argv", [str(path), "--help"])
        capsys.readouterr()
        with pytest.raises(SystemExit) as exit_info:  # argparse exits after printing the help
            runpy.run_path(str(path), run_name="__main__")
        assert exit_info.value.code in (0, None), f"{script} --help exited {exit_info.value.code}"
        help_text = capsys.readouterr().out
        bad += [f"{script} {o}" for o in sorted(options) if o not in help_text]
    assert not bad, "options missing from --help:\n" + "\n".join(bad)


def test_paths_named_in_the_docs_exist():
    names = set(
        re.findall(
            r"(?<![\w/.-])((?:sqpnav|benchmarks|examples|tests|docs)/[\w/.-]*\w\.(?:py|md|png))",
            _all_docs(),
        )
    )
    assert names
    missing = sorted(n for n in names if not (ROOT / n).exists())
    assert not missing, f"paths named in the docs that do not exist: {missing}"


def test_every_public_name_is_documented():
    docs = _all_docs()
    submodules = sorted(m.name for m in pkgutil.walk_packages(sqpnav.__path__, "sqpnav."))
    modules = ["sqpnav", *submodules]
    missing = []
    for name in modules:
        for public in getattr(importlib.import_module(name), "__all__", ()):
            if not re.search(rf"(?<!\w){re.escape(public)}(?!\w)", docs):
                missing.append(f"{name}.{public}")
    assert not missing, f"public names missing from README.md and docs/*.md: {missing}"


def test_planner_rejects_a_non_config():
    with pytest.raises(InputError, match="config must be a PlannerConfig, got str"):
        Planner("fast")  # type: ignore[arg-type]
