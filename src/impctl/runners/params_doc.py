"""The page of every runner's declared parameters.

``python -m impctl.runners.params_doc > docs/scenario-parameters.md`` regenerates it.
"""

from __future__ import annotations

from impctl.runners.params import Param, declaration_for, markdown


def _all_declarations() -> tuple[dict[str, tuple[Param, ...]], dict[str, list[str]]]:
    from impctl.runners.scenario import list_scenarios, load_scenario

    runners: dict[str, tuple[Param, ...]] = {}
    used: dict[str, list[str]] = {}
    for name in list_scenarios():
        sc = load_scenario(name)
        decl = declaration_for(sc.runner)
        if decl is not None:
            runners.setdefault(sc.runner, decl)
            used.setdefault(sc.runner, []).append(name)
    return dict(sorted(runners.items())), used


if __name__ == "__main__":  # pragma: no cover
    print(markdown(*_all_declarations()), end="")
