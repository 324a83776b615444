"""The floor planner's library: detection states → torque profiles → achieved landing directions.

Offline (:func:`build_floor_library`), like Step A but in the contact engine: detection states are
sampled around the robot's ``[safe_fall]`` initial state (uniform in a box of
:data:`STATE_BOX` half-widths on the passive angles and velocities, ``rng_seed``); at each, the
CEM (:mod:`.cem`) finds the profiles u₊ and u₋ that turn the landing direction (:mod:`.landing`)
furthest to either side within the URDF's limits, and the family u(s) = s·u₊ (s ≥ 0),
|s|·u₋ (s < 0) is rolled out at :data:`SCALES` scales: the achieved change Δψ_L(s) from the
state's own default fall, and whether each stays within the limits.

Online (:meth:`FloorLibrary.decide`): the nearest library state (angles [rad] and velocities
times :data:`VELOCITY_WEIGHT` [s]), then the scale whose tabulated change is the request
(linear interpolation on the feasible, monotone part of that state's curve) — a look-up, no
rollout. :meth:`FloorLibrary.refine` optionally corrects the scale by secant steps on rollouts
from the actual state (its time is reported).

The file (:func:`write_floor_library`, :func:`read_floor_library`) is an ``.npz`` read as
distrustfully as Step A's (:mod:`~impctl.safe_fall.library.libfile`): exactly the expected
members, sizes from the headers checked against a cap before reading, no pickle, a SHA-256 of
metadata and arrays, finite values, the robot's name and friction in the metadata.
"""

from __future__ import annotations

import hashlib
import json
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from impctl.errors import LibraryError, UnreachableTargetError
from impctl.safe_fall.floor.cem import cem_search
from impctl.safe_fall.floor.mujoco_model import ContactModel
from impctl.safe_fall.floor.profiles import FloorRollouts

__all__ = [
    "FloorDecision",
    "FloorLibrary",
    "build_floor_library",
    "read_floor_library",
    "write_floor_library",
]

FloatArray = NDArray[np.float64]

#: Half-widths of the sampled detection states around the initial state: passive angles [rad]
#: (α: heading of the lean, β: lean, γ) and passive velocities [rad/s].
STATE_BOX = {"angle": math.radians(2.0), "alpha": math.radians(10.0), "rate": math.radians(5.0)}
#: Scales of the family u(s) tabulated per library state.
SCALES = np.linspace(-1.0, 1.0, 21)
#: Weight of velocities in the look-up distance [s].
VELOCITY_WEIGHT = 0.1
#: Members of a floor library file.
MEMBERS = ("q", "v", "u_plus", "u_minus", "scales", "change", "feasible", "psi_default",
           "t_default", "torque_scale")  # fmt: skip
#: Largest uncompressed floor library accepted [bytes].
MAX_BYTES = 1 << 28


@dataclass(frozen=True)
class FloorDecision:
    """The online decision for one request.

    Attributes:
        index: Library state used; scale: s of the family; knots: the profile (n_a, K).
        predicted_change_deg: The library's change at s for its state [deg].
        decide_s: Time of the look-up [s].
    """

    index: int
    scale: float
    knots: FloatArray
    predicted_change_deg: float
    decide_s: float


@dataclass
class FloorLibrary:
    """Arrays of a floor library (see the module docstring) and its metadata."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def range_deg(self) -> tuple[float, float]:
        """The changes every library state reaches within the limits [deg] (inner range)."""
        ch = np.where(self.arrays["feasible"] > 0, self.arrays["change"], np.nan)
        return float(np.nanmax(np.nanmin(ch, axis=1))), float(np.nanmin(np.nanmax(ch, axis=1)))

    def _key(self, q: FloatArray, v: FloatArray) -> FloatArray:
        return np.concatenate([np.asarray(q, float), VELOCITY_WEIGHT * np.asarray(v, float)])

    def nearest(self, q: FloatArray, v: FloatArray) -> int:
        """Index of the nearest library state (scaled distance)."""
        keys = np.hstack([self.arrays["q"], VELOCITY_WEIGHT * self.arrays["v"]])
        return int(np.argmin(np.sum((keys - self._key(q, v)) ** 2, axis=1)))

    def profile(self, i: int, s: float) -> FloatArray:
        """Knots of the family of library state i at scale s."""
        a = self.arrays
        return s * a["u_plus"][i] if s >= 0 else -s * a["u_minus"][i]

    def scale_for(self, i: int, change_deg: float) -> tuple[float, float]:
        """(s, tabulated change [deg]) of library state i for a requested change.

        Raises:
            UnreachableTargetError: The request is outside what state i reaches (range printed).
        """
        a = self.arrays
        ok = a["feasible"][i] > 0
        s, ch = a["scales"][ok], a["change"][i][ok]
        zero = int(np.argmin(np.abs(s)))
        # the monotone branch through s = 0 on each side
        hi = zero
        while hi + 1 < len(s) and ch[hi + 1] > ch[hi]:
            hi += 1
        lo = zero
        while lo - 1 >= 0 and ch[lo - 1] < ch[lo]:
            lo -= 1
        lo_deg, hi_deg = float(ch[lo]), float(ch[hi])
        lib_lo, lib_hi = self.range_deg
        if not (lo_deg <= change_deg <= hi_deg):
            raise UnreachableTargetError(
                f"a change of {change_deg:.2f} deg is outside the floor library's measured range "
                f"[{lib_lo:.2f}, {lib_hi:.2f}] deg (nearest state: [{lo_deg:.2f}, {hi_deg:.2f}])",
                closest=min(max(change_deg, lo_deg), hi_deg),
                range_deg=(lib_lo, lib_hi),
            )
        sc = float(np.interp(change_deg, ch[lo : hi + 1], s[lo : hi + 1]))
        return sc, change_deg

    def decide(self, q: FloatArray, v: FloatArray, change_deg: float) -> FloorDecision:
        """The online decision: nearest state, then the scale for the request (no rollout)."""
        import time

        t0 = time.perf_counter()
        i = self.nearest(q, v)
        s, pred = self.scale_for(i, change_deg)
        knots = self.profile(i, s)
        return FloorDecision(i, s, knots, pred, time.perf_counter() - t0)

    def refine(
        self, fr: FloorRollouts, decision: FloorDecision, change_deg: float, steps: int = 2
    ) -> tuple[FloorDecision, float, int]:
        """Secant steps on the scale with rollouts from the actual state.

        Returns:
            (decision, achieved change [deg], rollouts).
        """
        i, s = decision.index, decision.scale
        target = fr.psi_default + math.radians(change_deg)

        def err(sc: float) -> float:
            b = fr.run(self.profile(i, sc)[None])
            return math.degrees(float(np.angle(np.exp(1j * (b.psi[0] - target)))))

        e, n = err(s), 1
        s_prev, e_prev = 0.0, -change_deg  # the default fall: s = 0, change 0
        for _ in range(steps):
            if abs(e) < 0.05 or e == e_prev:
                break
            s_new = float(np.clip(s - e * (s - s_prev) / (e - e_prev), -1.0, 1.0))
            s_prev, e_prev = s, e
            s, e = s_new, err(s_new)
            n += 1
        out = FloorDecision(i, s, self.profile(i, s), decision.predicted_change_deg,
                            decision.decide_s)  # fmt: skip
        return out, change_deg + e, n


def sample_states(q0: FloatArray, v0: FloatArray, passive: NDArray[np.int_], n: int,
                  rng_seed: int) -> tuple[FloatArray, FloatArray]:  # fmt: skip
    """Detection states around (q0, v0): the first is (q0, v0), the others in :data:`STATE_BOX`."""
    rng = np.random.default_rng(rng_seed)
    Q = np.tile(np.asarray(q0, float), (n, 1))
    V = np.tile(np.asarray(v0, float), (n, 1))
    for j, idx in enumerate(passive):
        half = STATE_BOX["alpha"] if j == 0 else STATE_BOX["angle"]
        Q[1:, idx] += rng.uniform(-half, half, n - 1)
        V[1:, idx] += rng.uniform(-STATE_BOX["rate"], STATE_BOX["rate"], n - 1)
    return Q, V


def build_floor_library(
    cm: ContactModel,
    q0: FloatArray,
    v0: FloatArray,
    *,
    states: int = 8,
    knots: int = 4,
    population: int = 48,
    iterations: int = 8,
    rng_seed: int = 0,
    nthread: int = 2,
) -> FloorLibrary:
    """Build the floor library (see the module docstring).

    Args:
        cm: Contact model (every body pushes).
        q0: Centre of the sampled detection states, configuration (robot coordinates) [rad].
        v0: Its velocity [rad/s].
        states: Detection states.
        knots: Knots per active joint.
        population: CEM profiles per iteration.
        iterations: CEM iterations per extreme (population × iterations rollouts).
        rng_seed: Seed of the sampled states and of the CEM.
        nthread: Threads of ``mujoco.rollout``.
    """
    r = cm.robot
    Q, V = sample_states(q0, v0, r.passive_idx, states, rng_seed)
    na = len(r.active_idx)
    out: dict[str, list[Any]] = {k: [] for k in MEMBERS if k != "scales"}
    rollouts = 0
    for i in range(states):
        fr = FloorRollouts(cm, Q[i], V[i], knots=knots, nthread=nthread)
        ext = [cem_search(fr, ("extreme", side), population=population, iterations=iterations,
                          sigma=0.3, rng_seed=rng_seed + 7 * i + side)  # fmt: skip
               for side in (1, -1)]  # fmt: skip
        fam = np.array([s * ext[0].knots if s >= 0 else -s * ext[1].knots for s in SCALES])
        b = fr.run(fam)
        rollouts += sum(e.rollouts for e in ext) + len(SCALES) + 2
        change = np.degrees(np.angle(np.exp(1j * (b.psi - fr.psi_default))))
        out["q"].append(Q[i])
        out["v"].append(V[i])
        out["u_plus"].append(ext[0].knots.reshape(na, knots))
        out["u_minus"].append(ext[1].knots.reshape(na, knots))
        out["change"].append(np.nan_to_num(change))
        out["feasible"].append(((b.violation == 0) & np.isfinite(b.psi)).astype(float))
        out["psi_default"].append(fr.psi_default)
        out["t_default"].append(fr.t_default)
        out["torque_scale"].append(fr.torque_scale)
    arrays = {k: np.asarray(v, float) for k, v in out.items()}
    arrays["scales"] = SCALES.copy()
    meta = {"robot": r.name, "friction": cm.friction, "timestep": float(cm.model.opt.timestep),
            "knots": knots, "states": states, "population": population,
            "iterations": iterations, "rng_seed": rng_seed, "rollouts": rollouts}  # fmt: skip
    return FloorLibrary(arrays, meta)


def _digest(arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> str:
    h = hashlib.sha256(json.dumps({k: v for k, v in meta.items() if k != "sha256"},
                                  sort_keys=True).encode())  # fmt: skip
    for k in MEMBERS:
        a = np.ascontiguousarray(arrays[k], dtype="<f8")
        h.update(f"\0{k}{a.shape}\0".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_floor_library(path: Path, lib: FloorLibrary) -> None:
    """Write a floor library file atomically (arrays, metadata with its SHA-256)."""
    meta = dict(lib.meta, format="impctl-floor-library-1")
    meta["sha256"] = _digest(lib.arrays, meta)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        np.savez_compressed(fh, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8),
                            **{k: np.asarray(lib.arrays[k], "<f8") for k in MEMBERS})  # type: ignore[arg-type]  # fmt: skip
    tmp.replace(path)


def read_floor_library(path: Path, *, max_bytes: int = MAX_BYTES) -> FloorLibrary:
    """Read and verify a floor library file.

    Raises:
        LibraryError: Not a floor library, damaged, edited, oversized or non-finite.
    """
    try:
        with zipfile.ZipFile(path) as z:
            names = {i.filename: i for i in z.infolist()}
            want = {f"{k}.npy" for k in (*MEMBERS, "meta")}
            if set(names) != want:
                raise LibraryError(f"{path} is not an impctl floor library (members differ)")
            if sum(i.file_size for i in names.values()) > max_bytes:
                raise LibraryError(f"{path}: larger than the cap of {max_bytes} bytes")
        with np.load(path, allow_pickle=False) as f:
            arrays = {k: np.asarray(f[k]) for k in MEMBERS}
            meta = json.loads(bytes(f["meta"]).decode())
    except LibraryError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise LibraryError(f"{path} is not a readable impctl floor library ({exc})") from exc
    fmt_ok = meta.get("format") == "impctl-floor-library-1"
    if not fmt_ok or meta.get("sha256") != _digest(arrays, meta):
        raise LibraryError(f"{path}: the floor library's hash does not match (damaged or edited)")
    if not all(np.all(np.isfinite(a)) for a in arrays.values()):
        raise LibraryError(f"{path}: the floor library holds non-finite numbers")
    return FloorLibrary(arrays, meta)
