"""The documentation site's sources against the repository (no Sphinx needed).

* the README's site-build command is what ``.ci/run`` runs, and the ``docs`` extra
  installs what ``docs/conf.py`` loads;
* every Markdown page of ``docs/`` is in a toctree (else the site build warns);
* every test a page points to (``tests/<file>.py::<test>``) exists, so the theory
  page's "checked by" pointers cannot go stale;
* the API-page generator documents every public name exactly once.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _fenced(text: str, lang: str) -> list[str]:
    return re.findall(rf"^```{re.escape(lang)}\n(.*?)^```", text, flags=re.S | re.M)


def test_readme_docs_command_is_what_ci_runs():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    builds = [b.strip() for b in _fenced(readme, "bash") if "sphinx-build" in b]
    assert len(builds) == 1, "the README gives one site-build command"
    assert "-W --keep-going" in builds[0] and "'.[docs]'" in builds[0]
    assert builds[0] in (ROOT / ".ci" / "run").read_text(encoding="utf-8")


def test_docs_extra_covers_the_configured_extensions():
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    extra = re.search(r"^docs = \[(.*?)\]", pyproject, flags=re.M | re.S)
    assert extra, "pyproject.toml has no docs extra"
    conf = (DOCS / "conf.py").read_text(encoding="utf-8")
    for package, used in [("sphinx", "sphinx.ext"), ("furo", '"furo"'), ("myst-parser", "myst")]:
        assert used in conf
        assert f'"{package}' in extra.group(1), f"the docs extra lacks {package}"


def test_every_page_is_in_a_toctree():
    listed: set[str] = set()
    for page in DOCS.glob("*.md"):
        for block in _fenced(page.read_text(encoding="utf-8"), "{toctree}"):
            for line in block.splitlines():
                line = line.strip()
                if line and not line.startswith(":"):
                    listed.add(line.removesuffix(".md"))
    pages = {p.stem for p in DOCS.glob("*.md")} - {"index"}
    assert pages - listed == set(), "pages in no toctree (the site build fails)"
    assert listed - pages - {"reference/index"} == set(), "toctree entries without a page"


def test_test_pointers_in_the_docs_exist():
    pointers = set()
    for page in [ROOT / "README.md", *DOCS.glob("*.md")]:
        pointers |= set(re.findall(r"tests/(test_\w+\.py)::(test_\w+)", page.read_text("utf-8")))
    assert len(pointers) >= 10
    missing = []
    for file, name in sorted(pointers):
        path = ROOT / "tests" / file
        if not path.is_file() or not re.search(rf"^def {name}\(", path.read_text("utf-8"), re.M):
            missing.append(f"tests/{file}::{name}")
    assert not missing, f"tests named in the docs that do not exist: {missing}"


def test_api_generator_documents_every_public_name_once(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(DOCS))
    sys.modules.pop("_apigen", None)
    import _apigen

    modules = _apigen.public_modules()
    order = _apigen.write_reference(tmp_path)
    text = {m: (tmp_path / f"{m}.rst").read_text(encoding="utf-8") for m in order}
    directive = re.compile(r"^\.\. (?:auto\w+|py:data):: (\w+)$", re.M)
    described = [(m, name) for m in order for name in directive.findall(text[m])]
    assert len(described) == len(set(described))
    for module in modules:
        for name in getattr(module, "__all__", ()):
            homes = [m for m, n in described if n == name]
            obj = getattr(module, name)
            same = [m for m in homes if getattr(sys.modules[m], name) is obj]
            assert len(same) == 1, f"{module.__name__}.{name} is described {len(same)} times"
    index = (tmp_path / "index.rst").read_text(encoding="utf-8")
    assert all(f"   {m}" in index for m in order)
