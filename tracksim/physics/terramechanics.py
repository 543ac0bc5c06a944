"""Deformable soil: Bekker–Wong pressure–sinkage on a height grid, repetitive loading, slip-sinkage.

What it models (independent of MuJoCo; :mod:`tracksim.physics.mujoco_plant` feeds it pad loads and writes its
depths into the heightfield):

* **Pressure–sinkage** (Bekker 1956; Wong, *Theory of Ground Vehicles*, eq. 2.46): on virgin soil under a plate of
  width b, p = (k_c/b + k_φ) zⁿ, so a track at mean ground pressure p sinks z₀ = (p/(k_c/b + k_φ))^{1/n}.
  Deformation is plastic: the soil only compacts, so the largest sinkage z_u ever reached stays in the grid (ruts).
* **Repetitive loading** (Wong, Harrison and Garber's unloading–reloading model, Wong, *Theory of Ground Vehicles*
  §2.4 / *Terramechanics and Off-Road Vehicle Engineering* ch. 2): after loading to (z_u, p_u) the soil unloads and
  reloads along a straight line p = p_u − k_u (z_u − z) with k_u = k₀ + A_u z_u; past z_u it follows the virgin
  curve again. Unloaded, the surface springs back to z_u − p_u/k_u. Where that line would lie above the secant
  p = p_u z/z_u (small sinkage with k₀ = 0: a full rebound and a pressure jump at zero sinkage), k_u is raised to
  the secant's slope p_u/z_u, so the soil rebounds at most to the undisturbed surface and the reload path stays
  at or below the virgin curve for n ≤ 1. A second pass at the same pressure therefore
  only re-compresses the elastic rebound and meets far less compaction resistance than the first.
* **Compaction resistance** (Bekker): the work of compacting the soil per unit of travel. For one track of width b
  on virgin soil, R_c = b ∫₀^{z₀} p dz = b (k_c/b + k_φ) z₀^{n+1}/(n + 1). Here each contact footprint (one pad's
  share of the track, ``length × width``) pays the work per unit area of bringing the soil just ahead of it down to
  the depth under it, times its width: summed over a track the terms telescope to b·∫p dz from the undisturbed
  depth to the final rut depth, i.e. Bekker's R_c on fresh soil and the reload work on an old rut.
* **Slip-sinkage** (Lyasko, "Slip sinkage effect in soil–vehicle mechanics", *J. Terramechanics* 47(1), 2010):
  a slipping track sinks deeper than a rolling one, z = K_s(i) z₀ with K_s(i) = (1 + i)/(1 − 0.5 i) for slip
  i ∈ [0, 1] (K_s = 1 at no slip, 2 at 50 %, 4 for a track spinning in place) [transcribed from memory of the
  paper; not re-checked against the original]. It is applied as a softer virgin curve,
  p = (k_c/b + k_φ)(z/K_s)ⁿ, so the extra sinkage of a spinning track is also plastic and costs compaction work.
* Sinkage develops with a first-order lag of ``lag_s`` and at most ``max_rate_mps`` (rate-limited so that the
  normal forces do not jump: a plastic soil keeps the sinkage of any momentary overload, such
  as the vehicle's own fall into a suddenly deeper rut); it does not change the final sinkage at rest nor, as
  long as a rut forms within the contact length, the compaction resistance (the telescoping sum only sees the
  final depth). The rate limit (0.5 m/s) must still let soil reach its sinkage within the front station's
  footprint: otherwise the front station rides on soil still sinking, carries more than its share and digs the
  rut deeper than the mean pressure would (0.1 m/s: loose sand at 1 m/s, 9 cm, front station 1.28× the mean load,
  compaction resistance +20 % over Bekker's). Rebound on unloading is immediate.

Two implementations of the grid update: the numpy one here, the reference, and a compiled kernel
(``_terramechanics_kernel.c``: the same arithmetic in one loop over each footprint's bounding box instead of about a
hundred numpy calls per update), which runs by default where it is built (``pip install`` builds it; the environment
variable ``TRACKSIM_SOIL_KERNEL=numpy`` or a grid's ``kernel`` argument choose the reference; :attr:`SoilGrid.kernel`
says which runs). They agree to rounding (numpy's SIMD pow is not the C library's), which tests/test_deformable_soil.py
checks on every update of multi-pass drives.

Bulldozing (soil pushed ahead of a deep-sinking track) is not modelled: Bekker's bulldozing formula is for blades and
wheels whose sinkage is comparable to their width, and no validated track model was at hand.

Grid: the soil state lives on the heightfield's vertices (row → y, column → x, as in :class:`~.terrain.Terrain`).
A vertex belongs to a footprint when its position, in the footprint's frame (s along the track heading, w across
it), satisfies −length/2 ≤ s < length/2 and |w| ≤ width/2; the half-open interval along s makes footprints that
tile a track (station pitch = footprint length) share no vertex.
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Annotated

import numpy as np
import numpy.typing as npt

from tracksim_controllers.params import Within, check_parameters

try:
    from tracksim.physics import _terramechanics_kernel
except ImportError:          # not built (an install without a C compiler): the numpy reference runs
    _terramechanics_kernel = None  # type: ignore[assignment]

if TYPE_CHECKING:
    from tracksim.physics.terrain.grid import Terrain

FloatArray = npt.NDArray[np.float64]

#: Largest slip the slip-sinkage factor accepts (K_s(1) = 4).
MAX_SLIP = 1.0
#: The grid update's implementations (:class:`SoilGrid` ``kernel``).
KERNELS = ("compiled", "numpy")
#: The one that runs unless a grid is told otherwise: ``TRACKSIM_SOIL_KERNEL`` if set, else the compiled kernel where it
#: is built.
DEFAULT_KERNEL = os.environ.get("TRACKSIM_SOIL_KERNEL") or (
    "compiled" if _terramechanics_kernel is not None else "numpy")
#: Sets of footprints in contact whose candidate vertices a grid keeps (:meth:`SoilGrid._candidates`).
_CANDIDATE_CACHE_SIZE = 64
#: Sinkage lag [s] (at least) and sinkage rate [m/s] (at most) of the settle phase
#: (:meth:`DeformableTerrain.begin_settle`): a vehicle put down on the soil sinks quasi-statically at its static
#: load; soil dropping away faster lets it fall and overload the pads when it lands, which plastic soil would keep
#: (8–10 % too deep on sand).
SETTLE_LAG_S = 0.2
SETTLE_MAX_RATE_MPS = 0.1


@dataclass(frozen=True)
class BekkerSoil:
    """Bekker–Wong parameters of one soft soil (SI units).

    Attributes:
        n: Sinkage exponent n [-].
        k_c: Cohesive modulus k_c [Pa/m^(n−1)] (tabulated kN/m^(n+1) × 1e3).
        k_phi: Frictional modulus k_φ [Pa/m^n] (tabulated kN/m^(n+2) × 1e3).
        unload_k0: Unloading–reloading stiffness at zero sinkage k₀ [Pa/m].
        unload_au: Growth of the unloading–reloading stiffness with sinkage A_u [Pa/m²].
    """

    n: Annotated[float, Within("[0.05, 3]")]
    k_c: Annotated[float, Within("[-1e9, 1e9] Pa/m^(n−1)")]
    k_phi: Annotated[float, Within("[0, 1e10] Pa/m^n")]
    unload_k0: Annotated[float, Within("[0, 1e12] Pa/m")] = 0.0
    unload_au: Annotated[float, Within("[0, 1e14] Pa/m²")] = 5.03e8

    def __post_init__(self) -> None:
        # constructed in code (the material registry, tests), not from a validated file: check the declared ranges
        check_parameters(self)
        if self.unload_k0 == 0.0 and self.unload_au == 0.0:
            raise ValueError("BekkerSoil: unload_k0 and unload_au cannot both be 0 (no unloading stiffness)")

    def modulus(self, width_m: float) -> float:
        """k = k_c/b + k_φ [Pa/m^n] for a plate (track) of width b [m]."""
        k = self.k_c / width_m + self.k_phi
        if not k > 0.0:
            raise ValueError(f"k_c/b + k_phi = {k!r} must be > 0 (width {width_m} m)")
        return k


def slip_sinkage_factor(slip: npt.ArrayLike) -> FloatArray:
    """Lyasko's slip-sinkage factor K_s(i) = (1 + i)/(1 − 0.5 i) [-], slip clipped to [0, 1]."""
    i = np.minimum(np.maximum(np.asarray(slip, dtype=float), 0.0), MAX_SLIP)
    return (1.0 + i) / (1.0 - 0.5 * i)


def static_sinkage_m(pressure_pa: npt.ArrayLike, soil: BekkerSoil, width_m: float,
                     slip: npt.ArrayLike = 0.0) -> FloatArray:
    """Plastic sinkage on virgin soil, z = K_s(i) (p/k)^{1/n} [m] (p ≤ 0 gives 0)."""
    p = np.maximum(np.asarray(pressure_pa, dtype=float), 0.0)
    return slip_sinkage_factor(slip) * (p / soil.modulus(width_m)) ** (1.0 / soil.n)


def virgin_pressure_pa(depth_m: npt.ArrayLike, soil: BekkerSoil, width_m: float,
                       slip_factor: npt.ArrayLike = 1.0) -> FloatArray:
    """Pressure on the virgin curve at a sinkage, p = k (z/K_s)ⁿ [Pa]."""
    z = np.maximum(np.asarray(depth_m, dtype=float), 0.0)
    return soil.modulus(width_m) * (z / np.asarray(slip_factor, dtype=float)) ** soil.n


def unload_stiffness(z_u_m: npt.ArrayLike, p_u_pa: npt.ArrayLike, soil: BekkerSoil) -> FloatArray:
    """Unloading–reloading slope k_u = max(k₀ + A_u z_u, p_u/z_u) [Pa/m] (module docstring)."""
    return _unload_k(np.asarray(z_u_m, dtype=float), np.asarray(p_u_pa, dtype=float), soil.unload_k0,
                     soil.unload_au)


def rebound_depth_m(z_u_m: npt.ArrayLike, p_u_pa: npt.ArrayLike, soil: BekkerSoil) -> FloatArray:
    """Depth of the unloaded surface after loading to (z_u, p_u): z_u − p_u/k_u ≥ 0 [m]."""
    z_u, p_u = np.asarray(z_u_m, dtype=float), np.asarray(p_u_pa, dtype=float)
    return _rebound(z_u, p_u, unload_stiffness(z_u, p_u, soil))


def compaction_work_per_area(depth_from_m: npt.ArrayLike, depth_to_m: npt.ArrayLike, z_u_m: npt.ArrayLike,
                             p_u_pa: npt.ArrayLike, soil: BekkerSoil, width_m: float,
                             slip_factor: npt.ArrayLike = 1.0) -> FloatArray:
    """∫ p dz [J/m²] to push the surface from one depth down to a deeper one, for soil loaded before to (z_u, p_u).

    Reloading line up to z_u (p = p_u − k_u (z_u − z), never negative), virgin curve p = k (z/K_s)ⁿ beyond. Zero if
    the surface does not go down.
    """
    d0, d1, z_u, p_u, ks = np.broadcast_arrays(*(np.asarray(v, dtype=float) for v in
                                                 (depth_from_m, depth_to_m, z_u_m, p_u_pa, slip_factor)))
    return _work_per_area(d0, d1, z_u, p_u, unload_stiffness(z_u, p_u, soil), np.full(d0.shape, soil.modulus(width_m)),
                          np.full(d0.shape, soil.n), ks)


def compaction_resistance_n(load_n: npt.ArrayLike, soil: BekkerSoil, width_m: float, length_m: float) -> FloatArray:
    """Bekker's compaction resistance of one track on virgin soil [N]: R_c = b k z₀^{n+1}/(n + 1), z₀ at p = W/(bL)."""
    z0 = static_sinkage_m(np.asarray(load_n, dtype=float) / (width_m * length_m), soil, width_m)
    return width_m * soil.modulus(width_m) * z0 ** (soil.n + 1.0) / (soil.n + 1.0)


@dataclass(frozen=True)
class PressResult:
    """What one :meth:`SoilGrid.press` call did, per footprint.

    Attributes:
        depth_m: Mean surface depth under each footprint after the update [m] (its sinkage).
        resistance_n: Compaction resistance of each footprint [N] (≥ 0; width × work per area of bringing the soil
            just ahead of it, in its direction of motion, down to its depth).
        work_j: Compaction work done under the footprints in this call [J].
        changed_box: Vertex rows and columns (row0, row1, col0, col1), inclusive, of the box around every vertex whose
            depth changed (lowered, reloaded or sprung back); None if none did.
    """

    depth_m: FloatArray
    resistance_n: FloatArray
    work_j: float
    changed_box: tuple[int, int, int, int] | None


class SoilGrid:
    """Plastic soil state on a regular vertex grid (module docstring).

    Args:
        shape: (nrow, ncol) vertices; row → y, column → x.
        origin_xy_m: World (x, y) of vertex (0, 0) [m].
        cell_m: Vertex spacing (dx, dy) [m].
        soil_index: (nrow, ncol) index into ``soils`` per vertex, −1 where the ground is rigid.
        soils: The soft soils.
        width_m: Track width b [m] (the plate width of the pressure–sinkage law).
        lag_s: Time constant of the sinkage lag [s].
        max_rate_mps: Largest sinkage rate [m/s].
        max_depth_m: Sinkage cap [m] (the room the heightfield has below the terrain).
        kernel: "compiled" or "numpy" (module docstring; default :data:`DEFAULT_KERNEL`).
    """

    def __init__(self, shape: tuple[int, int], origin_xy_m: tuple[float, float], cell_m: tuple[float, float],
                 soil_index: npt.ArrayLike, soils: tuple[BekkerSoil, ...], *, width_m: float,
                 lag_s: float = 0.05, max_rate_mps: float = 0.5, max_depth_m: float = 0.5,
                 kernel: str = DEFAULT_KERNEL) -> None:
        nrow, ncol = (int(v) for v in shape)
        index = np.asarray(soil_index, dtype=np.int16)
        if index.shape != (nrow, ncol):
            raise ValueError(f"soil_index has shape {index.shape}, expected {(nrow, ncol)}")
        if index.size and (index.max() >= len(soils) or index.min() < -1):
            raise ValueError("soil_index entries must be -1 or index a soil")
        if not (width_m > 0.0 and lag_s >= 0.0 and max_depth_m > 0.0 and min(cell_m) > 0.0):
            raise ValueError("width_m, cell_m and max_depth_m must be > 0 and lag_s >= 0")
        if kernel not in KERNELS or (kernel == "compiled" and _terramechanics_kernel is None):
            why = "the compiled one is not built" if kernel == "compiled" else f"expected one of {KERNELS}"
            raise ValueError(f"soil kernel {kernel!r} (TRACKSIM_SOIL_KERNEL or kernel=): {why}")
        #: Which implementation of the update runs ("compiled" or "numpy").
        self.kernel = kernel
        self.shape = (nrow, ncol)
        self.origin_xy_m = (float(origin_xy_m[0]), float(origin_xy_m[1]))
        self.cell_m = (float(cell_m[0]), float(cell_m[1]))
        self.soils = tuple(soils)
        self.width_m = float(width_m)
        self.lag_s = float(lag_s)
        self.max_rate_mps = float(max_rate_mps)
        self.max_depth_m = float(max_depth_m)
        self._running: tuple[float, float] | None = None     # (lag_s, max_rate_mps) outside a quasi-static phase
        self._index = index.ravel()
        n = nrow * ncol
        #: Current surface depth below the undisturbed terrain [m], flat (row-major).
        self.depth_m = np.zeros(n)
        #: Largest plastic sinkage reached z_u [m] and the pressure it was reached at p_u [Pa], flat.
        self.z_u_m = np.zeros(n)
        self.p_u_pa = np.zeros(n)
        #: Total compaction work done [J].
        self.work_j = 0.0
        self._loaded = np.zeros(0, dtype=np.intp)
        self._mark = np.zeros(n, dtype=bool)
        # Per-soil constant arrays indexed by vertex (rigid vertices get dummy values and are masked out).
        k = np.array([s.modulus(self.width_m) for s in self.soils] + [1.0])
        self._k = k[self._index]
        self._n = np.array([s.n for s in self.soils] + [1.0])[self._index]
        self._k0 = np.array([s.unload_k0 for s in self.soils] + [1.0])[self._index]
        self._au = np.array([s.unload_au for s in self.soils] + [0.0])[self._index]
        self._soft = self._index >= 0
        self._owner = np.zeros(n, dtype=np.intp)
        self._candidate_cache: dict[tuple[bytes, bytes, float], tuple[npt.NDArray[np.intp], npt.NDArray[np.intp],
                                                                       npt.NDArray[np.intp]]] = {}
        self._stencils: dict[tuple[float, float], tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]] = {}
        # The compiled kernel's state: the update count that marks the vertices an update loaded (in _owner), and
        # two buffers it writes the loaded vertices into in turn (the previous list is read meanwhile).
        self._updates = 0
        self._loaded_buffers = [np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)]

    def begin_quasi_static(self, lag_s: float, max_rate_mps: float) -> None:
        """Sink at least as slowly as ``lag_s`` [s] and ``max_rate_mps`` [m/s] until :meth:`end_quasi_static`
        (a settle phase); the running constants are kept."""
        if self._running is None:
            self._running = (self.lag_s, self.max_rate_mps)
        running_lag_s, running_rate_mps = self._running
        self.lag_s, self.max_rate_mps = max(running_lag_s, lag_s), min(running_rate_mps, max_rate_mps)

    def end_quasi_static(self) -> None:
        """The running lag and rate again (no-op outside a quasi-static phase)."""
        if self._running is not None:
            self.lag_s, self.max_rate_mps = self._running
            self._running = None

    def clear(self) -> None:
        """Undisturbed soil everywhere, no work done."""
        self.depth_m[:] = 0.0
        self.z_u_m[:] = 0.0
        self.p_u_pa[:] = 0.0
        self.work_j = 0.0
        self._loaded = np.zeros(0, dtype=np.intp)

    @property
    def deformable(self) -> bool:
        """True if any vertex is soft."""
        return bool(self._soft.any())

    def depth_grid(self) -> FloatArray:
        """Current depth as an (nrow, ncol) array [m] (a view)."""
        return self.depth_m.reshape(self.shape)

    def _offsets(self, half_length_m: float, half_width_m: float) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """(drow, dcol) of every vertex that can lie in a footprint or the strip just ahead of or behind it."""
        key = (round(half_length_m, 9), round(half_width_m, 9))
        stencil = self._stencils.get(key)
        if stencil is None:
            reach = math.hypot(half_length_m + max(self.cell_m), half_width_m) + max(self.cell_m)
            nc, nr = math.ceil(reach / self.cell_m[0]), math.ceil(reach / self.cell_m[1])
            dr, dc = np.meshgrid(np.arange(-nr, nr + 1), np.arange(-nc, nc + 1), indexing="ij")
            stencil = self._stencils[key] = (dr.ravel(), dc.ravel())
        return stencil

    def _candidates(self, in_contact: npt.NDArray[np.bool_], reach_m: FloatArray, half_width_m: float
                    ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], npt.NDArray[np.intp]]:
        """(footprint, drow, dcol) of every candidate vertex of the footprints in contact: each footprint's stencil
        for its own reach [m] (cached: the same footprints come back every update)."""
        key = (in_contact.tobytes(), reach_m.tobytes(), half_width_m)
        cached = self._candidate_cache.get(key)
        if cached is not None:
            return cached
        groups = []
        for r in sorted(set(reach_m[in_contact].tolist())):
            members = np.flatnonzero(in_contact & (reach_m == r))
            dr, dc = self._offsets(float(r), half_width_m)
            groups.append((np.repeat(members, len(dr)), np.tile(dr, len(members)), np.tile(dc, len(members))))
        if groups:
            pads, drows, dcols = (np.concatenate(parts) for parts in zip(*groups, strict=True))
        else:
            pads, drows, dcols = (np.zeros(0, dtype=np.intp) for _ in range(3))
        if len(self._candidate_cache) >= _CANDIDATE_CACHE_SIZE:
            self._candidate_cache.clear()
        self._candidate_cache[key] = out = (pads, drows, dcols)
        return out

    def press(self, center_xy_m: FloatArray, heading_xy: FloatArray, pressure_pa: FloatArray,
              slip: FloatArray, direction: FloatArray, dt_s: float, *, length_m: float,
              extend_m: FloatArray | None = None) -> PressResult:
        """Load the soil under footprints for ``dt_s`` and compute their sinkage and compaction resistance (with
        :attr:`kernel`).

        Args:
            center_xy_m: (k, 2) footprint centres [m].
            heading_xy: (k, 2) unit track headings (the footprints' s axes).
            pressure_pa: (k,) mean ground pressure of each footprint [Pa] (0: not in contact).
            slip: (k,) longitudinal slip of each footprint [-] (clipped to [0, 1]).
            direction: (k,) each footprint's direction of motion along its heading: forward where ≥ 0 (such as
                its longitudinal ground velocity [m/s]), backward where < 0; it says which side is "ahead" for the
                resistance.
            dt_s: Duration of the loading step [s] (for the sinkage lag).
            length_m: Footprint length along the heading [m] (station pitch); the width is the track width.
            extend_m: (k, 2) extra length of each footprint behind and ahead of it [m] (default none): the end
                stations of a track also lower the soil under the belt's run up to the idler and sprocket, which
                would otherwise rest on undisturbed soil and lift the track out of its rut.
        """
        if self.kernel == "numpy":
            return self._press_numpy(center_xy_m, heading_xy, pressure_pa, slip, direction, dt_s, length_m, extend_m)
        k = len(pressure_pa)
        as_floats = np.ascontiguousarray
        extend = np.zeros((k, 2)) if extend_m is None else as_floats(extend_m, dtype=float)
        depth, resistance = np.empty(k), np.empty(k)
        self._updates += 1
        target = self._loaded_buffers[self._updates % 2]
        # The constants as they are now (the plant settles with another lag and rate).
        consts = np.array([*self.origin_xy_m, *self.cell_m, self.width_m, self.lag_s, self.max_rate_mps,
                           self.max_depth_m])
        while True:
            out = _terramechanics_kernel.press(self.shape, consts, self._k, self._n, self._k0, self._au, self._soft,
                                     self.depth_m, self.z_u_m, self.p_u_pa, self._owner, self._updates, self._loaded,
                                     len(self._loaded), target, as_floats(center_xy_m, dtype=float),
                                     as_floats(heading_xy, dtype=float), as_floats(pressure_pa, dtype=float),
                                     as_floats(slip, dtype=float), as_floats(direction, dtype=float), extend,
                                     float(dt_s), float(length_m), depth, resistance)
            if len(out) > 1:
                break
            target = self._loaded_buffers[self._updates % 2] = np.empty(max(-out[0], 2 * len(target)), np.int64)
        work, n_loaded, row0, row1, col0, col1 = out
        self._loaded = target[:n_loaded]
        self.work_j += work
        return PressResult(depth_m=depth, resistance_n=resistance, work_j=work,
                           changed_box=None if row0 < 0 else (row0, row1, col0, col1))

    def _press_numpy(self, center_xy_m: FloatArray, heading_xy: FloatArray, pressure_pa: FloatArray,
                     slip: FloatArray, direction: FloatArray, dt_s: float, length_m: float,
                     extend_m: FloatArray | None) -> PressResult:
        """:meth:`press` in numpy, the reference of the compiled kernel."""
        k = len(pressure_pa)
        pad_index, flat, under, ahead, rear = self._footprint_vertices(center_xy_m, heading_xy, pressure_pa,
                                                                       direction, length_m, extend_m)
        # Vertices under a footprint: target depth, lagged lowering, plastic state. A vertex in two footprints is
        # loaded by the first of them (the last of the reversed writes wins).
        pad_of = pad_index[under]
        idx = flat[under]
        order = np.arange(len(idx))
        self._owner[idx[::-1]] = order[::-1]
        first = self._owner[idx] == order
        idx, pad_of = idx[first], pad_of[first]
        ks = slip_sinkage_factor(np.asarray(slip, dtype=float))
        d_new, work = self._load_vertices(idx, ks[pad_of], np.asarray(pressure_pa, dtype=float)[pad_of], dt_s)
        left = self._spring_back(idx)
        changed = np.concatenate([idx, left])

        # Per footprint: mean depth, and resistance = width × work per area of bringing the strip just ahead of it
        # down to the depth of its own rear strip. The strip ahead of a footprint is the rear strip of the one in
        # front of it, so along a track the terms telescope to the work from the undisturbed soil to the final rut.
        count = np.bincount(pad_of, minlength=k)
        depth = np.bincount(pad_of, weights=d_new, minlength=k) / np.maximum(count, 1)
        r_pad = pad_index[rear]
        rear_depth = (np.bincount(r_pad, weights=self.depth_m[flat[rear]], minlength=k)
                      / np.maximum(np.bincount(r_pad, minlength=k), 1))
        a_pad = pad_index[ahead]
        a_idx = flat[ahead]
        za, pa = self.z_u_m[a_idx], self.p_u_pa[a_idx]
        a_work = _work_per_area(self.depth_m[a_idx], rear_depth[a_pad], za, pa,
                                _unload_k(za, pa, self._k0[a_idx], self._au[a_idx]), self._k[a_idx],
                                self._n[a_idx], ks[a_pad])
        a_count = np.bincount(a_pad, minlength=k)
        resistance = self.width_m * np.bincount(a_pad, weights=a_work, minlength=k) / np.maximum(a_count, 1)
        box = None
        if changed.size:
            ncol = self.shape[1]
            cols = changed % ncol
            box = (int(changed.min()) // ncol, int(changed.max()) // ncol, int(cols.min()), int(cols.max()))
        return PressResult(depth_m=depth, resistance_n=resistance, work_j=work, changed_box=box)

    def _footprint_vertices(self, center_xy_m: FloatArray, heading_xy: FloatArray, pressure_pa: FloatArray,
                            direction: FloatArray, length_m: float, extend_m: FloatArray | None
                            ) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp], npt.NDArray[np.bool_],
                                       npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """The candidate vertices of the footprints in contact, as flat arrays: whose footprint (pad index), the
        vertex (flat index), and whether it is under the footprint, in the strip just ahead of it or in its rear
        strip (soft vertices inside the grid only)."""
        k = len(pressure_pa)
        nrow, ncol = self.shape
        half_l, half_w = 0.5 * length_m, 0.5 * self.width_m
        extend = np.zeros((k, 2)) if extend_m is None else np.asarray(extend_m, dtype=float)
        s_lo, s_hi = -half_l - extend[:, 0], half_l + extend[:, 1]
        # A stencil around each centre as large as its own extent (footprints of one extent share one stencil).
        reach = np.maximum(-s_lo, s_hi)
        in_contact = np.asarray(pressure_pa) > 0.0
        pad_index, dr, dc = self._candidates(in_contact, reach, half_w)
        cx, cy = center_xy_m[:, 0], center_xy_m[:, 1]
        col0 = np.rint((cx - self.origin_xy_m[0]) / self.cell_m[0]).astype(np.intp)
        row0 = np.rint((cy - self.origin_xy_m[1]) / self.cell_m[1]).astype(np.intp)
        rows = row0[pad_index] + dr
        cols = col0[pad_index] + dc
        inside_grid = (rows >= 0) & (rows < nrow) & (cols >= 0) & (cols < ncol)
        # np.minimum/np.maximum rather than np.clip: the same values, a fraction of the call overhead.
        rows = np.minimum(np.maximum(rows, 0), nrow - 1)
        cols = np.minimum(np.maximum(cols, 0), ncol - 1)
        flat = rows * ncol + cols
        ex = self.origin_xy_m[0] + cols * self.cell_m[0] - cx[pad_index]
        ey = self.origin_xy_m[1] + rows * self.cell_m[1] - cy[pad_index]
        hx, hy = heading_xy[pad_index, 0], heading_xy[pad_index, 1]
        s = ex * hx + ey * hy
        w = -ex * hy + ey * hx
        across = np.abs(w) <= half_w
        soft = self._soft[flat] & inside_grid
        lo, hi = s_lo[pad_index], s_hi[pad_index]
        under = across & (s >= lo) & (s < hi) & soft
        forward = (np.asarray(direction, dtype=float) >= 0.0)[pad_index]
        front = np.where(forward, hi, -lo)                # distance from the centre to the edge ahead
        back = np.where(forward, -lo, hi)                 # ... and to the edge behind
        sd = np.where(forward, s, -s)
        strip = max(self.cell_m)
        ahead = across & (sd >= front) & (sd < front + strip) & soft
        rear = under & (sd < -back + strip)
        return pad_index, flat, under, ahead, rear

    def _load_vertices(self, idx: npt.NDArray[np.intp], ks_v: FloatArray, p: FloatArray,
                       dt_s: float) -> tuple[FloatArray, float]:
        """Load vertices ``idx`` at pressures ``p`` [Pa] with slip-sinkage factors ``ks_v`` over ``dt_s`` [s]:
        the lagged, rate-limited lowering towards the target depth and the plastic state; returns the new depths
        [m] and the compaction work done [J]."""
        kv, nv = self._k[idx], self._n[idx]
        z_u, p_u = self.z_u_m[idx], self.p_u_pa[idx]
        k_u = _unload_k(z_u, p_u, self._k0[idx], self._au[idx])
        z_plastic = ks_v * (p / kv) ** (1.0 / nv)
        z_elastic = np.minimum(np.maximum(z_u - (p_u - p) / k_u, 0.0), z_u)
        target = np.minimum(np.where(z_plastic > z_u, z_plastic, z_elastic), self.max_depth_m)
        d_old = self.depth_m[idx]
        decay = math.exp(-dt_s / self.lag_s) if self.lag_s > 0.0 else 0.0
        d_new = np.where(target > d_old, np.minimum(target + (d_old - target) * decay,
                                                    d_old + self.max_rate_mps * dt_s), target)
        d_new = np.maximum(d_new, _rebound(z_u, p_u, k_u))
        work_area = _work_per_area(d_old, d_new, z_u, p_u, k_u, kv, nv, ks_v)
        cell_area = self.cell_m[0] * self.cell_m[1]
        work = float(work_area.sum()) * cell_area
        grown = d_new > z_u
        self.z_u_m[idx] = np.where(grown, d_new, z_u)
        self.p_u_pa[idx] = np.where(grown, kv * (d_new / ks_v) ** nv, p_u)
        self.depth_m[idx] = d_new
        self.work_j += work
        return d_new, work

    def _spring_back(self, loaded: npt.NDArray[np.intp]) -> npt.NDArray[np.intp]:
        """The vertices loaded by the last update but not by this one (``loaded``) spring back; returns them."""
        self._mark[loaded] = True
        left = self._loaded[~self._mark[self._loaded]]
        self._mark[loaded] = False
        if left.size:
            zl, pl = self.z_u_m[left], self.p_u_pa[left]
            self.depth_m[left] = _rebound(zl, pl, _unload_k(zl, pl, self._k0[left], self._au[left]))
        self._loaded = loaded
        return left


def _unload_k(z_u: FloatArray, p_u: FloatArray, k0: FloatArray | float, au: FloatArray | float) -> FloatArray:
    """k_u = max(k₀ + A_u z_u, p_u/z_u, 1 Pa/m) [Pa/m] (the floor only keeps untouched soil, z_u = p_u = 0, finite)."""
    return np.maximum(np.maximum(k0 + au * z_u, p_u / np.maximum(z_u, 1e-12)), 1.0)


def _rebound(z_u: FloatArray, p_u: FloatArray, k_u: FloatArray) -> FloatArray:
    """:func:`rebound_depth_m` with the unloading stiffness k_u [Pa/m] already evaluated."""
    return np.maximum(z_u - p_u / k_u, 0.0)


def _work_per_area(d0: FloatArray, d1: FloatArray, z_u: FloatArray, p_u: FloatArray, k_u: FloatArray,
                   k: FloatArray, n: FloatArray, ks: FloatArray) -> FloatArray:
    """:func:`compaction_work_per_area` on per-vertex arrays (k_u, k, n, K_s evaluated) [J/m²]."""
    d1 = np.maximum(d1, d0)
    # Reload segment [a, b] inside [d0, min(d1, z_u)], where the line is positive (z ≥ z_u − p_u/k_u).
    a = np.maximum(d0, _rebound(z_u, p_u, k_u))
    b = np.minimum(d1, z_u)
    seg = np.maximum(b - a, 0.0)
    reload = seg * np.maximum(p_u - k_u * (z_u - 0.5 * (a + b)), 0.0)
    # Virgin segment [max(d0, z_u), d1]: ∫ k (z/K_s)^n dz = k K_s/(n+1) [(z/K_s)^(n+1)].
    lo = np.maximum(d0, z_u)
    hi = np.maximum(d1, lo)
    n1 = n + 1.0
    virgin = k * ks / n1 * ((hi / ks) ** n1 - (lo / ks) ** n1)
    return reload + virgin


def refined(terrain: Terrain, cell_m: float) -> Terrain:
    """The terrain resampled (its own surface, :meth:`Terrain.height_at`) on vertices at most ``cell_m`` [m] apart.

    Returned unchanged if its vertices are already that close. The material map is kept as it is.
    """
    dx, dy = terrain.cell_size_m
    if dx <= cell_m * (1.0 + 1e-9) and dy <= cell_m * (1.0 + 1e-9):
        return terrain
    ncol = math.ceil(2.0 * terrain.half_size_x_m / cell_m) + 1
    nrow = math.ceil(2.0 * terrain.half_size_y_m / cell_m) + 1
    x = np.linspace(-terrain.half_size_x_m, terrain.half_size_x_m, ncol)
    y = np.linspace(-terrain.half_size_y_m, terrain.half_size_y_m, nrow)
    gx, gy = np.meshgrid(x, y)
    heights = np.asarray(terrain.height_at(gx.ravel(), gy.ravel()), dtype=float).reshape(nrow, ncol)
    return dataclasses.replace(terrain, heights_m=heights)


class DeformableTerrain:
    """A :class:`SoilGrid` on the vertices of a terrain whose surface is a heightfield (``hfield_data``).

    The surface written is (undisturbed height − collision depth − low)/elevation, in [0, 1] as long as the depth
    stays within the room below the terrain (``max_depth_m`` ≤ the terrain's lowest point − ``low_m``). The
    collision depth is the soil's depth dilated by one vertex (the largest depth of a soft vertex and its four
    neighbours): a heightfield rut's side walls slope over one cell, so an undilated rut as wide as the belt is a
    groove narrower than it at mid-depth, and the flat-ended idler and sprocket cylinders, as wide as the belt,
    wedge into its walls once the sinkage exceeds about twice their clearance (snow, loose sand at slip). The soil
    state, :meth:`heights_m` and the sinkage are not dilated.

    Args:
        terrain: The terrain on whose vertices the soil lives (already refined, :func:`refined`).
        soils: Per material index of the terrain, its Bekker soil or None (rigid).
        hfield_data: The heightfield's data (nrow·ncol,) float32, row-major (row 0 at −y), written in place.
        low_m, elevation_m: World heights that data 0 and 1 stand for [m].
        width_m: Track width [m]; lag_s: sinkage lag [s]; kernel: the :class:`SoilGrid`'s (also writes the
            heightfield).
    """

    def __init__(self, terrain: Terrain, soils: tuple[BekkerSoil | None, ...], hfield_data: npt.NDArray[np.float32],
                 *, low_m: float, elevation_m: float, width_m: float, lag_s: float = 0.05,
                 kernel: str = DEFAULT_KERNEL) -> None:
        nrow, ncol = terrain.heights_m.shape
        x, y = terrain.grid_xy()
        gx, gy = np.meshgrid(x, y)
        material = np.asarray(terrain.material_index_at(gx.ravel(), gy.ravel()), dtype=np.intp)
        soft = [s for s in soils if s is not None]
        to_soil = np.array([soft.index(s) if s is not None else -1 for s in soils] or [-1])
        self.terrain = terrain
        self._base = terrain.heights_m.ravel().copy()
        self._data = hfield_data
        self._low, self._inv_elevation = float(low_m), 1.0 / float(elevation_m)
        room = float(self._base.min()) - float(low_m)
        self.grid = SoilGrid((nrow, ncol), (-terrain.half_size_x_m, -terrain.half_size_y_m), terrain.cell_size_m,
                             to_soil[material].reshape(nrow, ncol), tuple(soft) or (BekkerSoil(1.0, 0.0, 1.0),),
                             width_m=width_m, lag_s=lag_s, max_depth_m=max(room, 1e-6), kernel=kernel)
        self._width_m, self._lag_s = width_m, lag_s
        self._soft_grid = self.grid._soft.reshape(nrow, ncol)
        self._base_grid = self._base.reshape(nrow, ncol)
        self._data_grid = hfield_data.reshape(nrow, ncol)
        self._padded = np.zeros((0, 0))
        self._changed: tuple[int, int, int, int] | None = None     # (row0, row1, col0, col1), inclusive
        # heights_on's pooled depths (for one coarse shape), updated only where the soil changed since.
        self._pool_shape: tuple[int, int] | None = None
        self._pool_dirty: tuple[int, int, int, int] | None = None
        self._pool_edges = (np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp))
        self._pooled, self._pool_base = np.zeros((0, 0)), np.zeros((0, 0))

    def _padded_buffer(self, nrow: int, ncol: int) -> FloatArray:
        """A scratch (nrow, ncol) array for :meth:`_write` (reused while the written box keeps its size)."""
        if self._padded.shape != (nrow, ncol):
            self._padded = np.empty((nrow, ncol))
        return self._padded

    def reset(self) -> None:
        """Undisturbed soil again (every rut removed); the whole heightfield rewritten."""
        self.grid.clear()
        self._write_all()

    def begin_settle(self) -> None:
        """Settle phase: sink quasi-statically (:data:`SETTLE_LAG_S`, :data:`SETTLE_MAX_RATE_MPS`) until
        :meth:`end_settle`."""
        self.grid.begin_quasi_static(SETTLE_LAG_S, SETTLE_MAX_RATE_MPS)

    def end_settle(self) -> None:
        """End of the settle phase: the soil's own sinkage lag and rate again."""
        self.grid.end_quasi_static()

    def _write_all(self) -> None:
        """The whole heightfield from the soil state."""
        nrow, ncol = self.grid.shape
        self._changed = self._pool_dirty = None
        self._note_written(self._write((0, nrow - 1, 0, ncol - 1)))

    def _note_written(self, box: tuple[int, int, int, int]) -> None:
        """Add a written box to the one :meth:`take_changed` returns and to the one :meth:`heights_on` re-pools."""
        def union(old: tuple[int, int, int, int] | None) -> tuple[int, int, int, int]:
            return box if old is None else (min(old[0], box[0]), max(old[1], box[1]), min(old[2], box[2]),
                                            max(old[3], box[3]))
        self._changed, self._pool_dirty = union(self._changed), union(self._pool_dirty)

    def _write(self, box: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
        """Write the collision surface (dilated depth, class docstring) of the vertices in ``box`` = (row0, row1,
        col0, col1), inclusive, and of their neighbours, whose dilated depth they can change; returns the box
        written."""
        g = self.grid
        if g.kernel == "compiled":
            return _terramechanics_kernel.write_surface(g.depth_m, g._soft, self._base, self._data, g.shape, box,
                                                        self._low, self._inv_elevation)
        nrow, ncol = g.shape
        r0, r1, c0, c1 = max(box[0] - 1, 0), min(box[1] + 1, nrow - 1), max(box[2] - 1, 0), min(box[3] + 1, ncol - 1)
        depth = g.depth_grid()
        # The box and a one-vertex border (the grid's edge: the edge vertex itself), so that the four neighbours
        # of every vertex are slices of one array.
        padded = self._padded_buffer(r1 - r0 + 3, c1 - c0 + 3)
        centre = depth[r0:r1 + 1, c0:c1 + 1]
        padded[1:-1, 1:-1] = centre
        padded[0, 1:-1] = depth[max(r0 - 1, 0), c0:c1 + 1]
        padded[-1, 1:-1] = depth[min(r1 + 1, nrow - 1), c0:c1 + 1]
        padded[1:-1, 0] = depth[r0:r1 + 1, max(c0 - 1, 0)]
        padded[1:-1, -1] = depth[r0:r1 + 1, min(c1 + 1, ncol - 1)]
        dilated = np.maximum(centre, padded[:-2, 1:-1])
        np.maximum(dilated, padded[2:, 1:-1], out=dilated)
        np.maximum(dilated, padded[1:-1, :-2], out=dilated)
        np.maximum(dilated, padded[1:-1, 2:], out=dilated)
        collision = np.where(self._soft_grid[r0:r1 + 1, c0:c1 + 1], dilated, centre)
        base = self._base_grid[r0:r1 + 1, c0:c1 + 1]
        self._data_grid[r0:r1 + 1, c0:c1 + 1] = (base - collision - self._low) * self._inv_elevation
        return r0, r1, c0, c1

    def take_state(self, other: DeformableTerrain) -> None:
        """Continue from the soil that ``other`` (on the same grid) left: its ruts and loading history, the soil it
        still loads unloaded (sprung back); the whole heightfield rewritten."""
        g, o = self.grid, other.grid
        if g.shape != o.shape:
            raise ValueError(f"take_state: grid {o.shape} is not this grid {g.shape}")
        g.depth_m[:], g.z_u_m[:], g.p_u_pa[:] = o.depth_m, o.z_u_m, o.p_u_pa
        left = o._loaded
        zl, pl = g.z_u_m[left], g.p_u_pa[left]
        g.depth_m[left] = _rebound(zl, pl, _unload_k(zl, pl, g._k0[left], g._au[left]))
        g._loaded = np.zeros(0, dtype=np.intp)
        self._write_all()

    def press(self, center_xy_m: FloatArray, heading_xy: FloatArray, pressure_pa: FloatArray, slip: FloatArray,
              direction: FloatArray, dt_s: float, *, length_m: float,
              extend_m: FloatArray | None = None) -> PressResult:
        """:meth:`SoilGrid.press`, then the changed vertices written to the heightfield."""
        result = self.grid.press(center_xy_m, heading_xy, pressure_pa, slip, direction, dt_s, length_m=length_m,
                                 extend_m=extend_m)
        if result.changed_box is not None:
            self._note_written(self._write(result.changed_box))
        return result

    def heights_m(self) -> FloatArray:
        """Current surface heights (nrow, ncol) [m]."""
        return (self._base - self.grid.depth_m).reshape(self.grid.shape)

    def take_changed(self) -> tuple[int, int, int, int] | None:
        """Vertex rows and columns (row0, row1, col0, col1), inclusive, that changed since the last call (None:
        nothing), and forget them."""
        out, self._changed = self._changed, None
        return out

    def heights_on(self, shape: tuple[int, int]) -> FloatArray:
        """Current heights on a coarser vertex grid over the same rectangle (nrow, ncol) [m].

        Each coarse vertex gets the undisturbed height there minus the deepest sinkage within half a coarse cell of
        it, so that ruts narrower than a coarse cell stay visible (for the recording of a coarse scene terrain). Only
        the coarse vertices near soil that changed since the last call are pooled again.
        """
        nrow, ncol = self.grid.shape
        depth = self.grid.depth_grid()
        shape = (int(shape[0]), int(shape[1]))
        if shape != self._pool_shape:
            rows = np.rint(np.linspace(0, nrow - 1, shape[0])).astype(np.intp)
            cols = np.rint(np.linspace(0, ncol - 1, shape[1])).astype(np.intp)
            # Max over the fine vertices nearest to each coarse one: reduceat over the midpoints between coarse ones.
            self._pool_edges = (np.concatenate([[0], (rows[:-1] + rows[1:] + 1) // 2]),
                                np.concatenate([[0], (cols[:-1] + cols[1:] + 1) // 2]))
            self._pool_base = self._base_grid[np.ix_(rows, cols)]
            self._pooled = np.empty(shape)
            self._pool_shape, self._pool_dirty = shape, (0, nrow - 1, 0, ncol - 1)
        if self._pool_dirty is not None:
            r_edges, c_edges = self._pool_edges
            r0, r1, c0, c1 = self._pool_dirty
            # The coarse vertices whose pools [edge_i, edge_i+1) hold a changed fine vertex, and their fine block.
            i0, i1 = np.searchsorted(r_edges, (r0, r1), side="right") - 1
            j0, j1 = np.searchsorted(c_edges, (c0, c1), side="right") - 1
            f_r1 = r_edges[i1 + 1] if i1 + 1 < len(r_edges) else nrow
            f_c1 = c_edges[j1 + 1] if j1 + 1 < len(c_edges) else ncol
            block = depth[r_edges[i0]:f_r1, c_edges[j0]:f_c1]
            rows_pooled = np.maximum.reduceat(block, r_edges[i0:i1 + 1] - r_edges[i0], axis=0)
            self._pooled[i0:i1 + 1, j0:j1 + 1] = np.maximum.reduceat(rows_pooled, c_edges[j0:j1 + 1] - c_edges[j0],
                                                                     axis=1)
            self._pool_dirty = None
        return self._pool_base - self._pooled
