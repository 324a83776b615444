"""The guard of Crocoddyl's compiled dynamics (impctl.safe_fall.ocp.pairing): passes, and fires."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import BUNDLED, cached_robot
from impctl._io import tomllib
from impctl._paths import example_robot_data_dir
from impctl.errors import CrocoddylMismatchError, ImpctlError
from impctl.safe_fall.ocp import common as ocp_common
from impctl.safe_fall.ocp import pairing

needs_crocoddyl = pytest.mark.skipif(
    not ocp_common.crocoddyl_available(), reason="crocoddyl is not installed"
)

#: The safe-fall robots of example-robot-data (checked when it is installed).
ERD_ROBOTS = ("talos_reduced", "g1_29dof_rev_1_0", "icub_reduced", "romeo", "bolt")
ROBOTS = list(BUNDLED) + (list(ERD_ROBOTS) if example_robot_data_dir() is not None else [])


def _wrong_gravity(model):
    wrong = model.copy()
    wrong.gravity.linear = model.gravity.linear * 0.9  # 10 % too weak
    return wrong


def test_the_pairing_is_the_ocp_extra_of_pyproject():
    extra = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    pins = dict(
        re.fullmatch(r"([a-z-]+)==([0-9.]+)", r).groups()  # type: ignore[union-attr]
        for r in extra["project"]["optional-dependencies"]["ocp"]
    )
    assert pairing.PAIRING == {pins["crocoddyl"]: pins["pin"]}


def test_the_pairing_text_names_the_installed_versions_and_the_pair_to_install():
    mismatched = {"pin": "4.1.0", "libpinocchio": "4.1.0", "crocoddyl": "3.2.1"}
    text = pairing.pairing_text({**mismatched, "libcrocoddyl": "3.2.1"})
    assert "\n" not in text
    assert "pin 4.1.0 (libpinocchio 4.1.0)" in text and "crocoddyl 3.2.1 needs pin==4.0.0" in text
    assert ocp_common.CROCODDYL_INSTALL in text
    unknown = pairing.pairing_text({**mismatched, "crocoddyl": "9.9", "libcrocoddyl": "9.9"})
    assert "known pairs: crocoddyl==3.2.1 with pin==4.0.0" in unknown


def test_random_states_avoid_the_euler_singularity_of_the_point_foot_model():
    """At the neutral pose humanoid7's pivot Euler joints are singular; the states are not."""
    import pinocchio as pin

    model = cached_robot("humanoid7_foot").model
    data = model.createData()
    M0 = pin.crba(model, data, pin.neutral(model))
    M0 = np.triu(M0) + np.triu(M0, 1).T
    assert np.linalg.cond(M0) > 1e12
    states = pairing.random_states(model, np.random.default_rng(0), 6)
    assert len(states) == 6
    for q, v, tau in states:
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.linalg.cond(M) < 1e6 and np.all(np.isfinite(pin.aba(model, data, q, v, tau)))


@needs_crocoddyl
@pytest.mark.parametrize("name", ROBOTS)
def test_crocoddyl_dynamics_equal_pin_aba_and_the_kkt_solve_on_every_robot(name):
    model = cached_robot(name).model
    chk = pairing.check_compiled_dynamics(model)
    assert chk.states == 6
    assert chk.aba_error <= 1e-9
    if chk.contact_states:  # robots with >= 2 independent contact directions on one body
        assert chk.contact_error <= 1e-9
    assert chk.ok


@needs_crocoddyl
def test_the_contact_is_compared_on_the_safe_fall_robots():
    for name in ["humanoid7_foot"] + (
        ["g1_29dof_rev_1_0", "talos_reduced"] if example_robot_data_dir() is not None else []
    ):
        chk = pairing.check_compiled_dynamics(cached_robot(name).model)
        assert chk.contact and chk.contact_states >= 3 and chk.contact_error <= 1e-9


@needs_crocoddyl
@pytest.mark.parametrize("name", ["humanoid7_foot", "biped5", "acrobot"])
def test_the_guard_fires_on_a_model_with_the_wrong_gravity(name):
    model = cached_robot(name).model
    chk = pairing.check_compiled_dynamics(model, crocoddyl_model=_wrong_gravity(model))
    assert not chk.ok and chk.aba_error > 1e-4
    with pytest.raises(CrocoddylMismatchError) as exc:
        pairing.require_compiled_dynamics(
            model, robot_name=name, crocoddyl_model=_wrong_gravity(model)
        )
    msg = str(exc.value)
    assert "\n" not in msg and name in msg and "differ from pin.aba" in msg
    v = pairing.installed_versions()
    assert f"pin {v['pin']}" in msg and f"crocoddyl {v['crocoddyl']}" in msg
    assert ocp_common.CROCODDYL_INSTALL in msg and exc.value.aba_error == chk.aba_error


@needs_crocoddyl
def test_the_contact_comparison_fires_on_a_wrong_model():
    """The contact check on its own: Crocoddyl's contact dynamics of a heavier robot.

    biped5 (5 dofs, a 2D contact on the swing shin): the masses matter. On humanoid7_foot the
    6D contact on its 6-dof chain fixes q̈ kinematically (q̈ = −J⁻¹γ), so there only the
    Jacobian and the drift are compared.
    """
    import crocoddyl

    model = cached_robot("biped5").model
    if not pairing.check_compiled_dynamics(model).ok:  # a mismatched install: it would crash
        pytest.fail(
            "Crocoddyl's free dynamics already disagree with pin.aba: " + pairing.pairing_text()
        )
    heavy = model.copy()
    body = heavy.inertias[3]
    body.mass *= 1.2
    heavy.inertias[3] = body
    states = pairing.random_states(model, np.random.default_rng(2), 6)
    frame = pairing._contact_frame(model, states[0][0])
    assert frame is not None
    right, n = pairing._contact_error(crocoddyl, model, model, states, *frame)
    wrong, _ = pairing._contact_error(crocoddyl, model, heavy, states, *frame)
    assert n >= 3 and right <= 1e-9 < 1e-3 < wrong


@needs_crocoddyl
def test_fall_ocp_refuses_the_compiled_path_on_a_mismatch(monkeypatch, capsys):
    from impctl.safe_fall.ocp.problem import FallOCP
    from impctl.safe_fall.point_foot.nominal import default_fall_direction
    from impctl.safe_fall.run import initial_state

    robot = cached_robot("humanoid7_foot")
    _, qA, vA = default_fall_direction(robot, *initial_state(robot))
    ok = FallOCP(robot, qA, vA, solver="crocoddyl")
    assert ok.dynamics == "compiled" and ok.dynamics_check is not None and ok.dynamics_check.ok
    real = pairing.check_compiled_dynamics

    def mismatched(model, **kw):
        return real(model, **{**kw, "crocoddyl_model": _wrong_gravity(model)})

    monkeypatch.setattr(pairing, "check_compiled_dynamics", mismatched)
    with pytest.raises(CrocoddylMismatchError):
        FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="compiled")
    capsys.readouterr()
    fallback = FallOCP(robot, qA, vA, solver="crocoddyl")
    err = capsys.readouterr().err
    assert fallback.dynamics == "python" and err.count("\n") == 1
    assert "binary mismatch" in err and "Python dynamics" in err
    with pytest.raises(ImpctlError, match="use one of auto, compiled, python"):
        FallOCP(robot, qA, vA, solver="crocoddyl", dynamics="numba")


def test_without_crocoddyl_the_guard_names_the_install(monkeypatch):
    from impctl.errors import OcpSolverMissingError

    monkeypatch.setitem(sys.modules, "crocoddyl", None)
    with pytest.raises(OcpSolverMissingError, match=re.escape(ocp_common.CROCODDYL_INSTALL)):
        pairing.check_compiled_dynamics(cached_robot("acrobot").model)
