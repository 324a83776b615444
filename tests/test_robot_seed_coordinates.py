"""The seed's coordinates q_seed = T q + c as an adapter (:mod:`impctl.robot.seed_coordinates`).

Invariants of the map (kinetic energy and power are coordinate-free), the Robot forwarding to its
adapter, and the sidecar's errors.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import cached_robot
from impctl.errors import SidecarError
from impctl.robot import load_robot
from impctl.robot.seed_coordinates import SeedCoordinates

RNG = np.random.default_rng(7)


def _biped():
    return cached_robot("biped5")


def test_round_trip_and_identity_default():
    robot = _biped()
    q, v = RNG.normal(size=robot.nq), RNG.normal(size=robot.nv)
    qs, vs = robot.seed_map.to_seed(q, v)
    np.testing.assert_allclose(qs, robot.seed_T @ q + robot.seed_c)
    back = robot.seed_map.from_seed(qs, vs)
    np.testing.assert_allclose(back[0], q, atol=1e-12)
    np.testing.assert_allclose(back[1], v, atol=1e-12)
    ident = SeedCoordinates.from_sidecar(None, None, None, ["a", "b"], where="x")
    np.testing.assert_array_equal(ident.T, np.eye(2))
    np.testing.assert_array_equal(ident.c, np.zeros(2))
    assert ident.names == ["a", "b"]


def test_energy_and_power_are_invariant():
    """½ v_sᵀ M_s v_s = ½ vᵀ M v and f_sᵀ v_s = fᵀ v: M and forces transform as the Lagrangian."""
    robot = _biped()
    sm = robot.seed_map
    assert not np.allclose(sm.T, np.eye(robot.nv))  # a real map (absolute link angles)
    for _ in range(5):
        q, v, f = (RNG.normal(size=robot.nv) for _ in range(3))
        _, vs = sm.to_seed(q, v)
        Ms = robot.mass_matrix_seed(q)
        assert vs @ Ms @ vs == pytest.approx(v @ robot.mass_matrix(q) @ v, rel=1e-12)
        assert sm.force(f) @ vs == pytest.approx(f @ v, rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(sm.force_from_seed(sm.force(f)), f, atol=1e-12)
        np.testing.assert_allclose(robot.bias_seed(q, v), sm.force(robot.bias(q, v)))
        np.testing.assert_allclose(robot.gravity_seed(q), sm.force(robot.gravity(q)))


def test_robot_forwards_to_its_adapter():
    robot = _biped()
    assert robot.seed_T is robot.seed_map.T and robot.seed_c is robot.seed_map.c
    assert robot.seed_coordinates == ["theta1", "theta2", "theta3", "theta4", "theta5"]
    q = RNG.normal(size=robot.nq)
    np.testing.assert_array_equal(robot.to_seed(q)[0], robot.seed_map.to_seed(q)[0])


@pytest.mark.parametrize(
    ("seed_table", "match"),
    [
        ("T = [[1, 0], [0, 1], [0, 0]]\n", "[seed] T must be 2x2 and c of length 2"),
        ("c = [0.0]\n", "[seed] T must be 2x2 and c of length 2"),
        ("T = [[1, 1], [1, 1]]\n", "[seed] T must be invertible"),
    ],
)
def test_bad_seed_map_is_a_sidecar_error(tmp_urdf, acrobot_urdf_text, seed_table, match):
    path = tmp_urdf(acrobot_urdf_text, '[joints]\npassive = ["shoulder"]\n[seed]\n' + seed_table)
    with pytest.raises(SidecarError) as info:
        load_robot(path)
    assert match in str(info.value) and "\n" not in str(info.value)
