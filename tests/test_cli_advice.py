"""What a message advises must be accepted by the command it is raised under.

Every one-line message impctl can print under a command -- an exception raised, a
``parser.error`` or ``ArgumentTypeError``, a warning, an ``impctl: ...`` line on stderr -- that
names a ``--flag`` must name a flag of that command's parser, or of the command it names itself
(``'impctl safe-fall plan ... --range LO HI'``). The test finds the messages in the source
(``src/impctl/commands/`` and ``src/impctl/safe_fall/``, plus the shared command-line helpers)
and the commands they can be raised under from a call graph of impctl's functions: a command's
roots are its handler (``func``) and its arguments' types; a name resolves through the module's
imports, ``self.m`` to the class's method, any other ``obj.m`` to every method ``m`` of a module
the command has loaded. That over-approximates (a branch taken only for one command's data is
reached for all of them), which errs on the side of checking a message under more commands;
the few such branches are listed, with the reason, in ``ONLY_UNDER``.
"""

from __future__ import annotations

import argparse
import ast
import functools
import re
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from impctl.cli import build_parser

SRC = Path(__file__).resolve().parents[1] / "src" / "impctl"

#: Where messages are collected (the command line and the safe fall, whose messages name flags).
MESSAGE_ROOTS = ("commands", "safe_fall", "_cli_types.py", "_io.py", "_parallel.py", "_optional.py")

#: A flag as a message names it (not ``--`` alone, not a negative number).
_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")

#: Attribute names of the built-in containers and arrays: ``d.update(...)`` is not impctl's.
_BUILTIN_METHODS = frozenset(
    n for t in (dict, list, set, str, bytes, tuple, float, int, object) for n in dir(t)
) | frozenset(
    (
        "shape",
        "size",
        "T",
        "ndim",
        "dtype",
        "reshape",
        "astype",
        "ravel",
        "sum",
        "max",
        "min",
        "mean",
        "tolist",
        "item",
        "flatten",
        "any",
        "all",
        "dot",
    )
)

#: Calls whose string arguments are messages: ``raise X(...)`` is handled separately.
_MESSAGE_CALLS = {"error", "warn", "ArgumentTypeError"}


@dataclass(frozen=True)
class Message:
    """One message in the source: where, its text (``{}`` for formatted parts), its function."""

    path: str
    line: int
    text: str
    function: str  # qualified "module:function" of the innermost enclosing def ("" at top level)


def _module_name(path: Path) -> str:
    rel = path.relative_to(SRC.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _text(node: ast.AST) -> str:
    """The string a message expression builds, formatted parts as ``{}``."""
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(_text(v) if isinstance(v, ast.Constant) else "{}" for v in node.values)
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _text(node.left) + _text(node.right)
    if isinstance(node, ast.IfExp):
        return _text(node.body) + " " + _text(node.orelse)
    if isinstance(node, ast.Call):  # e.g. ", ".join(...) + "..." or "...".format(...)
        parts = [_text(a) for a in node.args]
        if isinstance(node.func, ast.Attribute):
            parts.insert(0, _text(node.func.value))
        return " ".join(p for p in parts if p)
    return "{}" if isinstance(node, (ast.Name, ast.Attribute, ast.Subscript)) else ""


def _call_name(func: ast.AST) -> str:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return ""


def _is_message_print(call: ast.Call) -> bool:
    """``print("impctl: ...", file=sys.stderr)`` or ``sys.stderr.write("impctl: ...")``."""
    name = _call_name(call.func)
    if name not in ("print", "write") or not call.args:
        return False
    return _text(call.args[0]).startswith("impctl:")


def messages_in(source: str, module: str, path: str = "<string>") -> list[Message]:
    """Every message of one module's source that names a ``--flag``."""
    tree = ast.parse(source)
    out: list[Message] = []

    def visit(node: ast.AST, func: str, cls: str | None = None) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                visit(child, f"{module}:{cls + '.' if cls else ''}{child.name}")
                continue
            if isinstance(child, ast.ClassDef):
                visit(child, func, child.name)
                continue
            text = None
            if isinstance(child, ast.Raise) and isinstance(child.exc, ast.Call):
                text = " ".join(_text(a) for a in child.exc.args)
            elif isinstance(child, ast.Call) and (
                _call_name(child.func) in _MESSAGE_CALLS or _is_message_print(child)
            ):
                text = " ".join(_text(a) for a in child.args)
            if text and _FLAG.search(text):
                out.append(Message(path, child.lineno, text, func))
            visit(child, func, cls)

    visit(tree, "")
    return out


def _sources() -> Iterator[tuple[str, Path]]:
    for p in sorted(SRC.rglob("*.py")):
        yield _module_name(p), p


class CallGraph:
    """Reachability between impctl's functions (``module:name``), names resolved by imports.

    A name resolves to the function or class of that name in the same module, or to what an
    import binds it to (``from impctl.x import f``, ``import impctl.x as m`` then ``m.f``; a
    package's public name to the definition of that name in its sub-modules). An attribute of
    anything else (``obj.solve``) resolves to every *method* of that name. Naming a class
    reaches its constructors; a nested function is reached by its enclosing one.
    """

    def __init__(self, sources: dict[str, str]) -> None:
        self.modules = set(sources)
        self.funcs: dict[str, set[str]] = defaultdict(set)  # "mod:name" -> qualified defs
        self.methods: dict[str, set[str]] = defaultdict(set)  # bare method name -> defs
        self.refs: dict[str, set[str]] = {}  # qualified def -> references ("mod:name"/".attr")
        self.imported: dict[str, set[str]] = {}  # module -> modules its top level imports
        self.func_imports: dict[str, set[str]] = {}  # def -> modules its body imports
        for module, src in sources.items():
            self._index(ast.parse(src), module)
        self.by_name: dict[str, list[str]] = defaultdict(list)  # bare name -> "mod:name" keys
        for k in self.funcs:
            self.by_name[k.partition(":")[2]].append(k)
        self._closures: dict[str, set[str]] = {}

    def import_closure(self, module: str) -> set[str]:
        """The impctl modules loaded once ``module`` is imported (its top-level imports)."""
        if module in self._closures:
            return self._closures[module]
        seen: set[str] = set()
        todo = [module]
        while todo:
            m = todo.pop()
            if m in seen or m not in self.modules:
                continue
            seen.add(m)
            parts = m.split(".")
            todo += [".".join(parts[:k]) for k in range(1, len(parts))]  # parent packages
            todo += self.imported.get(m, ())
        self._closures[module] = seen
        return seen

    def _imports(self, nodes: list[ast.AST]) -> dict[str, str]:
        """Names bound by the imports among ``nodes``: alias -> module or ``module:name``."""
        table: dict[str, str] = {}
        for node in nodes:
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                for a in node.names:
                    sub = f"{node.module}.{a.name}"
                    table[a.asname or a.name] = (
                        sub if sub in self.modules else f"{node.module}:{a.name}"
                    )
            elif isinstance(node, ast.Import):
                for a in node.names:
                    table[a.asname or a.name.split(".")[0]] = (
                        a.name if a.asname else a.name.split(".")[0]
                    )
        return table

    @staticmethod
    def _top_level(tree: ast.AST) -> list[ast.AST]:
        """The nodes run when the module is imported (not function bodies, not TYPE_CHECKING)."""
        out: list[ast.AST] = []
        todo = list(ast.iter_child_nodes(tree))
        while todo:
            n = todo.pop()
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            if isinstance(n, ast.If) and "TYPE_CHECKING" in ast.dump(n.test):
                todo += n.orelse
                continue
            out.append(n)
            todo += list(ast.iter_child_nodes(n))
        return out

    def _index(self, tree: ast.AST, module: str) -> None:
        imports = self._imports(list(ast.walk(tree)))
        top = self._imports(self._top_level(tree))
        self.imported[module] = {t.partition(":")[0] for t in top.values()}

        def ref(node: ast.AST) -> str | None:
            if isinstance(node, ast.Name):
                return imports.get(node.id, f"{module}:{node.id}")
            if isinstance(node, ast.Attribute):
                base = node.value
                if isinstance(base, ast.Name) and imports.get(base.id, "") in self.modules:
                    target = imports[base.id]
                    sub = f"{target}.{node.attr}"
                    return sub if sub in self.modules else f"{target}:{node.attr}"
                root = base
                while isinstance(root, ast.Attribute):
                    root = root.value
                if (
                    isinstance(root, ast.Name)
                    and root.id in imports
                    and not (imports[root.id].startswith("impctl"))
                ):
                    return None  # np.linalg.solve, pin.computeAllTerms: not impctl's
                if isinstance(base, ast.Name) and base.id == "self" and cls_now[0]:
                    return f"{module}:{cls_now[0]}.{node.attr}?{node.attr}"
                return None if node.attr in _BUILTIN_METHODS else f".{node.attr}"
            return None

        cls_now: list[str | None] = [None]

        def visit(node: ast.AST, owner: str | None, cls: str | None) -> None:
            for child in ast.iter_child_nodes(node):
                if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    q = f"{module}:{cls + '.' if cls else ''}{child.name}"
                    self.refs.setdefault(q, set())
                    body = self._imports(list(ast.walk(child)))
                    self.func_imports[q] = {t.partition(":")[0] for t in body.values()}
                    if cls is None:
                        self.funcs[f"{module}:{child.name}"].add(q)
                    else:
                        self.methods[child.name].add(q)
                        if child.name in ("__init__", "__post_init__", "__new__"):
                            self.funcs[f"{module}:{cls}"].add(q)
                    if owner is not None:
                        self.refs[owner].add(f"{module}:{child.name}")
                        self.funcs[f"{module}:{child.name}"].add(q)
                    saved, cls_now[0] = cls_now[0], cls or cls_now[0]
                    visit(child, q, None)
                    cls_now[0] = saved
                    continue
                if isinstance(child, ast.ClassDef):
                    self.funcs.setdefault(f"{module}:{child.name}", set())
                    visit(child, owner, child.name)
                    continue
                if owner is not None:
                    r = ref(child)
                    if r is not None:
                        self.refs[owner].add(r)
                visit(child, owner, cls)

        visit(tree, None, None)

    def resolve(self, r: str, loaded: set[str] | None = None) -> set[str]:
        """The definitions a reference names (methods only of classes in ``loaded`` modules)."""

        def methods(name: str) -> set[str]:
            found = self.methods.get(name, set())
            return {q for q in found if loaded is None or q.partition(":")[0] in loaded}

        if r.startswith("."):
            return methods(r[1:])
        if "?" in r:  # self.name: this class's method, else (inherited) any method of the name
            own, _, name = r.partition("?")
            return {own} if own in self.refs else methods(name)
        if r in self.funcs:
            return self.funcs[r]
        mod, _, name = r.partition(":")
        if mod in self.modules:  # a package's public name, defined in one of its sub-modules
            return {
                q
                for k in self.by_name.get(name, ())
                if k.startswith(mod + ".")
                for q in self.funcs[k]
            }
        return set()

    def reachable(self, roots: set[str]) -> set[str]:
        """Every qualified definition reached from the references ``roots``.

        An object's method can only run if its class's module was imported: a method name
        resolves only to the methods of the modules the roots' modules import (transitively).
        """
        loaded: set[str] = set()
        for r in roots:
            loaded |= self.import_closure(r.partition(":")[0])
        while True:  # until no reached function imports another module
            seen: set[str] = set()
            todo = [q for r in roots for q in self.resolve(r, loaded)]
            while todo:
                q = todo.pop()
                if q in seen:
                    continue
                seen.add(q)
                for r in self.refs.get(q, ()):
                    todo.extend(self.resolve(r, loaded))
            more = set().union(
                *(self.import_closure(m) for q in seen for m in self.func_imports.get(q, ()))
            )
            if more <= loaded:
                break
            loaded |= more
        return seen


@dataclass
class Command:
    """One (sub)command: its words, its parser's flags, its roots in the call graph."""

    words: tuple[str, ...]
    flags: set[str]
    roots: set[str]


def commands(parser: argparse.ArgumentParser | None = None) -> list[Command]:
    """Every command with a handler, walking the parser tree."""
    out: list[Command] = []

    def walk(p: argparse.ArgumentParser, words: tuple[str, ...]) -> None:
        flags = {s for a in p._actions for s in a.option_strings if s.startswith("--")}
        roots = set()
        func = p.get_default("func")
        if func is not None:
            roots.add(f"{func.__module__}:{func.__qualname__}")
        for a in p._actions:
            if callable(a.type) and hasattr(a.type, "__qualname__"):
                qual = a.type.__qualname__.rpartition("<locals>.")[2]
                roots.add(f"{a.type.__module__}:{qual}")
        if func is not None:
            out.append(Command(words, flags, roots))
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for name, sp in a.choices.items():
                    walk(sp, (*words, name))

    walk(parser or build_parser(), ())
    return out


def _explicit(
    text: str, by_words: dict[tuple[str, ...], Command]
) -> list[tuple[str, Command | None]]:
    """The flags of a message, each with the command the message names before it (or None).

    ``'impctl safe-fall plan ... --range LO HI'``: ``--range`` belongs to ``safe-fall plan``.
    A named command holds until the quote or parenthesis around it closes, or a ``;``.
    """
    out: list[tuple[str, Command | None]] = []
    named: Command | None = None
    tokens = text.split()
    i = 0
    while i < len(tokens):
        tok = tokens[i].strip("'`\"(")
        if tok == "impctl":
            words: tuple[str, ...] = ()
            j = i + 1
            while j < len(tokens):
                w = tokens[j].strip("'`\"(),;")
                if (*words, w) in by_words or any(
                    k[: len(words) + 1] == (*words, w) for k in by_words
                ):
                    words = (*words, w)
                    j += 1
                else:
                    break
            named = by_words.get(words, named)
            i = j
            continue
        for flag in _FLAG.findall(tokens[i]):
            out.append((flag, named))
        if re.search(r"[)'`\";]$", tokens[i].rstrip(".,:")):
            named = None
        i += 1
    return out


#: Messages the call graph reaches under more commands than they can be raised under, because
#: the branch that raises them depends on data only one command passes: (function, flag) ->
#: (the commands it is raised under, why).
ONLY_UNDER: dict[tuple[str, str], tuple[tuple[str, ...], str]] = {
    ("impctl._parallel:parse_scheduler", "--scheduler"): (
        ("safe-fall plan", "roa-map", "robustness", "sweep peak-torque", "sweep tune"),
        "an address reaches it only from a --scheduler option; the other commands pass None",
    ),
    ("impctl.safe_fall.limits.friction_cone:FrictionCone.__init__", "--contact-until"): (
        ("safe-fall validate",),
        "the friction-cone branch runs only with a contact, which only validate's "
        "--contact-feasible passes",
    ),
    ("impctl.safe_fall.limits.reachable:search_range", "--contact-until"): (
        ("safe-fall validate",),
        "the friction-cone branch (prob.contact set) runs only under --contact-feasible",
    ),
    ("impctl.safe_fall.limits.reachable:search_range", "--friction"): (
        ("safe-fall validate",),
        "the friction-cone branch (prob.contact set) runs only under --contact-feasible",
    ),
}


def advice_errors(
    sources: dict[str, str],
    messages: list[Message],
    cmds: list[Command],
    graph: CallGraph | None = None,
) -> list[str]:
    """One line per flag a message names that the command it is raised under rejects."""
    graph = graph or CallGraph(sources)
    by_words = {c.words: c for c in cmds}
    under: dict[str, list[Command]] = defaultdict(list)
    for c in cmds:
        for q in graph.reachable(c.roots):
            under[q].append(c)
    errors = []
    for m in messages:
        for flag, named in _explicit(m.text, by_words):
            targets = [named] if named is not None else under.get(m.function, [])
            only = ONLY_UNDER.get((m.function, flag))
            if named is None and only is not None:
                targets = [c for c in targets if " ".join(c.words) in only[0]]
            for c in targets:
                if flag not in c.flags:
                    errors.append(
                        f"{m.path}:{m.line}: {flag} is advised under 'impctl "
                        f"{' '.join(c.words)}', which does not accept it: {m.text[:120]!r}"
                    )
    return errors


@functools.cache
def _all_messages() -> tuple[dict[str, str], list[Message]]:
    sources = {mod: p.read_text(encoding="utf-8") for mod, p in _sources()}
    msgs: list[Message] = []
    for mod, p in _sources():
        rel = p.relative_to(SRC).as_posix()
        if rel.startswith(MESSAGE_ROOTS):
            msgs += messages_in(sources[mod], mod, f"src/impctl/{rel}")
    return sources, msgs


@functools.cache
def _commands() -> list[Command]:
    return commands()


@functools.cache
def _graph() -> CallGraph:
    return CallGraph(_all_messages()[0])


def test_every_flag_a_message_advises_is_accepted_where_it_is_raised():
    sources, msgs = _all_messages()
    assert len(msgs) > 50  # the walk finds the messages (a broken walk would find none)
    errors = advice_errors(sources, msgs, _commands(), _graph())
    assert not errors, "\n".join(errors)


@pytest.mark.parametrize("key", sorted(ONLY_UNDER))
def test_each_restriction_names_a_message_and_its_commands(key):
    """A restriction whose message moved or whose command vanished is stale: remove it."""
    _, msgs = _all_messages()
    function, flag = key
    assert any(m.function == function and flag in m.text for m in msgs), key
    words = {" ".join(c.words) for c in _commands()}
    assert set(ONLY_UNDER[key][0]) <= words


def test_the_walk_reaches_library_messages_from_their_commands():
    sources, msgs = _all_messages()
    graph = _graph()
    by_words = {c.words: c for c in _commands()}
    reached = graph.reachable(by_words[("safe-fall", "validate")].roots)
    assert "impctl.safe_fall.limits.within_limits:plan_within_limits" in reached
    assert "impctl.safe_fall.floor.validate:validate_safe_fall" in reached
    funcs = {m.function for m in msgs}
    assert any(f.startswith("impctl.safe_fall.limits.reachable:") for f in funcs)


def test_a_planted_wrong_flag_fails():
    """A real refusal of the within-limits planner, rewritten to advise a flag nobody has."""
    sources, _ = _all_messages()
    mod = "impctl.safe_fall.limits.reachable"
    right = "raise --torque-factor or --impulse-duration"
    assert right in sources[mod]
    planted = sources[mod].replace(right, "raise --torque-budget or --impulse-duration")
    msgs = messages_in(planted, mod, "reachable.py")
    errors = advice_errors(dict(sources, **{mod: planted}), msgs, _commands())
    for cmd in ("safe-fall run", "safe-fall validate", "safe-fall ocp"):
        assert any("--torque-budget" in e and f"'impctl {cmd}'" in e for e in errors), errors
    assert not any("--impulse-duration" in e for e in errors), errors


def test_a_flag_dropped_from_a_command_fails():
    """The same message passes, and fails once 'validate' no longer accepts the flag."""
    sources, msgs = _all_messages()
    cmds = [
        Command(c.words, c.flags - {"--torque-factor"}, c.roots)
        if c.words == ("safe-fall", "validate")
        else c
        for c in _commands()
    ]
    errors = advice_errors(sources, msgs, cmds, _graph())
    assert errors and all("'impctl safe-fall validate'" in e for e in errors), errors
    assert any("--torque-factor" in e for e in errors)


def test_a_flag_of_a_named_command_is_checked_against_that_command():
    cmds = _commands()
    by_words = {c.words: c for c in cmds}
    text = "build a range library ('impctl safe-fall plan ... --range LO HI') or use --library"
    pairs = _explicit(text, by_words)
    assert pairs[0] == ("--range", by_words[("safe-fall", "plan")])
    assert pairs[1] == ("--library", None)
    planted = "give a change ('impctl safe-fall plan ... --no-such-flag')"
    src = f"def _run(args):\n    raise ValueError({planted!r})\n"
    sources, _ = _all_messages()
    sources = dict(sources, **{"impctl.planted2": src})
    errors = advice_errors(sources, messages_in(src, "impctl.planted2"), cmds)
    assert any("--no-such-flag" in e and "safe-fall plan" in e for e in errors), errors


@pytest.mark.parametrize(
    "text",
    [
        "a range of changes --range",
        "raise --friction, or lower --contact-until",
    ],
)
def test_flags_are_found_in_message_text(text):
    assert _FLAG.findall(text)


@pytest.mark.parametrize(
    "argv",
    [
        ["safe-fall", "validate", "humanoid7", "--change", "5", "--within-limits"],
        ["safe-fall", "ocp", "humanoid7", "--change", "5"],
        ["safe-fall", "run", "humanoid7", "--change", "5", "--within-limits"],
    ],
)
def test_every_command_planning_within_limits_takes_the_budget_it_advises(argv):
    args = build_parser().parse_args([*argv, "--torque-factor", "20", "--impulse-duration", "0.05"])
    assert (args.torque_factor, args.impulse_duration) == (20.0, 0.05)
