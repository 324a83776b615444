"""Scenario files: one simulation of the seed each, with the seed's reported numbers.

Over 400 lines: the scenario file format (load, findings, variants, expectations, overrides,
checks) is one schema and its validation.

A scenario is a TOML file in ``scenarios/`` (or any path)::

    name = "acrobot_swingup_impulsive"
    title = "Acrobot swing-up by impulsive energy pumping (Sec. 3.3.3)"
    runner = "impctl.runners.swingup:run_scenario"   # a function inside the impctl package
    robot = "acrobot"                                # optional, read by the runner

    [params]                  # everything the runner reads; overridable with --set key=value
    q0 = [-1.5707963, 0.0]
    v0 = [0.0, 0.0]
    duration = 10.0

    [expected.swingup_time_s] # one table per checked metric
    seed = 5.35               # the seed's value
    rtol = 0.10               # or tol = ... (absolute); or op = "<=" / ">=" / "==" for bounds
    source = "Sec. 3.3.3.2, Fig. 3.6"

    [findings.swingup_time_s]  # a seed claim that does not reproduce, recorded in one place
    reason = "the printed pumping sequence is not reachable from the stated algorithm"
    evidence = "tests/test_swingup_scenarios.py::test_acrobot_impulsive_pumping"
    reading = "pumping_torque = 'hold'"   # optional: the reading under which it was measured

    [variants.zero_torque]    # an alternative reading, one parameter away from the default
    description = "tau = 0 between pumping impulses (the seed does not state the torque)"
    params = { pumping_torque = "zero" }

A finding must name a metric of ``[expected]``; the check of that metric then carries the
finding's reason. A failing check without a finding is a failure of impctl (``impctl run``
exits 1); a finding whose check passes is *stale* (the tests require it to be removed).

Under ``--set`` the seed's numbers no longer describe the run: a check whose expectation depends
on an overridden key is *not applicable* -- computed and shown as ``n/a``, never failing the run.
An expectation depends on every ``[params]`` key unless it narrows them with ``depends_on =
["q0", "v0"]`` (keys of ``[params]`` or of the runner's declaration).

A *variant* overrides keys of ``[params]`` (``impctl run NAME --variant V``); ``impctl reproduce``
runs every variant beside the default and reports its checks next to the default's. A variant is
an alternative reading where the seed is silent: its misses are shown, they do not fail the run.

The runner is called as ``runner(params, scenario) -> RunResult`` and returns metrics computed
by impctl; :func:`check` compares them with ``[expected]``. ``--set`` values are parsed as TOML
values (``--set duration=5``, ``--set q0=[0.1,0.2]``) and must name a key of ``[params]`` or one
the runner declares (a dotted key reaches into sub-tables). Every runner declares its parameters
(name, type, length, range, unit, default) in :mod:`impctl.runners.params`; ``[params]`` and the
overrides are checked against that declaration before the runner starts.
"""

from __future__ import annotations

import copy
import importlib
import math
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from impctl._paths import scenarios_dir
from impctl.errors import ScenarioError

__all__ = [
    "Scenario",
    "RunResult",
    "Check",
    "load_scenario",
    "list_scenarios",
    "apply_overrides",
    "run_scenario",
    "check",
    "unexplained_failures",
    "stale_findings",
    "with_variant",
    "validate_params",
]


@dataclass
class RunResult:
    """What a scenario runner returns.

    Attributes:
        metrics: Named results computed by impctl (floats, ints, bools, lists, strings), JSON-able.
        plot: Optional callable writing the scenario's figure(s) to the given PNG path.
        animate: Optional callable writing a self-contained meshcat HTML animation to a path.
        notes: Free-text remarks (e.g. which seed typo was corrected) for the report.
    """

    metrics: dict[str, Any]
    plot: Callable[[Path], None] | None = None
    animate: Callable[[Path], None] | None = None
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Check:
    """One seed claim compared with impctl's value."""

    metric: str
    seed: Any
    value: Any
    passed: bool
    rule: str
    source: str
    finding: dict[str, str] | None = None
    #: The overridden ``[params]`` keys the seed's value depends on (empty: the check applies).
    overridden: tuple[str, ...] = ()

    @property
    def applicable(self) -> bool:
        """False when an override changed a parameter the seed's value was stated for."""
        return not self.overridden

    @property
    def explained(self) -> bool:
        """True if the check holds, fails as a recorded finding, or does not apply."""
        return self.passed or self.finding is not None or not self.applicable

    def as_dict(self) -> dict[str, Any]:
        """Return the check as a JSON-able dictionary (``finding`` is null or its table)."""
        return {
            "metric": self.metric,
            "seed": self.seed,
            "impctl": self.value,
            "passed": self.passed,
            "rule": self.rule,
            "source": self.source,
            "finding": None if self.finding is None else dict(self.finding),
            "applicable": self.applicable,
            "not_applicable_because": (
                None
                if self.applicable
                else "the seed's value is for its own "
                + ", ".join(self.overridden)
                + " (overridden with --set)"
            ),
        }


@dataclass
class Scenario:
    """A parsed scenario file (see the module docstring for the format)."""

    name: str
    title: str
    runner: str
    params: dict[str, Any]
    expected: dict[str, dict[str, Any]]
    path: Path | None = None
    robot: str | None = None
    raw: dict[str, Any] = field(default_factory=dict)
    findings: dict[str, dict[str, str]] = field(default_factory=dict)
    variants: dict[str, dict[str, Any]] = field(default_factory=dict)
    variant: str | None = None
    #: Top-level ``[params]`` keys changed by ``--set`` (:func:`apply_overrides`).
    overridden: tuple[str, ...] = ()

    def resolve_runner(self) -> Callable[[Mapping[str, Any], Scenario], RunResult]:
        """Import the runner function named by ``runner``.

        A runner is a function declared in its module's ``SCENARIO_PARAMS``
        (:mod:`impctl.runners.params`), or a ``run*`` function of an ``impctl.*scenarios`` module
        taking
        ``(params, scenario)``: a scenario file cannot call any other impctl function.

        Raises:
            ScenarioError: If the runner is not ``impctl.<module>:<function>``, does not exist,
                or is not a scenario runner.
        """
        mod_name, _, func_name = self.runner.partition(":")
        if not mod_name.startswith("impctl.") or not func_name:
            raise ScenarioError(
                f"scenario {self.name!r}: runner {self.runner!r} must be "
                "'impctl.<module>:<function>'"
            )
        try:
            module = importlib.import_module(mod_name)
        except ModuleNotFoundError as exc:
            raise ScenarioError(
                f"scenario {self.name!r}: runner module {mod_name!r} not found"
            ) from exc
        func = getattr(module, func_name, None)
        if not callable(func):
            raise ScenarioError(f"scenario {self.name!r}: {mod_name} has no function {func_name!r}")
        declared = getattr(module, "SCENARIO_PARAMS", None)
        if not (isinstance(declared, Mapping) and func_name in declared) and not (
            mod_name.endswith("scenarios")
            and func_name.startswith("run")
            and _takes_two_arguments(func)
        ):
            # a scenario file must not call an arbitrary impctl function with its [params]
            raise ScenarioError(
                f"scenario {self.name!r}: {self.runner} is not a scenario runner (runners are "
                "declared in their module's SCENARIO_PARAMS, or are run_* functions of an "
                "impctl.*scenarios module)"
            )
        return func  # type: ignore[no-any-return]


def _takes_two_arguments(func: Callable[..., Any]) -> bool:
    import inspect

    try:
        sig = inspect.signature(func)
    except (TypeError, ValueError):
        return False
    try:
        sig.bind(None, None)
    except TypeError:
        return False
    return True


def list_scenarios(directory: Path | None = None) -> list[str]:
    """Return the names of the bundled scenarios, sorted."""
    d = directory or scenarios_dir()
    return sorted(p.stem for p in d.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a bundled scenario by name, or a scenario file by path.

    Raises:
        ScenarioError: Unknown name (the message lists the valid ones) or malformed file.
    """
    p = Path(name_or_path)
    if not (p.suffix == ".toml" and p.is_file()):
        cand = scenarios_dir() / f"{name_or_path}.toml"
        if not cand.is_file():
            names = list_scenarios()
            raise ScenarioError(
                f"unknown scenario {str(name_or_path)!r}; bundled scenarios are: "
                + ", ".join(names)
            )
        p = cand
    try:
        if p.stat().st_size > 1 << 20:
            raise ScenarioError(f"scenario file {p}: larger than 1 MiB")
        raw = tomllib.loads(p.read_bytes().decode("utf-8-sig"))
    except UnicodeDecodeError as exc:
        raise ScenarioError(
            f"scenario file {p}: not UTF-8 text (byte {exc.start}); save it as UTF-8"
        ) from exc
    except OSError as exc:
        raise ScenarioError(f"scenario file {p}: cannot read ({exc.strerror})") from exc
    except (tomllib.TOMLDecodeError, RecursionError) as exc:
        raise ScenarioError(f"scenario file {p}: malformed TOML ({exc})") from exc
    for key in ("runner",):
        if key not in raw:
            raise ScenarioError(f"scenario file {p}: missing required key {key!r}")
    for key in ("name", "title", "runner", "robot"):
        if key in raw and not isinstance(raw[key], str):
            raise ScenarioError(
                f"scenario file {p}: {key!r} must be a string, got {type(raw[key]).__name__}"
            )
    if "params" in raw and not isinstance(raw["params"], dict):
        raise ScenarioError(
            f"scenario file {p}: [params] must be a table, got {type(raw['params']).__name__}"
        )
    expected = raw.get("expected", {})
    if not isinstance(expected, dict):
        raise ScenarioError(
            f"scenario file {p}: [expected] must be a table of "
            f"[expected.<metric>] tables, got {type(expected).__name__}"
        )
    for metric, spec in expected.items():
        if not isinstance(spec, dict) or "seed" not in spec or "source" not in spec:
            raise ScenarioError(f"scenario file {p}: [expected.{metric}] needs 'seed' and 'source'")
        _check_expectation(p, str(metric), spec)
    findings = _parse_findings(p, raw.get("findings", {}), expected)
    params = dict(raw.get("params", {}))
    _check_depends_on(p, expected, params, str(raw["runner"]))
    variants = _parse_variants(p, raw.get("variants", {}), params)
    return Scenario(
        name=str(raw.get("name", p.stem)),
        title=str(raw.get("title", p.stem)),
        runner=str(raw["runner"]),
        params=params,
        expected=expected,
        path=p,
        robot=raw.get("robot"),
        raw=raw,
        findings=findings,
        variants=variants,
    )


def _parse_variants(path: Path, table: Any, params: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Validate ``[variants.<name>]``: a description and overrides of existing ``[params]`` keys."""
    if not isinstance(table, dict):
        raise ScenarioError(f"scenario file {path}: [variants] must be a table of tables")
    out: dict[str, dict[str, Any]] = {}
    for name, spec in table.items():
        if not isinstance(spec, dict) or not isinstance(spec.get("description"), str):
            raise ScenarioError(
                f"scenario file {path}: [variants.{name}] needs a string 'description'"
            )
        over = spec.get("params")
        if not isinstance(over, dict) or not over:
            raise ScenarioError(
                f"scenario file {path}: [variants.{name}] needs a non-empty table 'params'"
            )
        unknown = sorted(set(over) - set(params))
        if unknown:
            raise ScenarioError(
                f"scenario file {path}: [variants.{name}] overrides unknown [params] keys "
                + ", ".join(unknown)
                + "; keys are: "
                + ", ".join(sorted(params))
            )
        out[name] = dict(spec)
    return out


def with_variant(scenario: Scenario, name: str) -> Scenario:
    """Return a copy of ``scenario`` with the ``[variants.<name>]`` overrides applied.

    The copy carries no findings: a variant's misses are reported, not explained or gated.

    Raises:
        ScenarioError: If the scenario has no variant of that name (the message lists them).
    """
    if name not in scenario.variants:
        valid = ", ".join(sorted(scenario.variants)) or "none"
        raise ScenarioError(
            f"scenario {scenario.name!r} has no variant {name!r}; variants are: {valid}"
        )
    sc = copy.deepcopy(scenario)
    sc.params.update(copy.deepcopy(scenario.variants[name]["params"]))
    sc.findings = {}
    sc.variant = name
    return sc


def _parse_findings(
    path: Path, table: Any, expected: Mapping[str, Any]
) -> dict[str, dict[str, str]]:
    """Validate ``[findings.<metric>]`` tables: an expected metric, a reason and an evidence."""
    if not isinstance(table, dict):
        raise ScenarioError(f"scenario file {path}: [findings] must be a table of tables")
    out: dict[str, dict[str, str]] = {}
    for metric, spec in table.items():
        if metric not in expected:
            raise ScenarioError(
                f"scenario file {path}: [findings.{metric}] names no [expected] metric; "
                "expected metrics are: " + ", ".join(sorted(expected))
            )
        if not isinstance(spec, dict):
            raise ScenarioError(f"scenario file {path}: [findings.{metric}] must be a table")
        for key in ("reason", "evidence"):
            if not isinstance(spec.get(key), str) or not spec[key].strip():
                raise ScenarioError(
                    f"scenario file {path}: [findings.{metric}] needs a non-empty string {key!r}"
                )
        bad = [k for k, v in spec.items() if not isinstance(v, str)]
        if bad:
            raise ScenarioError(
                f"scenario file {path}: [findings.{metric}] fields must be strings: "
                + ", ".join(bad)
            )
        out[metric] = {str(k): str(v) for k, v in spec.items()}
    return out


def _check_depends_on(
    p: Path, expected: Mapping[str, Any], params: Mapping[str, Any], runner: str
) -> None:
    """``depends_on`` names keys of ``[params]`` or of the runner's declaration."""
    named = {k for spec in expected.values() for k in spec.get("depends_on", ())}
    if not named - set(params):
        return
    from impctl.runners.params import declaration_for

    decl = declaration_for(runner)
    known = set(params) | ({d.name for d in decl} if decl else set())
    for metric, spec in expected.items():
        unknown = sorted(set(spec.get("depends_on", ())) - known)
        if unknown:
            raise ScenarioError(
                f"scenario file {p}: [expected.{metric}] depends_on names unknown keys "
                + ", ".join(unknown)
                + "; keys are: "
                + ", ".join(sorted(known))
            )


def _check_expectation(p: Path, metric: str, spec: Mapping[str, Any]) -> None:
    """``tol``/``rtol`` finite and ≥ 0, ``op`` one of <=, >=, ==, ``seed`` a value to compare."""
    where = f"scenario file {p}: [expected.{metric}]"
    for key in ("tol", "rtol"):
        if key in spec:
            x = spec[key]
            if (
                isinstance(x, bool)
                or not isinstance(x, (int, float))
                or not (math.isfinite(x) and x >= 0)
            ):
                raise ScenarioError(f"{where}: {key} = {x!r} must be a finite number >= 0")
    if "depends_on" in spec and not (
        isinstance(spec["depends_on"], list) and all(isinstance(k, str) for k in spec["depends_on"])
    ):
        raise ScenarioError(f"{where}: depends_on must be a list of [params] key names")
    if "op" in spec and spec["op"] not in ("<=", ">=", "=="):
        raise ScenarioError(f"{where}: op = {spec['op']!r}; valid: '<=', '>=', '=='")
    seed = spec["seed"]
    ok_scalar = isinstance(seed, (bool, str, int, float))
    ok_list = isinstance(seed, list) and all(
        isinstance(v, (int, float)) and not isinstance(v, bool) for v in seed
    )
    if not (ok_scalar or ok_list):
        raise ScenarioError(
            f"{where}: seed must be a number, a string, a boolean or a list of "
            f"numbers, got {type(seed).__name__}"
        )


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare string


def apply_overrides(scenario: Scenario, overrides: list[str]) -> Scenario:
    """Return a copy of ``scenario`` with ``key=value`` overrides applied to ``[params]``.

    Raises:
        ScenarioError: Malformed override or a key that ``[params]`` does not have.
    """
    sc = copy.deepcopy(scenario)
    for item in overrides:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ScenarioError(f"--set {item!r}: expected key=value")
        parts = key.split(".")
        table: dict[str, Any] = sc.params
        for part in parts[:-1]:
            sub = table.get(part)
            if not isinstance(sub, dict):
                raise ScenarioError(f"--set {key}: {part!r} is not a table of [params]")
            table = sub
        declared = _declared_names(sc) if len(parts) == 1 else set()
        if parts[-1] not in table and parts[-1] not in declared:
            raise ScenarioError(
                f"--set {key}: unknown key for scenario {sc.name!r}; keys are: "
                + ", ".join(sorted(set(table) | declared))
            )
        table[parts[-1]] = _parse_value(text.strip())
        if parts[0] not in sc.overridden:
            sc.overridden = (*sc.overridden, parts[0])
    validate_params(sc)
    return sc


def _declared_names(sc: Scenario) -> set[str]:
    from impctl.runners.params import declaration_for

    decl = declaration_for(sc.runner)
    return {p.name for p in decl} if decl else set()


def validate_params(scenario: Scenario) -> None:
    """Check ``[params]`` against the runner's declaration (:mod:`impctl.runners.params`).

    Raises:
        ScenarioError: One line naming the first key that is unknown, missing, of the wrong
            type or out of its declared range. Runners that declare nothing are not checked.
    """
    from impctl.runners.params import declaration_for, validate

    decl = declaration_for(scenario.runner)
    if decl is not None:
        validate(scenario.params, decl, scenario.name)


def _isclose(value: Any, seed: Any, spec: Mapping[str, Any]) -> tuple[bool, str]:
    op = spec.get("op")
    if isinstance(seed, bool) or isinstance(seed, str):
        return value == seed, "=="
    if isinstance(seed, list):
        tol = float(spec.get("tol", 0.0))
        rtol = float(spec.get("rtol", 0.0))
        try:
            ok = len(value) == len(seed) and all(
                abs(float(a) - float(b)) <= tol + rtol * abs(float(b)) for a, b in zip(value, seed)
            )
        except (TypeError, ValueError):
            ok = False
        return ok, f"elementwise |Δ| ≤ {tol} + {rtol}·|seed|"
    try:
        v = float(value)
    except (TypeError, ValueError):
        return False, "numeric"
    s = float(seed)
    if math.isnan(v):
        return False, "numeric (impctl gave NaN)"
    if op == "<=":
        return v <= s + float(spec.get("tol", 0.0)), f"≤ {s}"
    if op == ">=":
        return v >= s - float(spec.get("tol", 0.0)), f"≥ {s}"
    if "rtol" in spec:
        r = float(spec["rtol"])
        return abs(v - s) <= r * abs(s), f"±{100 * r:g} %"
    t = float(spec.get("tol", 0.0))
    return abs(v - s) <= t, f"±{t:g}"


def check(scenario: Scenario, metrics: Mapping[str, Any]) -> list[Check]:
    """Compare computed metrics with the scenario's ``[expected]`` table.

    A check whose expectation depends on a key overridden with ``--set`` (every key, unless it
    lists ``depends_on``) is not applicable: its comparison is kept, it never fails the run.
    """
    out = []
    for metric, spec in scenario.expected.items():
        finding = scenario.findings.get(metric)
        deps = spec.get("depends_on")
        over = tuple(k for k in scenario.overridden if deps is None or k in deps)
        if metric not in metrics:
            out.append(
                Check(
                    metric,
                    spec["seed"],
                    None,
                    False,
                    "metric not computed",
                    spec["source"],
                    finding,
                    over,
                )
            )
            continue
        ok, rule = _isclose(metrics[metric], spec["seed"], spec)
        out.append(
            Check(
                metric, spec["seed"], metrics[metric], bool(ok), rule, spec["source"], finding, over
            )
        )
    return out


def unexplained_failures(checks: list[Check]) -> list[Check]:
    """The checks that fail without a recorded finding (each one a failure of impctl)."""
    return [c for c in checks if not c.explained]


def stale_findings(checks: list[Check]) -> list[Check]:
    """The checks recorded as findings that hold now (the finding should be removed)."""
    return [c for c in checks if c.applicable and c.passed and c.finding is not None]


def run_scenario(scenario: Scenario) -> tuple[RunResult, list[Check]]:
    """Run a scenario's runner and check its metrics against the seed."""
    runner = scenario.resolve_runner()
    validate_params(scenario)
    result = runner(scenario.params, scenario)
    if not isinstance(result, RunResult):
        raise ScenarioError(
            f"scenario {scenario.name!r}: {scenario.runner} is not a scenario runner "
            f"(it returned {type(result).__name__}, not a RunResult)"
        )
    return result, check(scenario, result.metrics)
