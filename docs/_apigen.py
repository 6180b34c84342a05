"""Write the API reference pages of the documentation site from the modules' ``__all__``.

Every public module of ``sqpnav`` (no ``_``-prefixed part) that defines ``__all__`` is
a candidate page. A name re-exported by several modules (``sqpnav.Planner`` is
``sqpnav.planner.Planner``) is documented once, on the page of the shallowest module
below the top level that exports it (ties: the module that defines it, then the
alphabetical first); the top-level page lists the package's re-exports with links.
So new modules and names appear on the next build without editing anything, and no
object is described twice.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType

import sqpnav

TOP = "sqpnav"


@dataclass
class _Page:
    module: str
    names: list[str] = field(default_factory=list)


def public_modules() -> list[ModuleType]:
    """The top-level package and every public submodule, imported, in name order."""
    names = [TOP]
    for info in pkgutil.walk_packages(sqpnav.__path__, TOP + "."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return [importlib.import_module(n) for n in sorted(names)]


def _kind(obj: object) -> str:
    if inspect.isclass(obj):
        if issubclass(obj, BaseException):
            return "exception"
        return "class"
    if inspect.isfunction(obj) or inspect.isbuiltin(obj) or inspect.ismethod(obj):
        return "function"
    return "data"


def assign(modules: list[ModuleType]) -> tuple[dict[str, _Page], dict[str, str]]:
    """Pages by module name and, for every top-level name, the page that documents it."""
    exporters: dict[tuple[str, int], list[str]] = {}
    for module in modules:
        for name in getattr(module, "__all__", ()):
            obj = getattr(module, name)
            exporters.setdefault((name, id(obj)), []).append(module.__name__)
    pages: dict[str, _Page] = {}
    home: dict[tuple[str, int], str] = {}
    for key, mods in exporters.items():
        name = key[0]
        below = [m for m in mods if m != TOP] or mods
        defining = getattr(getattr(importlib.import_module(below[0]), name), "__module__", "")
        best = min(below, key=lambda m: (m.count("."), m != defining, m))
        home[key] = best
        pages.setdefault(best, _Page(best)).names.append(name)
    top = importlib.import_module(TOP)
    links = {n: home[(n, id(getattr(top, n)))] for n in getattr(top, "__all__", ())}
    return pages, links


def _title(text: str, char: str = "=") -> str:
    return f"{text}\n{char * len(text)}\n"


def attribute_comments() -> dict[str, list[str]]:
    """Module-level ``#:`` doc comments of every sqpnav module (private ones too), by name.

    A constant re-exported by a package keeps the comment written where it is assigned.
    """
    from sphinx.pycode import ModuleAnalyzer

    names = [TOP, *(i.name for i in pkgutil.walk_packages(sqpnav.__path__, TOP + "."))]
    out: dict[str, list[str]] = {}
    for module in sorted(names):
        try:
            docs = ModuleAnalyzer.for_module(module).find_attr_docs()
        except Exception:  # no source available: nothing to read
            continue
        for (scope, attr), lines in docs.items():
            if scope == "" and attr not in out:
                while lines and not lines[-1].strip():
                    lines = lines[:-1]
                if any(line[:1].isspace() for line in lines):  # aligned text: keep as is
                    lines = ["::", "", *(f"   {line}" for line in lines)]
                out[attr] = list(lines)
    return out


def _describe(obj: object) -> str:
    """A one-line description of a constant: its type and its value or its keys."""
    kind = type(obj).__name__
    if isinstance(obj, dict):
        keys = ", ".join(f"``{k!r}``" for k in obj)
        return f"A ``dict`` with the keys {keys}." if obj else "An empty ``dict``."
    shape = getattr(obj, "shape", None)
    if shape is not None:
        return f"A ``{kind}`` of shape ``{tuple(shape)}``: ``{obj!r}``.".replace("\n", " ")
    text = repr(obj)
    if len(text) > 120:
        return f"A ``{kind}`` (value too long to show)."
    return f"A ``{kind}``: ``{text}``."


def documented_attributes(cls: type) -> list[str]:
    """The names a class docstring's numpy ``Attributes`` section describes.

    napoleon turns that section into attribute descriptions, so autodoc must not
    describe the same members again (named-tuple fields, documented properties).
    """
    lines = (inspect.getdoc(cls) or "").splitlines()
    names: list[str] = []
    inside = False
    for i, line in enumerate(lines):
        underline = i + 1 < len(lines) and set(lines[i + 1].strip()) == {"-"}
        if underline and line.strip():
            inside = line.strip() == "Attributes"
            continue
        if inside and line and not line[0].isspace() and set(line.strip()) != {"-"}:
            for part in line.split(" : ")[0].split(","):
                if part.strip().isidentifier():
                    names.append(part.strip())
    return names


def _directive(name: str, obj: object, comments: dict[str, list[str]]) -> str:
    kind = _kind(obj)
    if kind in ("class", "exception"):
        assert isinstance(obj, type)
        text = (
            f".. auto{kind}:: {name}\n   :members:\n   :show-inheritance:\n"
            "   :special-members: __call__\n"
        )
        exclude = documented_attributes(obj)
        if exclude:
            text += f"   :exclude-members: {', '.join(exclude)}\n"
        return text
    if kind == "function":
        return f".. autofunction:: {name}\n"
    body = [*comments.get(name, []), "", _describe(obj)]
    text = "\n".join(f"   {line}" if line else "" for line in body)
    return f".. py:data:: {name}\n\n{text}\n"


def render_page(
    page: _Page, comments: dict[str, list[str]], links: dict[str, str] | None = None
) -> str:
    """The reStructuredText of one module's page."""
    module = importlib.import_module(page.module)
    out = [_title(f"``{page.module}``"), f".. automodule:: {page.module}\n   :no-members:\n"]
    out.append(f".. currentmodule:: {page.module}\n")
    if links:
        out.append(_title("Re-exported names", "-"))
        out.append(".. list-table::\n   :header-rows: 1\n\n   * - name\n     - documented in\n")
        for name in sorted(links, key=str.lower):
            target = links[name]
            ref = f":py:obj:`{name} <{target}.{name}>`" if target != TOP else f"``{name}``"
            out.append(f"   * - {ref}\n     - :doc:`{target}`\n")
        out.append("")
    names = [n for n in page.names if not (links and links.get(n) != page.module)]
    summarized = [n for n in names if _kind(getattr(module, n)) != "data"]
    if summarized:  # constants have no docstring of their own to summarize
        out.append(".. autosummary::\n   :nosignatures:\n\n")
        out.extend(f"   {n}\n" for n in summarized)
        out.append("")
    for name in names:
        out.append(_directive(name, getattr(module, name), comments))
    return "\n".join(out)


def write_reference(folder: Path) -> list[str]:
    """Write ``folder/index.rst`` and one page per documented module; return the modules.

    Files are only rewritten when their text changes (Sphinx then re-reads only those).
    """
    folder.mkdir(parents=True, exist_ok=True)
    pages, links = assign(public_modules())
    comments = attribute_comments()
    pages.setdefault(TOP, _Page(TOP))
    order = sorted(pages, key=lambda m: (m != TOP, m))
    wanted = {f"{m}.rst" for m in order} | {"index.rst"}
    for stale in folder.glob("*.rst"):
        if stale.name not in wanted:
            stale.unlink()
    toc = "\n".join(f"   {m}" for m in order)
    index = (
        _title("API reference: every public name")
        + "\nGenerated from the docstrings on every build: every name in a public module's\n"
        "``__all__``, documented once, on the page of the shallowest module that exports it.\n"
        "Shapes use ``N`` = horizon, ``M`` = obstacles, ``K`` = modes; units are SI\n"
        "([m], [s], [rad], [m/s], [rad/s]). A one-line overview of every name is in\n"
        ":doc:`../api`.\n\n"
        f".. toctree::\n   :maxdepth: 1\n\n{toc}\n"
    )
    _write(folder / "index.rst", index)
    for m in order:
        _write(folder / f"{m}.rst", render_page(pages[m], comments, links if m == TOP else None))
    return order


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")
