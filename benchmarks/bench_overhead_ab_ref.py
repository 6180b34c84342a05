"""A/B of the plan / PIQP ratio: this tree against some of its modules as they are at a git ref.

Loads, beside the imported ``sqpnav``, the given modules' source at ``--ref`` (``git show
REF:PATH``) as separate modules, points each of their imports of a function of another
given module to that module's old version, and alternates, in one process, the loop of
``bench_overhead_cpu.py`` (RTI, N = 25, M = 10, PIQP, 200 steps) with this tree's code and
with the old: for the old arm, the members of every class of a given module whose code
differs are the old module's (the others stay this tree's: swapping unchanged members
too, with their old kernels, slowed the old arm by 0.18 of the ratio in a test). Prints
first whether both arms plan the same (the controls of every step, bit for bit), then one
line per arm and round: thread-CPU medians of ``plan``, PIQP's own ``update`` +
``solve``, their ratio over the loop and travelling, and the load::

    python benchmarks/bench_overhead_ab_ref.py --ref main --steps 200 --rounds 5

A change outside the given modules is in both arms; a module whose classes are imported
under other names elsewhere, or whose old version needs names the tree no longer has,
cannot be compared this way (the script then fails at loading, not silently).
"""

from __future__ import annotations

import argparse
import importlib
import inspect
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_overhead_cpu as loop

from sqpnav.bench import plan as bench
from sqpnav.config import PlannerConfig
from sqpnav.models import Unicycle
from sqpnav.planner import Planner

#: the modules of the second round of issue 13's overhead work
DEFAULT_FILES = (
    "sqpnav/planner/planner.py",
    "sqpnav/planner/request.py",
    "sqpnav/planner/obstacles.py",
    "sqpnav/solvers/piqp_.py",
    "sqpnav/risk/constraints.py",
    "sqpnav/kernels/chance.py",
)


def _module_name(path: str) -> str:
    return path[:-3].replace("/", ".")


def load_old(ref: str, files: tuple[str, ...], where: Path) -> dict[str, types.ModuleType]:
    """The modules ``files`` at ``ref``, as ``_old_<name>`` modules, imports rewired.

    A function or kernel that an old module imported from another given module is
    replaced by that module's old version; classes stay this tree's (one class per
    name, whose members :func:`use` swaps).
    """
    where.mkdir(parents=True, exist_ok=True)
    old: dict[str, types.ModuleType] = {}
    for path in files:
        src = subprocess.run(
            ["git", "show", f"{ref}:{path}"], capture_output=True, text=True, check=True
        ).stdout
        name = "_old_" + _module_name(path).replace(".", "_")
        mod = types.ModuleType(name)
        mod.__file__ = str(where / (name + ".py"))
        Path(mod.__file__).write_text(src)  # numba caches by source file
        sys.modules[name] = mod
        exec(compile(src, mod.__file__, "exec"), mod.__dict__)
        old[_module_name(path)] = mod
    for mod in old.values():  # names imported from another given module: its old version
        for key, value in list(vars(mod).items()):
            if inspect.isclass(value) or inspect.ismodule(value):
                continue  # one class per name: this tree's, its methods swapped per arm
            for new_name, old_mod in old.items():
                new_mod = importlib.import_module(new_name)
                if getattr(new_mod, key, None) is value and hasattr(old_mod, key):
                    setattr(mod, key, getattr(old_mod, key))
    return old


def _code(member: object) -> object:
    """What identifies a member's code: its bytecode, constants and names (``None``: none)."""
    if isinstance(member, property):
        member = member.fget
    elif isinstance(member, staticmethod | classmethod):
        member = member.__func__
    code = getattr(member, "__code__", None)
    if code is None:
        return None
    consts = tuple(c for c in code.co_consts if not inspect.iscode(c))
    return (code.co_code, consts, code.co_names)


def class_swaps(old: dict[str, types.ModuleType]) -> list[tuple[type, dict, dict]]:
    """Per class of a given module: (class, this tree's members, the old members)."""
    out = []
    for new_name, old_mod in old.items():
        new_mod = importlib.import_module(new_name)
        for key, cls in vars(new_mod).items():
            old_cls = getattr(old_mod, key, None)
            if not (
                inspect.isclass(cls) and cls.__module__ == new_name and inspect.isclass(old_cls)
            ):
                continue
            members = {
                k: v
                for k, v in vars(old_cls).items()
                if (inspect.isfunction(v) or isinstance(v, property | staticmethod | classmethod))
                and (not k.startswith("__") or k == "__init__")
            }
            mine = {k: vars(cls)[k] for k in members if k in vars(cls)}
            # only the members whose code changed: the others stay this tree's
            members = {k: v for k, v in members.items() if _code(v) != _code(mine.get(k))}
            out.append((cls, mine, members))
    return out


def use(swaps: list[tuple[type, dict, dict]], arm: str, old: dict[str, types.ModuleType]) -> None:
    """Put the old (``arm == 'ref'``) or this tree's members in place."""
    for cls, mine, members in swaps:
        for k, v in members.items():
            if arm == "ref":
                setattr(cls, k, v)
            elif k in mine:
                setattr(cls, k, mine[k])
            elif k in vars(cls):
                delattr(cls, k)
    # the loop times PIQP through the session module's ``piqp``: the old one's for the old arm
    session = "sqpnav.solvers.piqp_"
    loop.piqp_session = old[session] if arm == "ref" and session in old else loop.piqp_session_tree


def controls(steps: int) -> np.ndarray:
    """The controls (steps, N, 2) of the loop, planned by ``Planner`` as it is now."""
    cfg = PlannerConfig().replace(
        horizon=25, dt=0.1, max_iterations=1, max_obstacles=10, time_budget_ms=None
    )
    planner, people = Planner(cfg), bench.crossing_crowd(10, seed=0)
    x, model, out = np.zeros(3), Unicycle(), []
    for _ in range(steps):
        res = planner.plan(x, (7.0, 0.0), bench._prediction(people, 25))
        out.append(res.controls.copy())
        x = model.step(x, res.control, 0.1)
        people[:, :2] += 0.1 * people[:, 2:]
    return np.array(out)


def main(argv: list[str] | None = None) -> None:
    """Command line (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ref", default="main", help="the git ref of the old modules")
    ap.add_argument("--files", default=",".join(DEFAULT_FILES), help="comma-separated paths")
    ap.add_argument("--steps", type=int, default=200, help="closed-loop steps per run, 1..10000")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of both arms, 1..20")
    a = ap.parse_args(argv)
    if not 1 <= a.steps <= 10_000 or not 1 <= a.rounds <= 20:
        ap.error("--steps must be in 1..10000 and --rounds in 1..20")
    files = tuple(f for f in a.files.split(",") if f)
    loop.piqp_session_tree = loop.piqp_session
    old = load_old(a.ref, files, Path("/tmp") / f"sqpnav_ab_{os.getpid()}")
    swaps = class_swaps(old)
    try:
        use(swaps, "ref", old)
        before = controls(a.steps)
        use(swaps, "tree", old)
        after = controls(a.steps)
        diff = float(np.abs(before - after).max())
        print(f"plans bit-identical: {np.array_equal(before, after)} (max difference {diff:.3g})")
        keys = ("plan_cpu_ms", "piqp_cpu_ms", "ratio_to_piqp", "travel_ratio_to_piqp")
        for arm in ("ref", "tree"):  # warm-up of both
            use(swaps, arm, old)
            loop.run(10, 1, False)
        for r in range(a.rounds):
            for arm in ("ref", "tree") if r % 2 == 0 else ("tree", "ref"):
                use(swaps, arm, old)
                out = loop.run(a.steps, 1, False)
                print(f"{arm:4s} round {r + 1} load {os.getloadavg()[0]:.2f} "
                      + " ".join(f"{k} {out[k]:.3f}" for k in keys), flush=True)  # fmt: skip
    finally:
        use(swaps, "tree", old)


if __name__ == "__main__":
    main()
