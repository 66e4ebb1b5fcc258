"""Type stubs of the compiled simulator core ``admpcc._sim`` (Rust, pyo3).

``tests/test_binding.py`` checks them against the compiled module with ``mypy.stubtest``. The
``TypedDict`` classes are for type checkers only (``@type_check_only``): at run time the functions
return and take plain dicts with exactly these keys.
"""

from os import PathLike
from typing import Any, Final, Self, Sequence, TypeAlias, TypedDict, final, type_check_only

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "eta_from_mu",
    "effective_peak_friction",
    "dynamics",
    "tyre_friction",
    "rk4_step",
    "step_jacobians",
    "simd",
    "simd_paths",
    "VehicleParams",
    "Track",
    "SurfaceMap",
    "Sim",
    "BatchSim",
    "Reference",
    "KKT",
    "PjNewton",
    "NewtonFailure",
    "SingularKKT",
    "NX",
    "NU",
    "NETA",
    "LIBRARY_PREFIX",
    "NLP_F",
    "NLP_GRAD_F",
    "LANES_JAC_G",
    "LANES_HESS_L",
    "LANES_SIZES",
    "LANES_WIDTH",
]

NX: Final = 7
"""State size: X, Y, phi, vx, vy, r, delta."""
NU: Final = 2
"""Input size: ddelta, Fa."""
NETA: Final = 7
"""Road-surface parameters: Dr, Cr, Br, Df, Cf, Bf, Ca."""

# The C interface of the MPCC's compiled library, as the Rust loader (casadi.rs) spells it.
LIBRARY_PREFIX: Final = "mpcc_nlp"
"""Stem of the generated C file; CasADi prefixes the library's helper symbols with it."""
NLP_F: Final = "nlp_f"
"""CasADi's cost function of (x, p)."""
NLP_GRAD_F: Final = "nlp_grad_f"
"""CasADi's cost gradient function of (x, p)."""
LANES_JAC_G: Final = "lanes_jac_g"
"""``int lanes_jac_g(const double* x, const double* p, double* g, double* jac)``."""
LANES_HESS_L: Final = "lanes_hess_l"
"""``int lanes_hess_l(const double* x, const double* p, double sigma, const double* lam, double* grad,
double* hess)`` (a NULL output is not computed)."""
LANES_SIZES: Final = "lanes_sizes"
"""``int lanes_sizes(long long* out)``: sizes of x, p, g, the Jacobian's and the Hessian's nonzeros."""
LANES_WIDTH: Final = "lanes_width"
"""``int lanes_width(void)``: stages per vector instruction."""

_Indices: TypeAlias = Sequence[int] | NDArray[np.integer[Any]]
_Floats: TypeAlias = Sequence[float] | NDArray[np.floating[Any]]

@final
class VehicleParams:
    """Vehicle parameters (SPEC §1); the defaults are the paper's car. Keyword arguments only."""

    def __new__(
        cls,
        *,
        m: float = 1225.887,
        Iz: float = 1560.3729,
        lf: float = 0.88392,
        lr: float = 1.50876,
        Cr0: float = 2.3451,
        Cr2: float = 0.0095,
        g: float = 9.81,
        delta_max: float = 0.4189,
        ddelta_max: float = 0.4,
        accel_max: float = 3.5,
        v_kin_lo: float = 0.5,
        v_kin_hi: float = 1.5,
        v_stop: float = 0.5,
        tau_kin: float = 0.05,
    ) -> Self: ...
    @property
    def m(self) -> float: ...
    @property
    def Iz(self) -> float: ...
    @property
    def lf(self) -> float: ...
    @property
    def lr(self) -> float: ...
    @property
    def Cr0(self) -> float: ...
    @property
    def Cr2(self) -> float: ...
    @property
    def g(self) -> float: ...
    @property
    def delta_max(self) -> float: ...
    @property
    def ddelta_max(self) -> float: ...
    @property
    def accel_max(self) -> float: ...
    @property
    def v_kin_lo(self) -> float: ...
    @property
    def v_kin_hi(self) -> float: ...
    @property
    def v_stop(self) -> float: ...
    @property
    def tau_kin(self) -> float: ...
    @property
    def L(self) -> float: ...
    @property
    def fa_max(self) -> float: ...
    def axle_loads(self) -> tuple[float, float]: ...
    @staticmethod
    def field_names() -> tuple[str, ...]: ...
    def replace(self, **changes: float) -> VehicleParams: ...
    def __replace__(self, **changes: float) -> VehicleParams: ...
    def __getnewargs_ex__(self) -> tuple[tuple[()], dict[str, float]]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...

# Any object with VehicleParams' attributes is accepted where ``params=`` is; None means the
# defaults.
_ParamsLike: TypeAlias = VehicleParams | Any

def eta_from_mu(mu: float) -> NDArray[np.float64]: ...
def effective_peak_friction(eta: ArrayLike, params: _ParamsLike | None = None) -> tuple[float, float, float]: ...
def dynamics(x: ArrayLike, u: ArrayLike, eta: ArrayLike, params: _ParamsLike | None = None) -> NDArray[np.float64]: ...
def tyre_friction(x: ArrayLike, eta: ArrayLike, params: _ParamsLike | None = None) -> tuple[float, float]: ...
def rk4_step(
    x: ArrayLike, u: ArrayLike, eta: ArrayLike, dt: float = 0.05, substeps: int = 1, params: _ParamsLike | None = None
) -> NDArray[np.float64]: ...
def step_jacobians(
    x: ArrayLike, u: ArrayLike, eta: ArrayLike, dt: float = 0.05, substeps: int = 1, params: _ParamsLike | None = None
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
def simd() -> str:
    """The vector instruction set of the batch code and the generated stage code: ``"avx512"``,
    ``"avx2"`` or ``"scalar"`` (``ADMPCC_SIMD``, else the widest this CPU has); ``ValueError`` for a
    bad ``ADMPCC_SIMD``."""
def simd_paths() -> list[str]:
    """The paths this CPU runs, widest first."""

@type_check_only
class TrackExport(TypedDict):
    """``Track.export``: the centre line on a uniform grid of ``n`` points (arrays of length n)."""

    theta: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    dx: NDArray[np.float64]
    dy: NDArray[np.float64]
    ddx: NDArray[np.float64]
    ddy: NDArray[np.float64]
    phi: NDArray[np.float64]
    kappa: NDArray[np.float64]
    w_left: NDArray[np.float64]
    w_right: NDArray[np.float64]
    length: float

@final
class Track:
    @staticmethod
    def from_csv(path: str | PathLike[str], scale: float = 1.0) -> Track: ...
    @staticmethod
    def from_arrays(x: ArrayLike, y: ArrayLike, w_right: ArrayLike, w_left: ArrayLike, scale: float = 1.0) -> Track: ...
    @property
    def length(self) -> float: ...
    @property
    def num_points(self) -> int: ...
    def point(self, theta: float) -> tuple[float, float, float, float, float, float]: ...
    def widths(self, theta: float) -> tuple[float, float]: ...
    def project(self, x: float, y: float, guess: float | None = None) -> float: ...
    def lateral_offset(self, x: float, y: float, theta: float) -> float: ...
    def start_state(self, theta: float = 0.0, vx: float = 0.0) -> NDArray[np.float64]: ...
    def export(self, n: int | None = None) -> TrackExport: ...

@final
class SurfaceMap:
    def __new__(cls, default_mu: float = 1.2, zones: Sequence[tuple[float, float, float]] = ...) -> Self: ...
    @property
    def default_mu(self) -> float: ...
    @property
    def zones(self) -> list[tuple[float, float, float]]: ...
    def mu_at(self, theta: float) -> float: ...

@type_check_only
class StepInfo(TypedDict):
    """``Sim.step``: what one control period did."""

    state: NDArray[np.float64]
    theta: float
    progress: float
    lateral_offset: float
    laps: int
    lap_completed: bool
    crashed: bool
    applied: NDArray[np.float64]
    saturated: tuple[bool, bool]
    mu: float

@final
class Sim:
    def __new__(
        cls,
        track: Track,
        surface: SurfaceMap | None = None,
        x0: ArrayLike | None = None,
        theta0: float | None = None,
        params: _ParamsLike | None = None,
        dt: float = 0.05,
        substeps: int = 10,
        half_width: float | None = None,
    ) -> Self: ...
    def reset(self, x0: ArrayLike, theta0: float | None = None) -> None: ...
    def step(self, u: ArrayLike) -> StepInfo: ...
    def set_surface(self, surface: SurfaceMap) -> None: ...
    def set_eta(self, eta: ArrayLike | None = None) -> None: ...
    @property
    def state(self) -> NDArray[np.float64]: ...
    @property
    def theta(self) -> float: ...
    @property
    def progress(self) -> float: ...
    @property
    def time(self) -> float: ...
    @property
    def laps(self) -> int: ...
    @property
    def lap_times(self) -> list[float]: ...
    @property
    def crashed(self) -> bool: ...
    @property
    def crash_progress(self) -> float | None: ...
    @property
    def mu(self) -> float: ...
    @property
    def eta(self) -> NDArray[np.float64]: ...
    @property
    def dt(self) -> float: ...
    @property
    def track(self) -> Track: ...

@type_check_only
class BatchRollout(TypedDict):
    """``BatchSim.rollout`` of N cars over K steps."""

    states: NDArray[np.float64]  # (N, K + 1, 7): the start, then the state after each step
    theta: NDArray[np.float64]  # (N, K)
    lateral_offset: NDArray[np.float64]  # (N, K)
    crashed: NDArray[np.bool_]  # (N, K)

@type_check_only
class BatchStep(TypedDict):
    """``BatchSim.step`` of N cars."""

    states: NDArray[np.float64]  # (N, 7)
    theta: NDArray[np.float64]  # (N,)
    lateral_offset: NDArray[np.float64]  # (N,)
    crashed: NDArray[np.bool_]  # (N,)
    laps: list[int]

@final
class BatchSim:
    def __new__(
        cls,
        track: Track,
        x0: ArrayLike,
        surfaces: SurfaceMap | Sequence[SurfaceMap] | None = None,
        etas: ArrayLike | None = None,
        theta0: Sequence[float] | None = None,
        params: _ParamsLike | None = None,
        dt: float = 0.05,
        substeps: int = 10,
        half_width: float | None = None,
    ) -> Self: ...
    def __len__(self) -> int: ...
    def rollout(self, u: ArrayLike) -> BatchRollout: ...
    def step(self, u: ArrayLike) -> BatchStep: ...
    @property
    def states(self) -> NDArray[np.float64]: ...
    @property
    def theta(self) -> list[float]: ...
    @property
    def laps(self) -> list[int]: ...
    @property
    def crashed(self) -> list[bool]: ...

@final
class Reference:
    def __new__(
        cls,
        x: Sequence[float],
        y: Sequence[float],
        dx: Sequence[float],
        dy: Sequence[float],
        ddx: Sequence[float],
        ddy: Sequence[float],
        w_left: Sequence[float],
        w_right: Sequence[float],
        length: float,
    ) -> Self: ...
    def evaluate(self, theta: ArrayLike) -> tuple[NDArray[np.float64], ...]: ...
    def refine(self, x: ArrayLike, y: ArrayLike, theta: ArrayLike, max_step: float, iterations: int) -> NDArray[np.float64]: ...
    def stage_rows(self, theta: ArrayLike, grids: Sequence[ArrayLike]) -> NDArray[np.float64]: ...

class NewtonFailure(RuntimeError): ...
class SingularKKT(RuntimeError): ...

@type_check_only
class KKTPattern(TypedDict):
    """``KKT``'s sparsity pattern of ``K`` (``kkt::StageKkt::new``)."""

    dim: int  # K is dim x dim
    indptr: _Indices  # CSC column pointers, dim + 1
    indices: _Indices  # CSC row indices
    offsets: _Indices  # stage boundaries, N + 2 values from 0 to the number of variables
    nx: int  # state size of each stage
    dynamics: _Indices  # row of K of each dynamics row, N x nx
    initial: _Indices  # row of K of each initial row, nx

@type_check_only
class KKTAssembly(TypedDict):
    """``KKT``'s map from the NLP's nonzeros to ``K``'s (``kkt::Assembly``)."""

    hused: _Indices
    hoff: _Indices
    outer_a: _Indices
    outer_b: _Indices
    outer_k: _Indices
    bounded: _Indices
    nz: int
    eps2: float
    jeq: _Indices
    slot: _Indices

@final
class KKT:
    def __new__(cls, pattern: KKTPattern, assembly: KKTAssembly) -> Self: ...
    def assemble(self, hnz: ArrayLike, jnz: ArrayLike, sigma: ArrayLike) -> NDArray[np.float64]: ...
    def solve(self, data: ArrayLike, rhs: ArrayLike) -> NDArray[np.float64]: ...
    def check(self, rhs: ArrayLike, x: ArrayLike) -> tuple[float, float]: ...

@type_check_only
class PjStructure(TypedDict):
    """``PjNewton``'s structure of ``P_j`` (``interior::Structure``)."""

    nz: int
    eq: _Indices
    eq_rhs: _Floats
    rows: _Indices
    xb: _Indices
    sign: _Floats
    bound: _Floats
    floor: _Floats
    restore: _Floats
    slack: _Indices  # -1: the row has no slack
    widen: _Floats
    jrow: _Indices
    jcol: _Indices
    eps1: float
    eps2: float

@type_check_only
class PjSolution(TypedDict):
    """``PjNewton.solve``: a solution of ``P_j``."""

    z: NDArray[np.float64]
    lam: NDArray[np.float64]
    iterations: int
    inf: float
    norm: float
    noise: float
    on_g: NDArray[np.float64]
    jnz: NDArray[np.float64]
    d: NDArray[np.float64]

@type_check_only
class PjWork(TypedDict):
    """``PjNewton.work``: what the solves so far cost."""

    steps: int
    hessians: int
    jacobians: int
    corrections: int
    hessian_s: float
    jacobian_s: float
    kkt_s: float
    seconds: float

@final
class PjNewton:
    def __new__(cls, library: str, structure: PjStructure, kkt: KKT) -> Self: ...
    def solve(
        self,
        z: ArrayLike,
        lam: ArrayLike,
        p: ArrayLike,
        zc: ArrayLike,
        tol: float,
        max_iter: int,
        beta: ArrayLike | None = None,
        dual: ArrayLike | None = None,
        mu0: float | None = None,
    ) -> PjSolution: ...
    def sensitivities(
        self, z: ArrayLike, p: ArrayLike, on_g: ArrayLike, jnz: ArrayLike, d: ArrayLike, rhs: ArrayLike
    ) -> tuple[NDArray[np.float64], float, float]: ...
    @property
    def work(self) -> PjWork: ...
