"""The import graph of impctl: two floors, no circles, modules of a readable size.

The graph is built with :mod:`ast` from every ``import`` and ``from ... import`` in
``src/impctl`` (module level and inside functions, ``TYPE_CHECKING`` blocks included) and every
``importlib.import_module("impctl...")`` string. ``from pkg import name`` counts as an import of
``pkg.name`` when that is a module, else of ``pkg``.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: The runner floor: scenario runners, sweeps, maps' set-ups and the command line.
RUNNER_PREFIXES = ("impctl.runners", "impctl.commands")
RUNNER_MODULES = {"impctl.cli", "impctl.__main__"}

#: Modules allowed over SIZE_LIMIT lines; each states the reason in its docstring's first
#: paragraph ("Over 400 lines: ...").
SIZE_LIMIT = 400
BIG_MODULES = {
    "impctl.runners.iot": "one runner per Chapter 8 simulation, sharing the example plant",
    "impctl.runners.params": "parameter declarations, their validation and lookup: one schema",
    "impctl.commands.robot_init": (
        "robot init: foot geometry, joint choice and a checked sidecar written atomically"
    ),
    "impctl.gait.walking": (
        "the closed-loop walking controller of Sec. 7.6 with its phase machine is one unit"
    ),
    "impctl.policies": (
        "the Policy's per-call state machine (events, pulses, unwrapping) is one unit"
    ),
    "impctl.roa.maps": ("slices, volumes and their parallel execution share one batch runner"),
    "impctl.roa.supervisor": ("the supervisor's impulse search and its options are one unit"),
    "impctl.runners.scenario": ("the scenario file format is one schema and its validation"),
    "impctl.runners.sweeps": ("the sweep runners share their grid and cap handling"),
    "impctl.runners.swingup": ("the Chapter 2-3 scenario runners share their set-up helpers"),
    "impctl.swingup.rest_to_rest": (
        "the rest-to-rest stage: the seed's and the deficit stroke rule share one hold/brake "
        "state machine"
    ),
    "impctl.safe_fall.library": ("building, hashing and loading a library belong together"),
    "impctl.safe_fall.mujoco_model": (
        "the URDF-to-MuJoCo translation is one builder with its geometry helpers"
    ),
    "impctl.safe_fall.online": (
        "the online step and its records share the planner's precomputed state"
    ),
    "impctl.safe_fall.builders": (
        "the three library builders share the cache key, the spec and the worker pool"
    ),
    "impctl.safe_fall.validate": (
        "one contact-engine replay and the validation that drives it share the contact model"
    ),
    "impctl.safe_fall.within_limits": (
        "the within-limits problem and its hand-written SQP (measured faster than SciPy's "
        "SLSQP) share one cached shooting state"
    ),
    "impctl.simulate": (
        "the hybrid simulator's event loop (flows, guards, resets, both time directions) is "
        "one unit"
    ),
    "impctl.swb.controller": ("the push-recovery controller's phase machine is one unit"),
    "impctl.swingup.handover": (
        "the ROA-verified hand-over (levels, rollouts, switching) is one rule"
    ),
    "impctl.viz.animation": (
        "the meshcat scene, its animation tracks and the HTML export: one pipeline, one frame grid"
    ),
}

#: Library modules allowed to import the runner floor, with the reason.
UPWARD_EXCEPTIONS: dict[str, str] = {}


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
    return (
        mod in RUNNER_MODULES
        or mod.startswith(RUNNER_PREFIXES)
        or mod.endswith((".cli", "_cli"))  # a package's argparse wiring and its handlers
    )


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


@pytest.mark.parametrize("mod", sorted(m for m in MODULES if not _is_runner(m)))
def test_library_floor_imports_neither_runners_nor_viz(mod):
    bad = sorted(d for d in GRAPH[mod] if _is_runner(d) and mod not in UPWARD_EXCEPTIONS)
    if not mod.startswith("impctl.viz") and mod != "impctl":
        bad += sorted(d for d in GRAPH[mod] if d == "impctl.viz" or d.startswith("impctl.viz."))
    assert not bad, f"{mod} (library floor) imports {bad}"


def test_module_sizes():
    over = {}
    for mod, (path, _) in MODULES.items():
        n = len(path.read_text(encoding="utf-8").splitlines())
        if n > SIZE_LIMIT:
            over[mod] = n
    unlisted = sorted(m for m in over if m not in BIG_MODULES)
    assert not unlisted, f"over {SIZE_LIMIT} lines without a stated reason: {unlisted}"
    for mod in over:
        doc = ast.get_docstring(ast.parse(MODULES[mod][0].read_text(encoding="utf-8"))) or ""
        head = "\n\n".join(doc.split("\n\n")[:2])  # the summary line and the paragraph after it
        assert "Over 400 lines" in head, f"{mod}: reason not at the top of its docstring"


def test_every_impctl_error_lives_in_errors():
    trees = {m: ast.parse(p.read_text(encoding="utf-8")) for m, (p, _) in MODULES.items()}
    names = {n.name for n in trees["impctl.errors"].body if isinstance(n, ast.ClassDef)}
    assert "ImpctlError" in names
    found = []
    for mod, tree in trees.items():
        if mod == "impctl.errors":
            continue
        for node in tree.body:
            if isinstance(node, ast.ClassDef) and any(
                (getattr(b, "id", None) or getattr(b, "attr", None)) in names for b in node.bases
            ):
                found.append(f"{mod}.{node.name}")
    assert not found, f"ImpctlError classes outside impctl.errors: {found}"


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
#: Modules whose ``robot`` parameters are not annotated yet, with the reason. Annotating them
#: (``robot: Robot`` under ``TYPE_CHECKING``) makes mypy check their bodies against Robot.
#: Modules allowed to leave a ``robot`` parameter unannotated, with the reason (none now).
UNTYPED_ROBOT_MODULES: dict[str, str] = {}


def _untyped_robot_params(source: str) -> list[str]:
    out = []
    for n in ast.walk(ast.parse(source)):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = n.args
            out += [
                f"{n.name}:{n.lineno}"
                for arg in a.posonlyargs + a.args + a.kwonlyargs
                if arg.arg == "robot" and arg.annotation is None
            ]
    return out


def test_robot_parameters_are_annotated():
    assert _untyped_robot_params("def f(robot, q): pass\ndef g(robot: Robot): pass") == ["f:1"]
    found = {
        mod: hits
        for mod, (path, _) in MODULES.items()
        if mod not in UNTYPED_ROBOT_MODULES
        and (hits := _untyped_robot_params(path.read_text(encoding="utf-8")))
    }
    assert not found, f"unannotated robot parameters: {found}"
    done = [
        m
        for m in UNTYPED_ROBOT_MODULES
        if not _untyped_robot_params(MODULES[m][0].read_text(encoding="utf-8"))
    ]
    assert not done, f"annotated now, drop from UNTYPED_ROBOT_MODULES: {done}"
