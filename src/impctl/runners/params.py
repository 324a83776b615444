"""Declared scenario parameters: one table per runner, checked before anything runs.

Over 400 lines: the declaration type, its validation of TOML values and ``--set`` overrides, and
the lookup of every runner's declarations are one schema.

Every scenario runner declares the ``[params]`` keys it reads once, next to the runner, as a
tuple of :class:`Param` in its module's ``SCENARIO_PARAMS`` mapping (runner function name →
declaration)::

    SCENARIO_PARAMS = {
        "run_roa": (
            Param("t_end", "float", unit="s", lo=0.0, hi=600.0, lo_open=True, default=20.0,
                  doc="simulated time"),
            Param("q0", "floats", unit="rad or m", length=(1, 12), doc="initial configuration"),
            ...
        ),
    }

Kinds: ``float``, ``int``, ``bool``, ``str`` (optionally from ``choices``), ``floats`` (a list
of numbers; ``length`` is an exact length or a ``(min, max)`` range), ``ints`` (a list of
integers), ``matrix`` (a list of equal ``floats`` rows), ``complex`` (a list of ``[re, im]``
pairs), ``strings``, ``table`` (a sub-table whose keys are declared in ``fields``) and
``tables`` (a list of such sub-tables). Numbers must be finite; ``lo``/``hi`` bound every number
of the value (``lo_open``/``hi_open`` make the bound strict). Every bound that keeps a run
finite (durations, counts, gains, sizes) has a stated maximum, so no accepted value makes a run
unbounded.

The TOML ``[params]`` table and every ``--set`` override are checked with :func:`validate`:
unknown keys, wrong types, wrong lengths and values out of range are refused with one line
naming the key, the value and what is valid. The declaration's ``default`` is the value the
runner uses when the scenario file does not give the key, and the only place it is stated: a
runner reads its parameters through :class:`ParamValues`, typed by their declared kind
(``values.number("t_end")``), never as ``params.get(key, literal)``; ``required`` keys must be
given.
``impctl run SCENARIO --help-params`` prints the table (:func:`format_params`), and
``docs/scenario-parameters.md`` is generated from the same declarations (:func:`markdown`).
"""

from __future__ import annotations

import importlib
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from impctl.errors import ScenarioError

__all__ = [
    "Param",
    "ParamValues",
    "validate",
    "declaration_for",
    "runner_module",
    "RUNNER_MODULES",
    "format_params",
    "markdown",
]

_KINDS = (
    "float",
    "int",
    "bool",
    "str",
    "floats",
    "ints",
    "matrix",
    "complex",
    "strings",
    "table",
    "tables",
    "any",
)


@dataclass(frozen=True)
class Param:
    """One declared scenario parameter.

    Attributes:
        name: Key in ``[params]`` (or in the parent table for ``fields``).
        kind: One of ``float, int, bool, str, floats, ints, matrix, complex, strings, table,
            tables`` (``any``: free text/notes the runner only copies into the report).
        unit: Physical unit (documentation; e.g. ``"s"``, ``"rad"``, ``"deg/s"``).
        doc: One-line description with the seed's equation where one applies.
        default: Value the runner uses when the key is absent: the one place it is stated
            (a runner reads it through :class:`ParamValues`).
        required: The scenario file must give the key.
        lo: Smallest allowed value of every number in the value (None: unbounded below).
        hi: Largest allowed value of every number (None: unbounded above).
        lo_open: ``lo`` itself is not allowed.
        hi_open: ``hi`` itself is not allowed.
        length: Exact list length, or ``(min, max)``; for ``matrix``, the number of rows.
        choices: Allowed strings (``str``) or None.
        fields: Declared keys of a ``table`` or of each entry of ``tables``.
        inf_ok: ``+inf`` is also accepted (e.g. "no cap"), besides the finite range.
    """

    name: str
    kind: str
    unit: str = ""
    doc: str = ""
    default: Any = None
    required: bool = False
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    length: int | tuple[int, int] | None = None
    choices: tuple[str, ...] | None = None
    fields: tuple[Param, ...] = field(default_factory=tuple)
    inf_ok: bool = False

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ValueError(f"Param {self.name!r}: unknown kind {self.kind!r}")

    # -- describing ---------------------------------------------------------------------------
    def range_text(self) -> str:
        """The valid range as text, e.g. ``0 < x ≤ 600``."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        parts = []
        if self.lo is not None:
            parts.append(f"{self.lo:g} {'<' if self.lo_open else '≤'} ")
        parts.append("x")
        if self.hi is not None:
            parts.append(f" {'<' if self.hi_open else '≤'} {self.hi:g}")
        text = "".join(parts) if (self.lo is not None or self.hi is not None) else "finite"
        if self.inf_ok:
            text += " or inf"
        if self.kind in ("bool", "str", "strings", "table", "tables", "any"):
            return ""
        return text

    def type_text(self) -> str:
        """The declared type with its length, e.g. ``floats[2]``."""
        if self.length is None:
            return self.kind
        if isinstance(self.length, int):
            return f"{self.kind}[{self.length}]"
        return f"{self.kind}[{self.length[0]}..{self.length[1]}]"

    # -- checking -----------------------------------------------------------------------------
    def check(self, value: Any, where: str) -> None:
        """Raise :class:`ScenarioError` unless ``value`` fits the declaration.

        Args:
            value: The parsed TOML value.
            where: Prefix of the message (e.g. ``"scenario 'x': parameter 't_end'"``).
        """
        k = self.kind
        if k == "any":
            return
        if k == "float":
            self._number(value, where, integer=False)
        elif k == "int":
            self._number(value, where, integer=True)
        elif k == "bool":
            if not isinstance(value, bool):
                raise ScenarioError(f"{where} = {_show(value)}: expected true or false")
        elif k == "str":
            if not isinstance(value, str):
                raise ScenarioError(
                    f"{where} = {_show(value)}: expected a string"
                    + (f" ({self.range_text()})" if self.choices else "")
                )
            if self.choices and value not in self.choices:
                raise ScenarioError(f"{where} = {value!r}: expected {self.range_text()}")
            if len(value) > 200:
                raise ScenarioError(f"{where}: a string of at most 200 characters expected")
        elif k == "strings":
            self._list(value, where)
            for i, s in enumerate(value):
                if not isinstance(s, str):
                    raise ScenarioError(f"{where}[{i}] = {_show(s)}: expected a string")
        elif k == "floats":
            self._list(value, where)
            for i, x in enumerate(value):
                self._number(x, f"{where}[{i}]", integer=False)
        elif k == "ints":
            self._list(value, where)
            for i, x in enumerate(value):
                self._number(x, f"{where}[{i}]", integer=True)
        elif k == "complex":
            self._list(value, where)
            for i, pair in enumerate(value):
                if not isinstance(pair, list) or len(pair) != 2:
                    raise ScenarioError(
                        f"{where}[{i}] = {_show(pair)}: expected a pair [re, im] of numbers"
                    )
                for j, x in enumerate(pair):
                    self._number(x, f"{where}[{i}][{j}]", integer=False)
        elif k == "matrix":
            self._list(value, where)
            width = None
            for i, row in enumerate(value):
                if not isinstance(row, list) or not row:
                    raise ScenarioError(f"{where}[{i}] = {_show(row)}: expected a row of numbers")
                if width is not None and len(row) != width:
                    raise ScenarioError(
                        f"{where}: rows of equal length expected "
                        f"(row 0 has {width}, row {i} has {len(row)})"
                    )
                width = len(row)
                for j, x in enumerate(row):
                    self._number(x, f"{where}[{i}][{j}]", integer=False)
        elif k == "table":
            check_table(value, self.fields, where)
        elif k == "tables":
            self._list(value, where)
            for i, t in enumerate(value):
                check_table(t, self.fields, f"{where}[{i}]")

    def _list(self, value: Any, where: str) -> None:
        if not isinstance(value, list):
            raise ScenarioError(f"{where} = {_show(value)}: expected a list ({self.type_text()})")
        n = len(value)
        if isinstance(self.length, int) and n != self.length:
            raise ScenarioError(f"{where}: {n} entries given, {self.length} expected")
        if isinstance(self.length, tuple) and not self.length[0] <= n <= self.length[1]:
            raise ScenarioError(
                f"{where}: {n} entries given, {self.length[0]} to {self.length[1]} expected"
            )

    def _number(self, x: Any, where: str, integer: bool) -> None:
        want = "an integer" if integer else "a number"
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise ScenarioError(
                f"{where} = {_show(x)}: expected {want}"
                + (f" ({self.range_text()})" if self.range_text() else "")
            )
        if integer and not isinstance(x, int):
            raise ScenarioError(f"{where} = {_show(x)}: expected {want}")
        if self.inf_ok and x == math.inf:
            return
        if isinstance(x, float) and not math.isfinite(x):
            raise ScenarioError(f"{where} = {_show(x)}: expected a finite number")
        xf = float(x)
        bad = (self.lo is not None and (xf < self.lo or (self.lo_open and xf == self.lo))) or (
            self.hi is not None and (xf > self.hi or (self.hi_open and xf == self.hi))
        )
        if bad:
            unit = f" [{self.unit}]" if self.unit else ""
            raise ScenarioError(
                f"{where} = {_show(x)} is out of range; valid: {self.range_text()}{unit}"
            )


def _show(x: Any) -> str:
    s = repr(x)
    return s if len(s) <= 40 else s[:37] + "..."


def check_table(value: Any, fields: Sequence[Param], where: str) -> None:
    """Check a (sub-)table against its declared fields (unknown and missing keys included)."""
    if not isinstance(value, dict):
        raise ScenarioError(
            f"{where} = {_show(value)}: expected a table with keys "
            + ", ".join(f.name for f in fields)
        )
    decl = {f.name: f for f in fields}
    for key, v in value.items():
        if key not in decl:
            raise ScenarioError(
                f"{where}: unknown key {key!r}; keys are: " + ", ".join(sorted(decl))
            )
        decl[key].check(v, f"{where}.{key}")
    for f in fields:
        if f.required and f.name not in value:
            raise ScenarioError(f"{where}: required key {f.name!r} is missing")


def validate(params: Mapping[str, Any], decl: Sequence[Param], scenario: str) -> None:
    """Check a scenario's ``[params]`` against its runner's declaration.

    Raises:
        ScenarioError: One line naming the first key that is unknown, missing, of the wrong
            type or length, not finite, or out of its declared range.
    """
    decl_map = {p.name: p for p in decl}
    for key, value in params.items():
        if key not in decl_map:
            raise ScenarioError(
                f"scenario {scenario!r}: unknown parameter {key!r}; parameters are: "
                + ", ".join(sorted(decl_map))
                + " (see --help-params)"
            )
        decl_map[key].check(value, f"scenario {scenario!r}: parameter {key!r}")
    for p in decl:
        if p.required and p.name not in params:
            raise ScenarioError(
                f"scenario {scenario!r}: required parameter {p.name!r} is "
                "missing (see --help-params)"
            )


#: The modules that hold scenario runners (each with its ``SCENARIO_PARAMS``). A scenario file's
#: ``runner`` is checked against this list *before* anything is imported: importing a module
#: runs it (``impctl.__main__`` would re-enter the command line).
RUNNER_MODULES = (
    "impctl.runners.gait",
    "impctl.runners.iot",
    "impctl.runners.roa",
    "impctl.runners.safe_fall",
    "impctl.runners.swb",
    "impctl.runners.swingup",
    "impctl.runners.walking",
)

#: Other runner modules: ``impctl[.package...].<name>scenarios`` (``run*`` functions).
_SCENARIOS_MODULE = re.compile(r"^impctl(\.[a-z][a-z0-9_]*)*\.[a-z][a-z0-9_]*scenarios$")


def runner_module(runner: str, where: str = "scenario") -> tuple[str, str]:
    """Split ``"impctl.<module>:<function>"`` and check it names a runner module, importing nothing.

    Returns:
        ``(module name, function name)``.

    Raises:
        ScenarioError: Not of that form, or the module is not one of :data:`RUNNER_MODULES`
            (nor an ``impctl.*scenarios`` module).
    """
    mod_name, _, func_name = str(runner).partition(":")
    if not mod_name.startswith("impctl.") or not func_name.isidentifier():
        raise ScenarioError(
            f"{where}: runner {str(runner)[:120]!r} must be 'impctl.<module>:<function>'"
        )
    if mod_name not in RUNNER_MODULES and not _SCENARIOS_MODULE.match(mod_name):
        raise ScenarioError(
            f"{where}: runner module {mod_name[:120]!r} is not a runner module; runner modules "
            "are: " + ", ".join(RUNNER_MODULES)
        )
    return mod_name, func_name


class ParamValues:
    """A runner's ``[params]`` read through its declaration: the given value or the default.

    Each accessor returns the value of a declared key, typed by its kind; a key the scenario
    does not give has its declaration's ``default``. Reading an undeclared key, or a key
    through the accessor of another kind, is a runner's bug and raises.

    Args:
        params: The scenario's ``[params]`` (validated by :func:`validate`).
        decl: The runner's declaration.
    """

    def __init__(self, params: Mapping[str, Any], decl: Sequence[Param]) -> None:
        self._params = params
        self._decl = {p.name: p for p in decl}

    def _value(self, key: str, kinds: tuple[str, ...]) -> Any:
        p = self._decl.get(key)
        if p is None:
            raise ScenarioError(f"parameter {key!r} is not declared by this runner")
        if p.kind not in kinds:
            raise ScenarioError(f"parameter {key!r} is declared {p.kind}, read as {kinds[0]}")
        return self._params[key] if key in self._params else p.default

    def declares(self, key: str) -> bool:
        """Whether the runner declares ``key``."""
        return key in self._decl

    def given(self, key: str) -> bool:
        """Whether the scenario gives ``key`` (rather than its default)."""
        return key in self._params

    def number(self, key: str) -> float:
        """A ``float`` parameter."""
        return float(self._value(key, ("float", "int")))

    def integer(self, key: str) -> int:
        """An ``int`` parameter."""
        return int(self._value(key, ("int",)))

    def flag(self, key: str) -> bool:
        """A ``bool`` parameter."""
        return bool(self._value(key, ("bool",)))

    def text(self, key: str) -> str | None:
        """A ``str`` parameter (None where its default is None).

        Raises:
            ScenarioError: The value is not one of the declared ``choices`` (params that did
                not pass :func:`validate`).
        """
        v = self._value(key, ("str",))
        choices = self._decl[key].choices
        if v is not None and choices and v not in choices:
            raise ScenarioError(f"{key} must be one of {', '.join(choices)}, got {v!r}")
        return None if v is None else str(v)

    def value(self, key: str) -> Any:
        """A parameter of any other kind (a list, a table), or None where its default is."""
        return self._value(key, tuple(_KINDS))

    def table(self, key: str) -> ParamValues:
        """A ``table`` parameter, read through the declaration of its fields."""
        given = self._value(key, ("table",))
        return ParamValues(given or {}, self._decl[key].fields)


def declaration_for(runner: str) -> tuple[Param, ...] | None:
    """The declaration of a runner ``"impctl.<module>:<function>"`` (None if it declares none).

    Raises:
        ScenarioError: If the runner names no runner module (:func:`runner_module`, checked
            before any import) or its module cannot be imported.
    """
    mod_name, func_name = runner_module(runner)
    try:
        module = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        raise ScenarioError(f"runner module {mod_name!r} not found") from exc
    table = getattr(module, "SCENARIO_PARAMS", None)
    if not isinstance(table, Mapping) or func_name not in table:
        return None
    return tuple(table[func_name])


def _value_text(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "true" if v else "false"
    s = repr(v) if isinstance(v, str) else str(v).replace("'", '"')
    return s if len(s) <= 48 else s[:45] + "..."


def _rows(decl: Sequence[Param], prefix: str = "") -> list[tuple[Param, str]]:
    out = []
    for p in decl:
        out.append((p, prefix + p.name))
        if p.fields:
            out += _rows(p.fields, prefix + p.name + ("[]." if p.kind == "tables" else "."))
    return out


def format_params(decl: Sequence[Param], values: Mapping[str, Any] | None = None) -> str:
    """The declaration as a plain-text table (``impctl run SCEN --help-params``)."""
    rows = []
    for p, name in _rows(decl):
        v = (values or {}).get(name, p.default) if "." not in name else p.default
        req = " (required)" if p.required else ""
        rows.append((name, p.type_text(), p.unit, p.range_text(), _value_text(v), p.doc + req))
    head = ("parameter", "type", "unit", "valid", "value", "meaning")
    widths = [max(len(r[i]) for r in [head, *rows]) for i in range(5)]
    lines = []
    for r in [head, *rows]:
        lines.append("  ".join(c.ljust(w) for c, w in zip(r[:5], widths)) + "  " + r[5])
    return "\n".join(line.rstrip() for line in lines)


def markdown(runners: Mapping[str, Sequence[Param]], used_by: Mapping[str, list[str]]) -> str:
    """The scenario-parameter reference page (``docs/scenario-parameters.md``)."""
    out = [
        "# Scenario parameters",
        "",
        "Generated from the runners' declarations (`SCENARIO_PARAMS` in each runner module) by",
        "`python -m impctl.runners.params_doc > docs/scenario-parameters.md`; a test keeps it current.",  # noqa: E501
        "",
        "A scenario file's `[params]` table and every `impctl run SCEN --set KEY=VALUE` are",
        "checked against its runner's table before anything runs: an unknown key, a wrong type",
        "or length, a non-finite number or a value outside *valid* is refused with one line",
        "(exit status 2). `impctl run SCEN --help-params` prints the table with the scenario's",
        "values. *default* is what the runner uses when the file omits the key; keys marked",
        "**required** must be given. Types: `floats[n]` a list of n numbers (`[a..b]`: a to b",
        "of them), `matrix` a list of equal rows, `complex` a list of `[re, im]` pairs, `table`",
        "a sub-table with the keys listed below it, `tables` a list of such sub-tables.",
        "",
    ]
    for runner, decl in runners.items():
        out += [f"## `{runner}`", ""]
        if used_by.get(runner):
            out += ["Scenarios: " + ", ".join(f"`{s}`" for s in used_by[runner]), ""]
        out += [
            "| parameter | type | unit | valid | default | meaning |",
            "|---|---|---|---|---|---|",
        ]
        for p, name in _rows(decl):
            req = " **required**" if p.required else ""
            rng = p.range_text().replace("|", "\\|")
            dflt = _value_text(p.default) if p.default is not None else ""
            out.append(
                f"| `{name}` | {p.type_text()} | {p.unit.replace('|', '/')} | {rng} | "
                f"{dflt.replace('|', '/')} | "
                f"{p.doc}{req} |"
            )
        out.append("")
    return "\n".join(out)


# ------------------------------------------------------------- parameters many runners share
#: Largest simulated duration any runner accepts [s] (a bound on the run's work).
MAX_DURATION_S = 1000.0
#: Shortest simulated duration any runner accepts [s]: one millisecond, the finest control
#: period a runner uses; a shorter run computes no step, so its report would be empty.
MIN_DURATION_S = 1e-3
#: Largest |initial velocity| accepted [rad/s or m/s].
MAX_SPEED = 100.0


def q0_param(doc: str = "initial configuration, URDF joint order", **kw: Any) -> Param:
    """``q0``: initial configuration [rad or m], finite, |q| ≤ 100."""
    kw.setdefault("length", (1, 64))
    return Param("q0", "floats", unit="rad or m", lo=-100.0, hi=100.0, doc=doc, **kw)


def v0_param(doc: str = "initial velocity, URDF joint order", **kw: Any) -> Param:
    """``v0``: initial velocity [rad/s or m/s], finite, |v| ≤ :data:`MAX_SPEED`."""
    kw.setdefault("length", (1, 64))
    return Param("v0", "floats", unit="rad/s or m/s", lo=-MAX_SPEED, hi=MAX_SPEED, doc=doc, **kw)


def duration_param(name: str = "t_end", doc: str = "simulated time", **kw: Any) -> Param:
    """A simulated duration [s] in [:data:`MIN_DURATION_S`, :data:`MAX_DURATION_S`]."""
    return Param(name, "float", unit="s", lo=MIN_DURATION_S, hi=MAX_DURATION_S, doc=doc, **kw)


def gain_param(**kw: Any) -> Param:
    """``gain``: the high-gain impulse realisation's k [1/s] (Eqs. 3.11, 4.3–4.5)."""
    return Param(
        "gain",
        "float",
        unit="1/s",
        lo=1.0,
        hi=1e6,
        doc="k of the high-gain impulse realisation (Eqs. 3.11, 4.3-4.5)",
        **kw,
    )


NOTES = Param("notes", "strings", length=(0, 20), doc="remarks copied into the report")
