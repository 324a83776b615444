"""Every swing-up, with its best measured option set, leaves the exactly hanging state."""

from __future__ import annotations

import numpy as np
import pytest

import impctl
from impctl.loop import run_loop
from impctl.robustness_cases import CASES, LEVER_SETS

HANG = np.array([-np.pi / 2, 0.0])


def test_every_case_has_a_lever_set():
    assert set(LEVER_SETS) == set(CASES)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(LEVER_SETS))
def test_lever_set_starts_from_exactly_hanging(name):
    """Sampled loop (1 ms ZOH, exact samples), nominal plant, at rest at hanging: within
    1 s an angle is more than 0.1 rad away (the storage-function laws and A's law have an
    equilibrium there; the first kick is what leaves it)."""
    adapt, options = LEVER_SETS[name]
    pol = impctl.policy(name, adapt=adapt, **options)
    t0 = float(pol.params.get("t0", 0.0))
    res = run_loop(pol.robot, pol, HANG, [0.0, 0.0], t0 + 1.0, control_period=1e-3, t0=t0)
    assert float(np.max(np.abs(res.q - HANG))) > 0.1
