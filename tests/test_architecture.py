"""The architecture of impctl, checked: two floors (transitively), no circles, safe-fall rooms
one way, modules of a readable size, exceptions in one module, typed robots, one angle wrap and
one default per runner parameter. Every check is proven by a planted violation next to it.

The graph is built with :mod:`ast` from every ``import`` and ``from ... import`` in
``src/impctl`` (module level and inside functions, ``TYPE_CHECKING`` blocks included) and every
``importlib.import_module("impctl...")`` string. ``from pkg import name`` counts as an import of
``pkg.name`` when that is a module, else of ``pkg``.
"""

from __future__ import annotations

import ast
import builtins
import re
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"

#: The runner floor: scenario runners, sweeps, maps' set-ups and the command line.
RUNNER_PREFIXES = ("impctl.runners", "impctl.commands")
RUNNER_MODULES = {"impctl.cli", "impctl.__main__"}

#: The hard budget: no module is longer than this, except the known debts below.
HARD_LIMIT = 600
#: Modules still over HARD_LIMIT, with their length when the budget was set: each may only
#: shrink (a longer module fails, one at or under HARD_LIMIT must leave the list). They are
#: the remaining debts of their owners' work, not exceptions to the budget.
SIZE_DEBTS: dict[str, int] = {}
#: Modules allowed over SIZE_LIMIT (and within HARD_LIMIT) lines, each with the reason, read in
#: review; each also states it at the top of its docstring ("Over 400 lines: ..."). The list
#: may only shrink: a module listed here that is no longer over SIZE_LIMIT must leave it.
SIZE_LIMIT = 400
BIG_MODULES = {
    "impctl.runners.iot": "one runner per Chapter 8 simulation, sharing the example plant",
    "impctl.runners.params": "parameter declarations, their validation and lookup: one schema",
    "impctl.commands.robot_init": (
        "robot init: foot geometry, joint choice and a checked sidecar written atomically"
    ),
    "impctl.policies": (
        "the Policy's per-call state machine (events, pulses, unwrapping) is one unit"
    ),
    "impctl.roa.maps": ("slices, volumes and their parallel execution share one batch runner"),
    "impctl.roa.supervisor": ("the supervisor's impulse search and its options are one unit"),
    "impctl.runners.scenario": ("the scenario file format is one schema and its validation"),
    "impctl.runners.sweeps": ("the sweep runners share their grid and cap handling"),
    "impctl.swingup.rest_to_rest": (
        "the rest-to-rest stage: the seed's and the deficit stroke rule share one hold/brake "
        "state machine"
    ),
    "impctl.safe_fall.library.offline": ("building, hashing and loading a library belong together"),
    "impctl.safe_fall.floor.floor_library": (
        "the floor library's build, look-up with its promise, refinement and file are one format"
    ),
    "impctl.safe_fall.floor.mujoco_model": (
        "the URDF-to-MuJoCo translation is one builder with its geometry helpers"
    ),
    "impctl.safe_fall.point_foot.online": (
        "the planner's construction (sheets, trees, planes) and its answers share its state"
    ),
    "impctl.safe_fall.library.builders": (
        "the three library builders share the cache key, the spec and the worker pool"
    ),
    "impctl.simulate": (
        "the hybrid simulator's event loop (flows, guards, resets, both time directions) is "
        "one unit"
    ),
    "impctl.swb.controller": ("the push-recovery controller's phase machine is one unit"),
    "impctl.swingup.handover": (
        "the ROA-verified hand-over (levels, rollouts, switching) is one rule"
    ),
}

#: Library modules allowed to reach the runner floor (directly or through other modules), with
#: the reason; each fails as stale once its module no longer reaches the runner floor.
UPWARD_EXCEPTIONS: dict[str, str] = {}

#: The safe-fall rooms in their one-way order: a room imports only rooms before it.
SAFE_FALL_ROOMS = ("point_foot", "library", "limits", "run", "floor")
#: Rooms beside the order, with the only rooms each may import.
SAFE_FALL_SIDE_ROOMS = {"ocp": ("point_foot", "floor")}


def _modules() -> dict[str, tuple[Path, bool]]:
    out = {}
    for p in sorted((SRC / "impctl").rglob("*.py")):
        parts = list(p.relative_to(SRC).with_suffix("").parts)
        is_pkg = parts[-1] == "__init__"
        if is_pkg:
            parts = parts[:-1]
        out[".".join(parts)] = (p, is_pkg)
    return out


MODULES = _modules()
PACKAGES = {m for m, (_, is_pkg) in MODULES.items() if is_pkg}


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _imports(mod: str) -> set[str]:
    path, is_pkg = MODULES[mod]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    pkg = mod if is_pkg else mod.rpartition(".")[0]
    deps: set[str | None] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            deps |= {_resolve(a.name) for a in node.names if a.name.startswith("impctl")}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = pkg.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            if not base.startswith("impctl"):
                continue
            for a in node.names:
                full = f"{base}.{a.name}"
                deps.add(full if full in MODULES else _resolve(base))
        elif (
            isinstance(node, ast.Call)
            and getattr(node.func, "attr", getattr(node.func, "id", None)) == "import_module"
            and node.args
            and isinstance(node.args[0], ast.Constant)
            and str(node.args[0].value).startswith("impctl")
        ):
            deps.add(_resolve(str(node.args[0].value)))
    deps.discard(None)
    deps.discard(mod)
    return {d for d in deps if d is not None}


GRAPH = {m: _imports(m) for m in MODULES}


def _is_runner(mod: str) -> bool:
    return mod in RUNNER_MODULES or mod.startswith(RUNNER_PREFIXES)


def _sccs(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def _parents(mod: str) -> set[str]:
    parts = mod.split(".")
    return {".".join(parts[:i]) for i in range(1, len(parts))}


def test_the_graph_sees_function_level_imports():
    # a guard that the graph is not trivially empty (simulate builds Trajectories)
    assert "impctl.trajectory" in GRAPH["impctl.simulate"]
    assert sum(len(d) for d in GRAPH.values()) > 100
    assert any(_is_runner(m) for m in GRAPH)


def test_no_import_cycles():
    # a package's __init__ importing its own submodules is not a circle between concepts
    graph = {m: {d for d in deps if d not in _parents(m)} for m, deps in GRAPH.items()}
    cycles = [c for c in _sccs(graph) if len(c) > 1]
    assert not cycles, f"import cycles: {cycles}"


def test_sccs_finds_a_planted_cycle():
    assert [c for c in _sccs({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) if len(c) > 1] == [
        ["a", "b", "c"]
    ]


def _paths_from(graph: dict[str, set[str]], start: str) -> dict[str, list[str]]:
    """The first-found import path from ``start`` to every module it reaches (breadth first)."""
    paths = {start: [start]}
    todo = [start]
    while todo:
        nxt = []
        for m in todo:
            for d in sorted(graph.get(m, ())):
                if d not in paths:
                    paths[d] = [*paths[m], d]
                    nxt.append(d)
        todo = nxt
    del paths[start]
    return paths


def _is_viz(mod: str) -> bool:
    return mod == "impctl.viz" or mod.startswith("impctl.viz.")


def _floor_violations(
    graph: dict[str, set[str]], exceptions: dict[str, str] | None = None
) -> dict[str, str]:
    """Library modules that reach the runner floor, or viz, through any chain of imports."""
    exceptions = UPWARD_EXCEPTIONS if exceptions is None else exceptions
    out = {}
    for mod in sorted(graph):
        if _is_runner(mod) or _is_viz(mod):
            continue
        paths = _paths_from(graph, mod)
        up = [p for d, p in sorted(paths.items()) if _is_runner(d)]
        # viz reached through the runner floor is reported as the runner floor
        below = {m: deps for m, deps in graph.items() if not _is_runner(m)}
        viz = [p for d, p in sorted(_paths_from(below, mod).items()) if _is_viz(d)]
        if mod == "impctl":  # the package's lazy table names viz's public functions
            viz = []
        if up and mod not in exceptions:
            out[mod] = " -> ".join(min(up, key=len))
        elif viz:
            out[mod] = " -> ".join(min(viz, key=len))
    return out


def test_the_floor_check_follows_imports_through_other_modules():
    planted = {
        "impctl.a": {"impctl.b"},
        "impctl.b": {"impctl.c"},
        "impctl.c": {"impctl.runners.x"},
        "impctl.d": {"impctl.e"},
        "impctl.e": {"impctl.viz.figures"},
        "impctl.ok": {"impctl.c2"},
        "impctl.c2": set(),
        "impctl.runners.x": {"impctl.viz.figures"},
        "impctl.viz.figures": {"impctl.c2"},
    }
    assert _floor_violations(planted, {}) == {
        "impctl.a": "impctl.a -> impctl.b -> impctl.c -> impctl.runners.x",
        "impctl.b": "impctl.b -> impctl.c -> impctl.runners.x",
        "impctl.c": "impctl.c -> impctl.runners.x",
        "impctl.d": "impctl.d -> impctl.e -> impctl.viz.figures",
        "impctl.e": "impctl.e -> impctl.viz.figures",
    }
    # an exception excuses its own module only, not the ones that import it
    assert set(_floor_violations(planted, {"impctl.c": "why"})) == {
        "impctl.a",
        "impctl.b",
        "impctl.d",
        "impctl.e",
    }


def test_library_floor_reaches_neither_runners_nor_viz():
    bad = _floor_violations(GRAPH)
    assert not bad, "library floor reaching the runner floor or viz: " + "; ".join(bad.values())
    stale = [m for m in UPWARD_EXCEPTIONS if not any(_is_runner(d) for d in _paths_from(GRAPH, m))]
    assert not stale, f"no longer reach the runner floor, drop from UPWARD_EXCEPTIONS: {stale}"


def _room(mod: str) -> str | None:
    parts = mod.split(".")
    return parts[2] if len(parts) > 2 and parts[:2] == ["impctl", "safe_fall"] else None


def _room_violations(graph: dict[str, set[str]]) -> list[str]:
    """Imports between safe-fall rooms that run against their order (back up)."""
    out = []
    for mod, deps in sorted(graph.items()):
        here = _room(mod)
        if here is None:
            continue
        for d in sorted(deps):
            there = _room(d)
            if there is None or there == here:
                continue
            if here in SAFE_FALL_SIDE_ROOMS:
                ok = there in SAFE_FALL_SIDE_ROOMS[here]
            elif there in SAFE_FALL_SIDE_ROOMS or there not in SAFE_FALL_ROOMS:
                ok = False
            else:
                ok = SAFE_FALL_ROOMS.index(there) < SAFE_FALL_ROOMS.index(here)
            if not ok:
                out.append(f"{mod} -> {d}")
    return out


def test_the_room_check_fails_on_planted_arrows():
    planted = {
        "impctl.safe_fall.limits.a": {"impctl.safe_fall.point_foot.b", "impctl.safe_fall.run"},
        "impctl.safe_fall.point_foot.b": {"impctl.safe_fall.point_foot.c", "impctl.impulse"},
        "impctl.safe_fall.ocp.d": {"impctl.safe_fall.library.e"},
        "impctl.safe_fall.library.e": {"impctl.safe_fall.ocp.d"},
    }
    assert _room_violations(planted) == [
        "impctl.safe_fall.library.e -> impctl.safe_fall.ocp.d",
        "impctl.safe_fall.limits.a -> impctl.safe_fall.run",
        "impctl.safe_fall.ocp.d -> impctl.safe_fall.library.e",
    ]


#: Modules a folder of safe_fall/ may hold besides its ``__init__``.
FOLDER_LIMIT = 12


def _crowded_folders(modules: list[str], limit: int = FOLDER_LIMIT) -> dict[str, int]:
    """Packages holding more than ``limit`` modules (their own ``__init__`` aside)."""
    count: dict[str, int] = {}
    for m in modules:
        pkg = m.rpartition(".")[0]
        if m not in PACKAGES:
            count[pkg] = count.get(pkg, 0) + 1
    return {p: n for p, n in sorted(count.items()) if n > limit}


def test_the_folder_check_fails_on_a_planted_crowd():
    planted = [f"impctl.safe_fall.room.m{i}" for i in range(13)] + ["impctl.safe_fall.run"]
    assert _crowded_folders(planted) == {"impctl.safe_fall.room": 13}
    assert _crowded_folders(planted[1:]) == {}


def test_safe_fall_folders_stay_small():
    mods = [m for m in MODULES if m.startswith("impctl.safe_fall.")]
    assert not _crowded_folders(mods), f"safe_fall folders over {FOLDER_LIMIT} modules"


def test_safe_fall_rooms_import_one_way():
    rooms = {r for m in MODULES if (r := _room(m)) is not None}
    assert rooms == set(SAFE_FALL_ROOMS) | set(SAFE_FALL_SIDE_ROOMS)
    bad = _room_violations(GRAPH)
    assert not bad, f"arrows running back up between safe-fall rooms: {bad}"


def _line_counts() -> dict[str, int]:
    return {m: len(p.read_text(encoding="utf-8").splitlines()) for m, (p, _) in MODULES.items()}


def _size_violations(
    sizes: dict[str, int],
    debts: dict[str, int] | None = None,
    big: dict[str, str] | None = None,
) -> list[str]:
    """What breaks the line budget: a module over HARD_LIMIT (a debt longer than it was),
    one over SIZE_LIMIT without a reason, and stale entries of either list."""
    debts = SIZE_DEBTS if debts is None else debts
    big = BIG_MODULES if big is None else big
    out = []
    for mod, n in sorted(sizes.items()):
        if n > HARD_LIMIT and mod not in debts:
            out.append(f"{mod}: {n} lines, over the hard budget of {HARD_LIMIT}")
        elif n > HARD_LIMIT and n > debts[mod]:
            out.append(f"{mod}: {n} lines, a known debt that may only shrink (was {debts[mod]})")
        elif SIZE_LIMIT < n <= HARD_LIMIT and mod not in big:
            out.append(f"{mod}: {n} lines, over {SIZE_LIMIT} without a reason in BIG_MODULES")
    out += [
        f"{m}: {sizes.get(m, 0)} lines now, drop it from SIZE_DEBTS (lower the bar)"
        for m in debts
        if sizes.get(m, 0) <= HARD_LIMIT
    ]
    out += [
        f"{m}: no longer over {SIZE_LIMIT}, drop it from BIG_MODULES"
        for m in big
        if sizes.get(m, 0) <= SIZE_LIMIT
    ]
    return out


def test_the_size_check_fails_on_planted_modules():
    debts, big = {"impctl.old": 900}, {"impctl.mid": "a reason"}
    ok = {"impctl.old": 900, "impctl.mid": 450, "impctl.small": 120}
    assert _size_violations(ok, debts, big) == []
    assert _size_violations({**ok, "impctl.new": 601}, debts, big) == [
        "impctl.new: 601 lines, over the hard budget of 600"
    ]
    assert _size_violations({**ok, "impctl.old": 901}, debts, big) == [
        "impctl.old: 901 lines, a known debt that may only shrink (was 900)"
    ]
    assert _size_violations({**ok, "impctl.small": 401}, debts, big) == [
        "impctl.small: 401 lines, over 400 without a reason in BIG_MODULES"
    ]
    assert _size_violations({**ok, "impctl.old": 580, "impctl.mid": 300}, debts, big) == [
        "impctl.old: 580 lines, over 400 without a reason in BIG_MODULES",
        "impctl.old: 580 lines now, drop it from SIZE_DEBTS (lower the bar)",
        "impctl.mid: no longer over 400, drop it from BIG_MODULES",
    ]


#: The length of BIG_MODULES when the budget was set: the list may only shrink (lower this
#: number with it; raising it is a decision for review, not a way around the check).
BIG_MODULES_MAX = 17


def test_module_sizes():
    sizes = _line_counts()
    bad = _size_violations(sizes)
    assert not bad, "line budget: " + "; ".join(bad)
    assert len(BIG_MODULES) <= BIG_MODULES_MAX, "the list of modules over 400 lines grew"
    for mod, n in sizes.items():
        if n <= SIZE_LIMIT:
            continue
        doc = ast.get_docstring(ast.parse(MODULES[mod][0].read_text(encoding="utf-8"))) or ""
        head = "\n\n".join(doc.split("\n\n")[:2])  # the summary line and the paragraph after it
        assert "Over 400 lines" in head, f"{mod}: reason not at the top of its docstring"


_BUILTIN_EXCEPTIONS = {
    n for n, v in vars(builtins).items() if isinstance(v, type) and issubclass(v, BaseException)
}


def _exception_classes(tree: ast.Module, error_names: set[str]) -> list[str]:
    """Classes of a module that derive from a built-in exception or an impctl error."""
    return [
        node.name
        for node in ast.walk(tree)
        if isinstance(node, ast.ClassDef)
        and any(
            (getattr(b, "id", None) or getattr(b, "attr", None))
            in error_names | _BUILTIN_EXCEPTIONS
            for b in node.bases
        )
    ]


def test_the_exception_check_fails_on_planted_classes():
    planted = ast.parse(
        "class Refused(Exception):\n    pass\n"
        "class BadOption(errors.StateError):\n    pass\n"
        "def f():\n    class Local(ValueError):\n        pass\n"
        "class Plain:\n    pass\n"
    )
    assert _exception_classes(planted, {"StateError"}) == ["Refused", "BadOption", "Local"]


def test_every_exception_lives_in_errors():
    trees = {m: ast.parse(p.read_text(encoding="utf-8")) for m, (p, _) in MODULES.items()}
    names = {n.name for n in trees["impctl.errors"].body if isinstance(n, ast.ClassDef)}
    assert "ImpctlError" in names
    found = [
        f"{mod}.{name}"
        for mod, tree in trees.items()
        if mod != "impctl.errors"
        for name in _exception_classes(tree, names)
    ]
    assert not found, f"exception classes outside impctl.errors: {found}"


def test_lazy_public_names_survive_their_same_named_submodules():
    """``impctl.simulate`` stays the function and ``impctl.iot.normal_form`` the function once
    their submodules are imported (as with eager imports in ``__init__``)."""
    import subprocess
    import sys

    code = (
        "import impctl.simulate, impctl.iot.normal_form, impctl.iot.switched_input\n"
        "import impctl, impctl.iot\n"
        "print(callable(impctl.simulate), callable(impctl.iot.normal_form), "
        "callable(impctl.iot.switched_input))\n"
        "from impctl.iot import normal_form\n"
        "print(type(normal_form).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["True", "True", "True", "function"]


def test_lazy_packages_pickle_by_reference():
    """A lazy package pickles as a plain module does, by name: Dask pickles the result of
    ``client.run(lambda: __import__("impctl.safe_fall"))`` (the top-level package) and the
    globals of functions it ships by value."""
    import pickle

    import cloudpickle

    import impctl
    import impctl.gait
    import impctl.iot

    for package in (impctl, impctl.gait, impctl.iot):
        assert pickle.loads(pickle.dumps(package)) is package
        assert pickle.loads(cloudpickle.dumps(package)) is package


# ------------------------------------------------------------------ declared fields
def _foreign_attr_ignores(source: str) -> list[tuple[int, str]]:
    """Assignments to an attribute of an object other than ``self``/``cls`` that silence mypy's
    ``attr-defined`` (an attribute attached after the fact instead of declared)."""
    lines = source.splitlines()
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Assign):
            targets = node.targets
        elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
            targets = [node.target]
        else:
            continue
        for t in targets:
            for el in t.elts if isinstance(t, ast.Tuple) else [t]:
                if not isinstance(el, ast.Attribute):
                    continue
                if isinstance(el.value, ast.Name) and el.value.id in ("self", "cls"):
                    continue
                line = "\n".join(lines[node.lineno - 1 : (node.end_lineno or node.lineno)])
                if "type: ignore[attr-defined]" in line:
                    out.append((node.lineno, ast.unparse(el)))
    return out


def _error_attributes_attached(source: str, error_names: set[str]) -> list[tuple[int, str]]:
    """Attributes set on an impctl error after it was built (``exc = XError(...); exc.a = ...``
    or ``except XError as exc: exc.a = ...``)."""
    out = []
    for fn in ast.walk(ast.parse(source)):
        if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Module)):
            continue
        bound: set[str] = set()
        for node in ast.walk(fn):
            if (
                isinstance(node, ast.Assign)
                and isinstance(node.value, ast.Call)
                and getattr(node.value.func, "id", getattr(node.value.func, "attr", None))
                in error_names
            ):
                bound |= {t.id for t in node.targets if isinstance(t, ast.Name)}
            elif isinstance(node, ast.ExceptHandler) and node.name:
                bound.add(node.name)
        for node in ast.walk(fn):
            if isinstance(node, (ast.Assign, ast.AugAssign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for t in targets:
                    if (
                        isinstance(t, ast.Attribute)
                        and isinstance(t.value, ast.Name)
                        and t.value.id in bound
                    ):
                        out.append((node.lineno, ast.unparse(t)))
    return sorted(set(out))


def _error_names() -> set[str]:
    tree = ast.parse(MODULES["impctl.errors"][0].read_text(encoding="utf-8"))
    return {n.name for n in tree.body if isinstance(n, ast.ClassDef)}


def test_attribute_checks_find_planted_cases():
    planted = (
        "def f(ctrl):\n"
        "    ctrl.records = []  # type: ignore[attr-defined]\n"
        "    self.ok = 1  # type: ignore[attr-defined]\n"
        "    exc = UnreachableTargetError('m')\n"
        "    exc.closest_change = 1.0\n"
        "    try:\n"
        "        pass\n"
        "    except ValueError as err:\n"
        "        err.extra = 2\n"
    )
    assert _foreign_attr_ignores(planted) == [(2, "ctrl.records")]
    assert _error_attributes_attached(planted, {"UnreachableTargetError"}) == [
        (5, "exc.closest_change"),
        (9, "err.extra"),
    ]


def test_no_attribute_is_attached_to_a_foreign_object():
    found = {
        mod: hits
        for mod, (path, _) in MODULES.items()
        if (hits := _foreign_attr_ignores(path.read_text(encoding="utf-8")))
    }
    assert not found, f"attributes attached after the fact (declare them): {found}"


def test_errors_carry_their_data_as_declared_fields():
    names = _error_names()
    found = {
        mod: hits
        for mod, (path, _) in MODULES.items()
        if (hits := _error_attributes_attached(path.read_text(encoding="utf-8"), names))
    }
    assert not found, f"data attached to an error after it was raised or built: {found}"
    # every extra constructor parameter of an error class is a field, documented as one
    tree = ast.parse(MODULES["impctl.errors"][0].read_text(encoding="utf-8"))
    for cls in (n for n in tree.body if isinstance(n, ast.ClassDef)):
        init = next(
            (f for f in cls.body if isinstance(f, ast.FunctionDef) and f.name == "__init__"), None
        )
        if init is None:
            continue
        params = [a.arg for a in init.args.args[2:] + init.args.kwonlyargs]
        assigned = {
            t.attr
            for node in ast.walk(init)
            if isinstance(node, ast.Assign)
            for t in node.targets
            if isinstance(t, ast.Attribute) and getattr(t.value, "id", None) == "self"
        }
        doc = ast.get_docstring(cls) or ""
        assert set(params) <= assigned, f"{cls.name}: parameters {params} not all fields"
        for p in params:
            assert f"{p}:" in doc.split("Attributes:")[-1], f"{cls.name}.{p} undocumented"


# ------------------------------------------------------------------ typed robot parameters
#: Modules allowed a ``robot`` parameter or field that is unannotated or ``Any``, with the
#: reason; each fails as stale once the module is typed. Annotating them (``robot: Robot``
#: under ``TYPE_CHECKING``) makes mypy check their bodies against Robot.
UNTYPED_ROBOT_MODULES: dict[str, str] = {}


def _is_any(annotation: ast.expr | None) -> bool:
    if annotation is None:
        return True
    if isinstance(annotation, ast.Constant):  # a string annotation
        return str(annotation.value).strip() in ("Any", "typing.Any")
    return (isinstance(annotation, ast.Name) and annotation.id == "Any") or (
        isinstance(annotation, ast.Attribute) and annotation.attr == "Any"
    )


def _untyped_robot_params(source: str) -> list[str]:
    """``robot`` parameters and fields left unannotated or annotated ``Any``."""
    out = []
    for n in ast.walk(ast.parse(source)):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = n.args
            out += [
                f"{n.name}:{n.lineno}"
                for arg in a.posonlyargs + a.args + a.kwonlyargs
                if arg.arg == "robot" and _is_any(arg.annotation)
            ]
        elif isinstance(n, ast.ClassDef):
            out += [
                f"{n.name}.robot:{f.lineno}"
                for f in n.body
                if isinstance(f, ast.AnnAssign)
                and isinstance(f.target, ast.Name)
                and f.target.id == "robot"
                and _is_any(f.annotation)
            ]
    return out


def test_the_robot_annotation_check_fails_on_planted_cases():
    planted = (
        "def f(robot, q): pass\n"
        "def g(robot: Robot): pass\n"
        "def h(robot: Any = None): pass\n"
        "def k(*, robot: 'Any'): pass\n"
        "class C:\n    robot: typing.Any\n    other: Any\n"
        "class D:\n    robot: Robot\n"
    )
    assert _untyped_robot_params(planted) == ["f:1", "h:3", "k:4", "C.robot:6"]


def test_robot_parameters_are_annotated():
    found = {
        mod: hits
        for mod, (path, _) in MODULES.items()
        if mod not in UNTYPED_ROBOT_MODULES
        and (hits := _untyped_robot_params(path.read_text(encoding="utf-8")))
    }
    assert not found, f"robot parameters unannotated or Any (annotate them Robot): {found}"
    done = [
        m
        for m in UNTYPED_ROBOT_MODULES
        if not _untyped_robot_params(MODULES[m][0].read_text(encoding="utf-8"))
    ]
    assert not done, f"annotated now, drop from UNTYPED_ROBOT_MODULES: {done}"


# ------------------------------------------------------------------ one angle wrap
#: Hand-written angle wraps, ``(x + π) % (2π) − π`` or ``np.mod(x, 2π)``, allowed outside
#: :mod:`impctl.angles`, with the reason; each fails as stale once the module has none.
ANGLE_WRAP_EXCEPTIONS: dict[str, str] = {}
_WRAP = re.compile(
    r"%\s*\(?\s*2(\.0)?\s*\*\s*(np|math)\.pi|%\s*(math\.tau|_?TWO_PI)"
    r"|np\.(mod|remainder|fmod)\([^)]*(2(\.0)?\s*\*\s*(np|math)\.pi|math\.tau)"
    r"|(2(\.0)?\s*\*\s*(np|math)\.pi|math\.tau|_?TWO_PI)\s*\*\s*(np\.)?round\("
)


def _angle_wraps(source: str) -> list[int]:
    """Lines of ``source`` that wrap an angle by hand (comments and docstrings aside)."""
    lines = source.splitlines()
    strings = {
        i
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Constant) and isinstance(node.value, str)
        for i in range(node.lineno, (node.end_lineno or node.lineno) + 1)
    }
    return [
        i
        for i, line in enumerate(lines, 1)
        if i not in strings and _WRAP.search(line.split("#")[0])
    ]


def test_the_angle_wrap_check_fails_on_planted_wraps():
    planted = (
        "d = (x + np.pi) % (2 * np.pi) - np.pi\n"
        "e = np.mod(q, 2.0 * math.pi)\n"
        "f = (x + math.pi) % math.tau - math.pi\n"
        "g = wrap_angle(x)  # not (x + np.pi) % (2 * np.pi)\n"
        '"""(x + np.pi) % (2 * np.pi) in a docstring"""\n'
        "h = np.mod(t - t0, delta)\n"
        "q = q - 2 * np.pi * np.round((q - p) / (2 * np.pi))\n"
    )
    assert _angle_wraps(planted) == [1, 2, 3, 7]


def test_angles_are_wrapped_in_one_place():
    found = {
        mod: hits
        for mod, (path, _) in MODULES.items()
        if mod not in ANGLE_WRAP_EXCEPTIONS
        and mod != "impctl.angles"
        and (hits := _angle_wraps(path.read_text(encoding="utf-8")))
    }
    assert not found, f"angles wrapped by hand (use impctl.angles.wrap_angle): {found}"
    stale = [m for m in ANGLE_WRAP_EXCEPTIONS if not _angle_wraps(MODULES[m][0].read_text("utf-8"))]
    assert not stale, f"no hand-written wrap left, drop from ANGLE_WRAP_EXCEPTIONS: {stale}"


# ------------------------------------------------------------------ one default per parameter
#: Runner modules that still read parameters as ``params.get(key, literal)`` (a default stated
#: beside its declaration), with the reason; each fails as stale once it has none.
PARAM_DEFAULT_DEBTS: dict[str, str] = {}


def _literal_defaults(source: str) -> list[str]:
    """``X.get("key", default)`` calls with a default other than None (``key:line``)."""
    return [
        f"{node.args[0].value}:{node.lineno}"
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Call)
        and isinstance(node.func, ast.Attribute)
        and node.func.attr == "get"
        and len(node.args) == 2
        and isinstance(node.args[0], ast.Constant)
        and isinstance(node.args[0].value, str)
        and not (isinstance(node.args[1], ast.Constant) and node.args[1].value is None)
    ]


def test_the_default_check_fails_on_planted_reads():
    planted = (
        "t = float(params.get('t_end', 20.0))\n"
        "m = metrics.get('x')\n"
        "w = params.get('window', None)\n"
        "n = srch.get('delta_n', N)\n"
        "v = values.number('t_end')\n"
    )
    assert sorted(_literal_defaults(planted)) == ["delta_n:4", "t_end:1"]


def _declares_params(path: Path) -> bool:
    """Whether a module declares its runners' parameters (``SCENARIO_PARAMS = ...``)."""
    return any(
        isinstance(n, (ast.Assign, ast.AnnAssign))
        and any(
            getattr(t, "id", None) == "SCENARIO_PARAMS"
            for t in (n.targets if isinstance(n, ast.Assign) else [n.target])
        )
        for n in ast.parse(path.read_text(encoding="utf-8")).body
    )


def _reads_param_values(path: Path) -> bool:
    """Whether a module reads parameters through :class:`ParamValues` (imports it)."""
    return any(
        isinstance(n, ast.ImportFrom) and any(a.name == "ParamValues" for a in n.names)
        for n in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
    )


def test_runners_read_each_default_from_its_declaration():
    runners = [
        m for m in MODULES if m.startswith("impctl.runners.") and m != "impctl.runners.params"
    ]
    reading = [
        m
        for m in runners
        if _declares_params(MODULES[m][0])
        or _reads_param_values(MODULES[m][0])
        or m.endswith("roa_map")
    ]
    assert {
        "impctl.runners.roa",
        "impctl.runners.safe_fall",
        "impctl.runners.iot",
        "impctl.runners.swingup_build",
    } <= set(reading)
    found = {
        m: hits
        for m in reading
        if m not in PARAM_DEFAULT_DEBTS
        and (hits := _literal_defaults(MODULES[m][0].read_text(encoding="utf-8")))
    }
    assert not found, f"defaults stated beside their declarations (use ParamValues): {found}"
    stale = [
        m for m in PARAM_DEFAULT_DEBTS if not _literal_defaults(MODULES[m][0].read_text("utf-8"))
    ]
    assert not stale, f"no literal defaults left, drop from PARAM_DEFAULT_DEBTS: {stale}"
