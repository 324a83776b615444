"""Step B of the safe-fall algorithm (Sec. 5.4) and impctl's shooting correction.

Over 400 lines: the planner's construction (the library's sheets, trees and planes) and its
answers (the look-up with Eq. 5.16, the shot, the shooting correction) share its precomputed
state; its records are :mod:`~impctl.safe_fall.point_foot.records`, its sheets in
:mod:`~impctl.safe_fall.point_foot.lookup`.

B.1  nearest library state Q̂_B to the current Q_A. Two metrics:

     * ``metric="seed"`` — Eq. (5.15), sᵢ = ‖W (Q_A − Q_Bᵢ)‖₂ with W = diag(1 [per rad] for
       angles, τ [s] for velocities) (the seed leaves the scaling open; τ = 0.05 s weighs
       1 rad/s like 0.05 rad). It compares the *pre*-impulse velocities at A with the
       *post*-impulse ones at B, i.e. it penalises exactly what the first impulse set is meant
       to change, so with large impulses every query is far from the library;
     * ``metric="invariant"`` (impctl's default) — the same norm on what an impulse cannot
       change (Eqs. 5.6–5.9): the angles q and the *locked-equivalent passive velocity*
       u_p = v_p + M̂₁⁻¹(q) M̂₂(q) v_a, the passive velocity the body would have if the active
       joints were braked. An impulse leaves (q, u_p) unchanged, so if Q_A and a library state
       share (q, u_p), Eq. (5.16) lands exactly on it.

     A KD-tree (scipy cKDTree, optionally approximate) makes the look-up O(log N).
B.2  first impulse set, Eq. (5.16): v_a⁺ = v_a,A − M̂₂^#(q_A) M̂₁(q_A)(v̂_p,B − v_p,A);
B.3  free fall to φ̄_C;  B.4  brake the active joints and hold them locked to the floor.

**Beyond the seed** — :meth:`SafeFallPlanner.refine`: Remark 5.4.3 notes that B.1–B.2 cannot
land exactly on the target. impctl closes the gap by Newton iterations of forward shooting on
the active velocities after the first impulse set, v_a⁺ ↦ ψ_E(v_a⁺), warm-started by the
library's answer; each step is the minimum-norm Newton step −F ∇ψ/‖∇ψ‖² (n_a unknowns, one
equation) with a finite-difference gradient and backtracking on |ψ_E − ψ*|: the shooting step
of :mod:`~impctl.safe_fall.point_foot.shooting`, which the within-limits SQP iterates too.
:meth:`SafeFallPlanner.refine_best` runs it from the library's answer and from "no impulse"
and keeps the landing solution with the smaller active velocity jump. It either lands within
``tol_deg`` or reports the closest direction it reached.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import lapack
from scipy.spatial import cKDTree

from impctl.angles import wrap_angle
from impctl.errors import LibraryError, StateError, UnreachableTargetError
from impctl.impulse import (
    jump_from_active_velocities,
    jump_from_passive_velocities,
    locked_equivalent_velocity,
    partition,
)
from impctl.safe_fall.point_foot.flow import FallFlow
from impctl.safe_fall.point_foot.kdtree import COMPILED_INDEX_MIN_STATES, compiled_index_available
from impctl.safe_fall.point_foot.lookup import (
    DEFAULT_NEIGHBOURS,
    MEDIAN_PLANES,
    PROJECTIONS,
    LocalPlanes,
    Sheet,
    fit_local_planes,
    invariant_features,
    stored_planes,
)
from impctl.safe_fall.point_foot.records import Decision, Shot
from impctl.safe_fall.point_foot.settings import SafeFallSettings, settings_for
from impctl.safe_fall.point_foot.shooting import fd_jacobian, newton_step, shooting_iterations

if TYPE_CHECKING:
    from impctl.robot import Robot

__all__ = ["SafeFallPlanner", "Shot", "Decision", "attach_planes"]

FloatArray = NDArray[np.float64]


def _as_slice(idx: NDArray[np.int_]) -> slice | NDArray[np.int_]:
    """``idx`` as a slice if it is a contiguous increasing range (same elements), else itself."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def _solve(a: FloatArray, b: FloatArray) -> FloatArray:
    """Solve a x = b by LAPACK's LU (dgesv, as ``np.linalg.solve``, at a fifth of its cost).

    Raises:
        numpy.linalg.LinAlgError: ``a`` is singular.
    """
    _, _, x, info = lapack.dgesv(a, b)
    if info != 0:
        raise np.linalg.LinAlgError("singular matrix")
    return x


def _use_compiled(index: str, n: int) -> bool:
    """Whether a direction of ``n`` states gets the compiled KD-tree."""
    if index == "compiled":
        return True
    return index == "auto" and n >= COMPILED_INDEX_MIN_STATES and compiled_index_available()


def attach_planes(robot: Robot, library, velocity_scale: float = 0.05, neighbours: int = 0) -> bool:
    """Fit the look-up's tangent planes of ``library`` and keep them in it (saved with it).

    Fitting is what makes a planner slow to start on a large library (about 0.2 s CPU for
    2,000 states, O(N)); a library that carries its planes starts without refitting.

    Args:
        robot: The robot the library was built for.
        library: The library (its ``planes`` are set, unless it already has some).
        velocity_scale: τ of the planner's distance [s].
        neighbours: Neighbours per fit (0: the planner's default).

    Returns:
        Whether the library now carries planes for these parameters (False for a library with
        too few states per direction for a fit).
    """
    k = neighbours or DEFAULT_NEIGHBOURS
    SafeFallPlanner(robot, library, velocity_scale=velocity_scale, neighbours=k)
    return stored_planes(library, velocity_scale, k, robot.nq + robot.nv) is not None


class SafeFallPlanner:
    """Online part of the safe-fall algorithm for one robot and (optionally) one library.

    Args:
        robot: The robot (same description the library was built from).
        library: A :class:`~impctl.safe_fall.library.offline.Library`, or None (shooting only).
        velocity_scale: τ of the distance (5.15) [s].
        settings: Safe-fall settings (default: from the robot's sidecar).
        approx_eps: KD-tree approximation: the state returned is within (1 + eps) of the
            nearest distance (0: exact). Queries far from the library are what make the exact
            search slow (measured in bench/bench_online.py); the shooting correction makes the
            exact choice moot.
        metric: "invariant" (default) or "seed" (Eq. 5.15), see the module docstring.
        lookup: "planes" (default: impctl's tangent-plane solve on the library,
            :mod:`~impctl.safe_fall.point_foot.lookup`, started from the nearest state) or "nearest"
            (the seed's Step B.1–B.2: nearest state and Eq. 5.16). A library with no more
            states per direction than the dimension of the fit answers with the seed's step.
        neighbours: Neighbours of each tangent-plane fit (``lookup="planes"``).
        projections: Plane projections per decision (``lookup="planes"``).
        median_planes: Each projection moves v_a by the median of the steps onto the planes
            of this many nearest states (:meth:`~impctl.safe_fall.point_foot.lookup.LocalPlanes.
            solve_median`); 1: the nearest state's plane alone (``lookup="planes"``). None:
            :data:`~impctl.safe_fall.point_foot.lookup.MEDIAN_PLANES` for a library built over a
            region of
            initial states, 1 otherwise (measured in bench/README.md: the median removes the
            bad-plane outliers of region libraries, whose directions hold many tight clusters
            of states, and is worse on a single-state library from the seed's state, max
            1.63° against 0.94°).
        index: KD-tree of the decision's queries: "scipy" (``cKDTree``), "compiled"
            (:class:`~impctl.safe_fall.point_foot.kdtree.CompiledKDTree`, needs Numba: the same
            search at
            about a twelfth of the call overhead, bench/bench_online.py) or "auto" (default:
            compiled for directions of at least
            :data:`~impctl.safe_fall.point_foot.kdtree.COMPILED_INDEX_MIN_STATES` states when Numba
            imports).
    """

    def __init__(
        self,
        robot: Robot,
        library=None,
        *,
        velocity_scale: float = 0.05,
        settings: SafeFallSettings | None = None,
        approx_eps: float = 1.0,
        metric: str = "invariant",
        lookup: str = "planes",
        neighbours: int = DEFAULT_NEIGHBOURS,
        projections: int = PROJECTIONS,
        median_planes: int | None = None,
        index: str = "auto",
    ) -> None:
        self.robot = robot
        self.settings = settings or settings_for(robot)
        self.flow = FallFlow(robot)
        self.library = library
        self.approx_eps = float(approx_eps)
        self._p = np.asarray(robot.passive_idx)
        self._a = np.asarray(robot.active_idx)
        self._pp = np.ix_(self._p, self._p)
        self._pa = np.ix_(self._p, self._a)
        # the decision's hot path indexes by slices where the blocks are contiguous (views,
        # not copies by fancy indexing)
        self._ps, self._as = _as_slice(self._p), _as_slice(self._a)
        n = robot.nv
        if metric not in ("invariant", "seed"):
            raise ValueError(f"metric must be 'invariant' or 'seed', got {metric!r}")
        if lookup not in ("planes", "nearest"):
            raise ValueError(f"lookup must be 'planes' or 'nearest', got {lookup!r}")
        if index not in ("auto", "scipy", "compiled"):
            raise ValueError(f"index must be 'auto', 'scipy' or 'compiled', got {index!r}")
        if index == "compiled" and not compiled_index_available():
            raise LibraryError("index='compiled' needs Numba (pip install numba); or index='scipy'")
        self.metric = metric
        self.lookup = lookup
        self.projections = int(projections)
        if median_planes is None:  # measured: helps region libraries, not single-state ones
            median_planes = MEDIAN_PLANES if library is not None and library.region else 1
        self.median_planes = int(median_planes)
        nk = n if metric == "seed" else len(self._p)
        self.weights = np.concatenate([np.ones(robot.nq), velocity_scale * np.ones(nk)])
        self.tree = None
        self._sheets: list[Sheet] = []
        self.psi_range: tuple[float, float] | None = None
        self._envelope = library.region if library is not None else None
        if library is not None:
            if len(library) == 0:
                raise LibraryError("the safe-fall library is empty")
            z = None
            if lookup == "planes" or metric == "invariant":
                z = invariant_features(robot, library.qB, library.vB)
            if metric == "invariant":  # (q, u_p): the same numbers as self.key, row by row
                keys = z[:, : robot.nq + len(self._p)] * self.weights  # type: ignore[index]
            else:
                keys = np.array([self.key(q, v) for q, v in zip(library.qB, library.vB)])
            self.tree = cKDTree(keys, balanced_tree=True, compact_nodes=True)
            psi = np.asarray(library.psiE, dtype=float)
            self._psi_centre = float(np.mean(psi))
            targets, which = np.unique(np.round(psi, 9), return_inverse=True)
            if len(targets) > 1:
                self.psi_range = (float(targets[0]), float(targets[-1]))
            stored = stored_planes(library, velocity_scale, neighbours, robot.nq + n)
            fitted: dict[str, FloatArray] = {}
            for j, t in enumerate(targets):
                rows = np.flatnonzero(which == j)
                tree = cKDTree(keys[rows]) if len(targets) > 1 else self.tree
                sheet = Sheet(float(t), rows, keys[rows], tree)
                # a sheet with too few states for a plane fit (fewer than the dimension)
                # answers with the seed's nearest-state step
                if lookup == "planes" and z is not None and len(rows) > z.shape[1] + 1:
                    d = z.shape[1]
                    scale = np.concatenate(
                        [np.ones(robot.nq), velocity_scale * np.ones(d - robot.nq)]
                    )
                    va = slice(d - len(self._a), d)
                    whole = len(targets) == 1  # rows = all, in order: arrays shared, not copied
                    if stored is not None:  # the library file's planes: no refit
                        c, nr, sv = (
                            stored[k] if whole else stored[k][rows]
                            for k in ("centre", "normals", "solve")
                        )
                        k_fit = min(neighbours, len(rows))
                        sheet.planes = LocalPlanes(z[rows], scale, c, nr, sv, va, k_fit)
                    else:
                        sheet.planes = fit_local_planes(z[rows], scale, va, neighbours)
                        for k, a in (
                            ("centre", sheet.planes.centre),
                            ("normals", sheet.planes.normals),
                            ("solve", sheet.planes.solve_va),
                        ):
                            if whole:
                                fitted[k] = a
                            else:
                                out = fitted.setdefault(k, np.empty((len(library), *a.shape[1:])))
                                out[rows] = a
                if _use_compiled(index, len(rows)):
                    sheet.compile_trees()
                elif sheet.planes is not None:
                    _ = sheet.planes.tree  # SciPy's, built now rather than on the first decision
                self._sheets.append(sheet)
            if stored is None and fitted and all(sh.planes is not None for sh in self._sheets):
                if library.planes is None:  # kept with the library (saved with it)
                    library.planes = {
                        **fitted,
                        "neighbours": int(neighbours),
                        "velocity_scale": float(velocity_scale),
                    }
        self.phi_A = math.radians(self.settings.phi_A_deg)
        self.phi_C = math.radians(self.settings.phi_C_deg)
        self.phi_E = math.radians(self.settings.phi_E_deg)

    # ------------------------------------------------------------ Step B.1-B.2
    def locked_equivalent_velocity(self, q: FloatArray, v: FloatArray, M=None) -> FloatArray:
        """u_p = v_p + M̂₁⁻¹ M̂₂ v_a: invariant under active impulses (Eqs. 5.8–5.9)."""
        M = self.robot.mass_matrix(q) if M is None else M
        return self._u_p(M[self._pp], M[self._pa], v)

    def _u_p(self, M1: FloatArray, M2: FloatArray, v: FloatArray) -> FloatArray:
        """u_p from the blocks (:func:`~impctl.impulse.locked_equivalent_velocity`)."""
        return locked_equivalent_velocity(M1, M2, v[self._p], v[self._a])

    def key(self, q: FloatArray, v: FloatArray, M=None) -> FloatArray:
        """The scaled point of a state in the look-up space of the chosen metric."""
        if self.metric == "seed":
            return np.concatenate([q, v]) * self.weights
        return np.concatenate([q, self.locked_equivalent_velocity(q, v, M)]) * self.weights

    def request(self, psi_target: float | None) -> float | None:
        """The request ψ* in the library's own branch of angles [rad] (None: the library's).

        Raises:
            LibraryError: The library was built for another direction, or does not cover it.
        """
        lib = self.library
        if lib is None:
            return psi_target
        if self.psi_range is None:
            t = self._sheets[0].psi
            if psi_target is not None and abs(wrap_angle(psi_target - t)) > 1e-9:
                raise LibraryError(
                    f"the library was built for psi = {math.degrees(t):.3f} deg, "
                    f"requested {math.degrees(psi_target):.3f} deg: build a range library "
                    "('impctl safe-fall plan ... --range LO HI') or one for this direction"
                )
            return t
        if psi_target is None:
            raise LibraryError("this library serves a range of directions: give the request")
        lo, hi = self.psi_range
        x = self._psi_centre + wrap_angle(psi_target - self._psi_centre)
        if not lo - 1e-9 <= x <= hi + 1e-9:
            raise LibraryError(
                f"requested psi = {math.degrees(psi_target):.3f} deg is outside the directions "
                f"the library covers, [{math.degrees(lo):.3f}, {math.degrees(hi):.3f}] deg"
            )
        return x

    def _bracket(self, psi_req: float | None) -> list[tuple[Sheet, float]]:
        """The sheets (one per built direction) around the request, with blending weights."""
        sh = self._sheets
        if len(sh) == 1 or psi_req is None:
            return [(sh[0], 1.0)]
        ts = [x.psi for x in sh]
        j = int(np.searchsorted(ts, psi_req))
        if j <= 0:
            return [(sh[0], 1.0)]
        if j >= len(sh):
            return [(sh[-1], 1.0)]
        t = (psi_req - ts[j - 1]) / (ts[j] - ts[j - 1])
        return [(sh[j - 1], 1.0 - t), (sh[j], t)]

    def decide(self, q: FloatArray, v: FloatArray, psi_target: float | None = None) -> Decision:
        """First impulse set at A: the seed's B.1–B.2 or impctl's tangent-plane look-up.

        ``lookup="nearest"``: nearest library state (Eq. 5.15, in the chosen metric) and
        Eq. (5.16). ``lookup="planes"``: the same nearest state starts the tangent-plane solve
        of :mod:`~impctl.safe_fall.point_foot.lookup`; either way the jump keeps the passive
        momentum
        (Eq. 5.11) exactly.

        Args:
            q: Configuration at A.
            v: Velocity at A (before the set).
            psi_target: Requested direction ψ* [rad]; needed for a range library, optional
                (and checked) for a library of one direction.

        Raises:
            LibraryError: No library, or the request is not one the library serves.
        """
        if self.tree is None:
            raise LibraryError("no library: build one with 'impctl safe-fall plan' or use refine")
        t0 = time.perf_counter()
        psi_req = self.request(psi_target)
        p, a = self._p, self._a
        M = self.robot.mass_matrix(q)
        sheets = self._bracket(psi_req)
        if all(sh.planes is not None for sh, _ in sheets):
            return self._decide_planes(q, v, M, sheets, t0)
        M1 = M[self._pp]
        M2 = M[self._pa]
        u = self._u_p(M1, M2, v)
        key = np.concatenate([q, v if self.metric == "seed" else u]) * self.weights
        in_envelope = self._envelope is None or self._envelope.contains_at_A(np.concatenate([q, u]))
        # the seed's step: the nearest state of the sheet closest to the request
        sheet = max(sheets, key=lambda sw: sw[1])[0]
        dist, idx, in_region = sheet.nearest(key, self.approx_eps, bounded=False)
        vBp = self.library.vB[idx][p]
        rhs = M1 @ (vBp - v[p])
        v_plus: FloatArray | None = None
        if M2.shape[0] == M2.shape[1]:
            # Eq. (5.16) with M̂₂ square and invertible: M̂₂^# = M̂₂⁻¹; accepted only if the
            # solve is accurate (otherwise the SVD path below handles a singular M̂₂)
            try:
                dva = -np.linalg.solve(M2, rhs)
                if np.all(np.isfinite(dva)) and np.linalg.norm(M2 @ dva + rhs) <= 1e-9 * (
                    1.0 + np.linalg.norm(rhs)
                ):
                    v_plus = v.copy()
                    v_plus[a] += dva
                    v_plus[p] += np.linalg.solve(M1, -M2 @ dva)
            except np.linalg.LinAlgError:
                v_plus = None
        if v_plus is None:  # general case: pseudo-inverse with the reported residual
            pj = jump_from_passive_velocities(partition(M, p, a), v, vBp)
            v_plus, residual = pj.v_plus, pj.residual
        else:
            residual = float(np.linalg.norm(v_plus[p] - vBp))
        us = (time.perf_counter() - t0) * 1e6
        return Decision(
            v_plus,
            idx,
            float(dist),
            residual,
            us,
            in_region=in_region and in_envelope,
            lookup="nearest",
        )

    def _decide_planes(
        self, q: FloatArray, v: FloatArray, M: FloatArray, sheets: list, t0: float
    ) -> Decision:
        """The tangent-plane solve on each bracketing sheet, blended linearly in the request.

        The hot path of :meth:`decide`: the blocks of M by slices, the two solves with M̂₁ by
        LAPACK directly (the same LU as ``np.linalg.solve``: the answer is bit-identical to
        the general path's, at about 18 µs less per decision (bench_online.py)).
        """
        ps, as_ = self._ps, self._as
        M1 = M[ps, ps] if isinstance(ps, slice) else M[self._pp]
        M2 = M[ps, as_] if isinstance(ps, slice) and isinstance(as_, slice) else M[self._pa]
        vp_, va_ = v[ps], v[as_]
        u = locked_equivalent_velocity(M1, M2, vp_, va_)  # u_p, Eqs. (5.8)–(5.9)
        key = np.concatenate([q, v if self.metric == "seed" else u]) * self.weights
        in_envelope = self._envelope is None or self._envelope.contains_at_A(np.concatenate([q, u]))
        vB = self.library.vB  # type: ignore[union-attr]
        va = np.zeros(len(self._a))
        dist, idx = math.inf, -1
        in_region = True
        eps = self.approx_eps
        for sheet, weight in sheets:
            d_j, i_j, inside = sheet.nearest(key, eps)
            x0 = np.concatenate([q, u, vB[i_j, as_]])
            n_proj = self.projections if inside else 1
            if self.median_planes > 1:  # robust to one bad plane (lookup.solve_median)
                x, _ = sheet.planes.solve_median(  # type: ignore[union-attr]
                    x0, n_proj, self.median_planes, eps=eps
                )
            else:
                x, _ = sheet.planes.solve(  # type: ignore[union-attr]
                    x0, int(sheet.local[i_j]), n_proj, eps=eps
                )
            in_region = in_region and inside
            if weight == 1.0:
                va = x[len(x) - len(va) :]
            else:
                va += weight * x[len(x) - len(va) :]
            if d_j < dist:
                dist, idx = d_j, i_j
        vp = np.empty_like(v)
        vp[as_] = va
        vp[ps] = u - _solve(M1, M2 @ va)  # Eq. (5.11): M̂₁v_p + M̂₂v_a kept
        r = M1 @ (vp[ps] - vp_) + M2 @ (va - va_)
        residual = math.sqrt(float(r @ r))
        us = (time.perf_counter() - t0) * 1e6
        return Decision(
            vp, idx, float(dist), residual, us, in_region=in_region and in_envelope, lookup="planes"
        )

    # ------------------------------------------------------------ Steps B.3-B.4 as a shot
    def shoot(self, q_A: FloatArray, v_plus: FloatArray) -> Shot:
        """Free fall to φ̄_C, brake, locked to φ̄_E; returns the landing direction."""
        s = self.settings
        c = self.flow.to_phi(q_A, v_plus, self.phi_C, t_max=s.t_max)
        if c is None:
            return Shot(float("nan"))
        part = partition(self.robot.mass_matrix(c.q), self.robot.passive_idx, self.robot.active_idx)
        vD = jump_from_active_velocities(part, c.v, np.zeros(self.robot.na))
        e = self.flow.to_phi(c.q, vD, self.phi_E, locked=True, t_max=s.t_max)
        if e is None:
            return Shot(float("nan"), c.q, c.v, vD, t_C=c.dt)
        return Shot(self.flow.psi(e.q), c.q, c.v, vD, e.q, e.v, c.dt, c.dt + e.dt)

    def refine(
        self,
        q_A: FloatArray,
        v_A: FloatArray,
        psi_target: float,
        v_plus0: FloatArray | None = None,
        *,
        tol_deg: float = 0.05,
        max_iter: int = 12,
        fd_step: float = 1e-4,
    ) -> tuple[FloatArray, Shot, int, list[float]]:
        """Newton shooting on v_a⁺ so that ψ_E = ψ* (see the module docstring).

        Args:
            q_A: Configuration at A.
            v_A: Velocity at A before the first impulse set.
            psi_target: ψ* [rad].
            v_plus0: Warm start (e.g. the library's decision); default: no impulse.
            tol_deg: Stop when |ψ_E − ψ*| < tol_deg.
            max_iter: Newton iterations.
            fd_step: Finite-difference step on v_a⁺ [rad/s].

        Returns:
            (v_plus, shot, iterations, history of ψ_E in degrees).

        Raises:
            UnreachableTargetError: No iterate lands within tol_deg (``closest`` attached, deg).
        """
        r = self.robot
        a = r.active_idx
        part = partition(r.mass_matrix(q_A), r.passive_idx, a)
        x = np.array(v_A[a] if v_plus0 is None else v_plus0[a], dtype=float)
        shots: dict[bytes, Shot] = {}

        def evaluate(xa: FloatArray) -> FloatArray | None:
            shot = self.shoot(q_A, jump_from_active_velocities(part, v_A, xa))
            shots[np.asarray(xa, float).tobytes()] = shot
            return np.array([shot.psi_E]) if shot.ok else None

        y = evaluate(x)
        if y is None:
            x = np.array(v_A[a], dtype=float)
            y = evaluate(x)
        if y is None:
            raise UnreachableTargetError(
                f"{r.name} does not reach the floor (phi_E) from this state", closest=None
            )
        # the shooting step without limits: the Newton step, merit |ψ_E − ψ*|
        x, y, it, hist = shooting_iterations(
            evaluate,
            x,
            y,
            psi_target,
            tol_deg=tol_deg,
            max_iter=max_iter,
            jacobian=lambda xx, yy: fd_jacobian(evaluate, xx, yy, fd_step),
            step=lambda xx, yy, J, F: newton_step(J[0], F),
            merit=lambda xx, yy: abs(wrap_angle(yy[0] - psi_target)),
        )
        best = shots[x.tobytes()]
        if abs(math.degrees(wrap_angle(best.psi_E - psi_target))) >= tol_deg:
            raise UnreachableTargetError(
                f"fall direction {math.degrees(psi_target):.2f} deg not reached: the closest "
                f"found is {math.degrees(best.psi_E):.2f} deg after {it} Newton iterations",
                closest=math.degrees(best.psi_E),
            )
        return jump_from_active_velocities(part, v_A, x), best, it, hist

    def refine_best(
        self, q_A: FloatArray, v_A: FloatArray, psi_target: float, v_plus0: FloatArray | None
    ) -> tuple[FloatArray, Shot, int, list[float]]:
        """:meth:`refine` from ``v_plus0`` and from no impulse; keep the smaller active jump.

        Raises:
            UnreachableTargetError: Neither start lands (closest direction attached).
        """
        a = self.robot.active_idx
        found = []
        closest: list[float] = []
        for start in ([v_plus0] if v_plus0 is not None else []) + [None]:
            try:
                found.append(self.refine(q_A, v_A, psi_target, start))
            except UnreachableTargetError as exc:
                if exc.closest is not None:
                    closest.append(exc.closest)
        if not found:
            best = min(
                closest, key=lambda c: abs(wrap_angle(math.radians(c) - psi_target)), default=None
            )
            raise UnreachableTargetError(
                f"fall direction {math.degrees(psi_target):.2f} deg not reached"
                + (f"; the closest found is {best:.2f} deg" if best is not None else ""),
                closest=best,
            )
        return min(found, key=lambda r: float(np.linalg.norm(r[0][a] - v_A[a])))

    def check_state(self, q: FloatArray, v: FloatArray) -> None:
        """Raise StateError for a non-finite or wrong-length state."""
        try:
            self.robot.check_state(q, v)
        except StateError:
            raise
