"""Settings of the MPCC (SPEC §1 and §3): one frozen dataclass, each field with its default."""

from __future__ import annotations

from dataclasses import dataclass, field

from .. import settings as check
from ..defaults import DT, M_MPCC, Q0, SOLVER, SOLVERS, T_H
from ..model.line import LineSettings


@dataclass(frozen=True)
class MPCCConfig:
    """Horizon, weights, limits and solver options of :class:`admpcc.mpcc.MPCC`.

    Actuator limits left at ``None`` are taken from the vehicle parameters (SPEC §1 values when
    the parameter object has none). Each field's docstring says what it does and why its
    default is what it is; :mod:`admpcc.mpcc.solver` explains the rows they enter.
    """

    T_h: int = T_H
    """Horizon, stages of ``dt`` (SPEC §3: 20)."""
    dt: float = DT
    """Control period and stage length, s (SPEC: 0.05)."""
    M: int = M_MPCC
    """RK4 sub-steps of the model per stage (3: the smallest stable count, :mod:`admpcc.model.twin`)."""
    solver: str = SOLVER
    """``"fatrop"`` (the fast path, default) or ``"ipopt"`` (the reference, with MUMPS)."""
    q: tuple[float, float, float] = Q0
    """Weights ``(q_c, q_l, q_v)`` used when :meth:`MPCC.solve` is given none (SPEC §3)."""
    r_ddelta: float = 10.0
    """Input weight on the steering rate, per (rad/s)^2."""
    r_accel: float = 100.0
    """Input weight on the drive acceleration ``Fa / m``, per (m/s^2)^2: full drive costs about
    1225 per stage against ``q_v v`` of about 3000, a real trade-off that makes ``q_v`` matter."""
    v_max: float = 50.0
    """Upper bound of the progress rate ``v``, m/s."""
    delta_max: float | None = None
    """Steering angle limit, rad (default: the vehicle's, 0.4189)."""
    ddelta_max: float | None = None
    """Steering rate limit, rad/s (default: the vehicle's, 0.4)."""
    accel_max: float | None = None
    """Drive/brake limit ``|Fa| <= accel_max * m``, m/s^2 (default: the vehicle's, 3.5)."""
    vx_min: float = 2.0
    """Lowest planned speed, m/s: the model's validity limit (SPEC §1)."""
    boundary_margin: float = 0.5
    """Distance kept between the planned centre of mass and the track edge, m (room for the
    car's body and for the reference's linearisation)."""
    line: bool = True
    """Linearise the stages on the driving line of :mod:`admpcc.model.line` (contour error,
    edges and the terminal rows measured from it) and take the viability envelope along it;
    ``False``: on the centre line, with the centre line's braking-speed profile (the choice before
    the driving line, kept for comparison)."""
    tube: float | None = 0.5
    """With ``line``: every stage after the first within this distance of the driving line, m
    (soft rows, with the speed rows' penalty), so that the envelope it is held under is that of
    the line it is on; None: no such rows. A wider tube lets a car off the line enter a tight
    corner at the line's envelope on a path tighter than the line, and understeer off
    (docs/build-up.md compares 1 m and 0.5 m)."""
    line_settings: LineSettings = field(default_factory=LineSettings)
    """How the driving line is found (:class:`admpcc.model.line.LineSettings`)."""
    speed_rows: bool = True
    """Hold ``vx`` of every stage after the first under the viability envelope
    (:meth:`MPCC.speed_envelope`; soft rows)."""
    profile_factor: float = 0.85
    """Share of the peak grip and of full braking that the braking-speed profile may use."""
    terminal_lookahead: float = 0.5
    """Time, s, over which the terminal edge rows extrapolate the last state's lateral motion."""
    edge_slack: tuple[float, float] = (1e7, 1e6)
    """Penalty (linear, quadratic) of the track-edge slack, per m. A linear weight above any
    multiplier makes the penalty exact: the row gives way only when it cannot be kept; the edge
    ranks first."""
    speed_slack: tuple[float, float] = (1e5, 1e4)
    """Penalty of the viability rows' slacks (per m/s of speed over the envelope, per m
    outside the tube). The linear weight
    exceeds ``T_h`` times the largest ``q_v`` of the box ``Q`` (the progress reward of 1 m/s more
    at every stage of the horizon), so the rows give way only where they cannot be kept."""
    tyre_slack: tuple[float, float] = (1e6, 1e7)
    """Penalty of the tyre-slip rows' slack, per rad of slip beyond the limit."""
    slip_factor: float = 1.0
    """Slip angles are limited to this share of each tyre's peak slip angle."""
    compiled: bool = True
    """Generate the NLP's C code, compile it once and cache it (:mod:`admpcc.mpcc.codegen`);
    ``False`` runs CasADi's virtual machine (no compiler needed, slower; ``P_j`` needs the
    compiled library)."""
    max_iter: int = 100
    """Iteration limit of a solve; where it stops one, the iterate is the plan if it holds the
    constraints (``accept_violation``). Warm-started solves need 5-20 iterations; a few in a
    thousand take 60-100, at about 0.3 ms each on a laptop-class core (0.4 ms with the other
    thread of the core busy): a nonconvex corner entry, and the car sliding past its tyres'
    peak. A limit of 50 kept every solve inside the 40 ms deadline but failed the sliding ones,
    one after another, until the car left the track (docs/timing.md)."""
    accept_violation: float = 0.02
    """Largest violation of a constraint row (its own units: m, rad, m/s) of the iterate of a
    solve stopped at ``max_iter`` (or ``max_wall_time``) that is still used as the plan; a worse
    one is a failed solve (the shifted previous plan)."""
    max_wall_time: float | None = None
    """IPOPT's own limit on the wall time of one solve, s (None: none; FATROP has no such
    option). The controller's deadline (:attr:`admpcc.controllers.ControllerSettings.deadline_ms`)
    discards a late plan whatever the solver; this one also stops IPOPT early."""
    tol: float = 1e-3
    """Solver tolerance on the scaled problem (1e-4 gives the same laps with more iterations)."""
    cost_scale: float = 1e-3
    """Factor on the cost: brings it (about 1e5 per horizon) near unit size for the solvers."""

    def __post_init__(self):
        slack = check.vector(2, check.non_negative, "(linear, quadratic)")
        maybe_positive = check.optional(check.positive)
        check.check_fields(self, {
            "T_h": check.integer(), "dt": check.number(0.0, 1.0, lo_open=True), "M": check.integer(),
            "solver": check.one_of(*SOLVERS), "q": check.vector(3, check.positive, "[q_c, q_l, q_v]"),
            "r_ddelta": check.non_negative, "r_accel": check.non_negative, "v_max": check.positive,
            "delta_max": maybe_positive, "ddelta_max": maybe_positive, "accel_max": maybe_positive,
            "vx_min": check.non_negative, "boundary_margin": check.non_negative, "line": check.flag,
            "tube": maybe_positive, "speed_rows": check.flag, "profile_factor": check.share,
            "terminal_lookahead": check.non_negative, "edge_slack": slack, "speed_slack": slack,
            "tyre_slack": slack, "slip_factor": check.positive, "compiled": check.flag,
            "max_iter": check.integer(), "accept_violation": check.positive, "max_wall_time": maybe_positive,
            "tol": check.positive, "cost_scale": check.positive,
        })
        if not isinstance(self.line_settings, LineSettings):
            raise check.SettingsError("line_settings", f"must be a LineSettings, got {self.line_settings!r}")

    def limits(self, params) -> dict:
        """``delta_max``, ``ddelta_max`` and ``accel_max``: this configuration's where set, else the
        vehicle parameters', else SPEC §1's."""
        spec = {"delta_max": 0.4189, "ddelta_max": 0.4, "accel_max": 3.5}
        return {k: getattr(self, k) if getattr(self, k) is not None else getattr(params, k, v)
                for k, v in spec.items()}
