"""Model predictive contouring control (MPCC, paper eq. 5, SPEC §3).

Notation: ``T_h`` is the horizon (stages ``0..T_h``), ``theta`` the progress along the centre line
(arc length, m), ``v`` the progress rate (m/s, the paper's vartheta), ``q = (q_c, q_l, q_v)`` the
contouring, lag and progress weights and ``eta`` the road-surface parameters of :mod:`admpcc.model`.

Problem, solved every period from the measured ``x_0`` and its projection ``theta_0``::

    min  sum_{i<T_h} [q_c e_c,i^2 + q_l e_l,i^2 - q_v v_i + u_i' R u_i]
         + q_c e_c,T_h^2 + q_l e_l,T_h^2 + slack penalties
    s.t. x_{i+1} = x_i + g(x_i, u_i; eta),  theta_{i+1} = theta_i + dt v_i,  0 <= v_i <= v_max,
         |delta| <= 0.4189, vx >= 2, |ddelta| <= 0.4, |Fa| <= 3.5 m,
         -(w_left - margin) - s_i <= e_c,i <= (w_right - margin) + s_i   (i >= 1),
         |alpha_f,i|, |alpha_r,i| <= slip_factor * alpha_peak(eta) + t_i      (i >= 1),
         vx_i <= envelope(theta_bar_i) + u_i, |e_c,i| <= tube + n_i      (i >= 1, below),
         all slacks >= 0, with e_c measured from the driving line (below).

``e_c > 0`` is right of the centre line. The paper's sum stops at ``T_h - 1``; the errors at
``x_{T_h}`` are added so that the last input is paid for by the state it produces.

Choices the paper leaves open (all in :class:`admpcc.mpcc.MPCCConfig`):

* Reference path: a per-stage linearisation passed as parameters, computed in numpy around
  ``theta_bar_i``, the centre-line point nearest to the warm start's position at stage ``i``:
  ``Xc(theta) ~ Xc(theta_bar) + cos(Phi) (theta - theta_bar)`` (same for ``Yc``),
  ``Phi = Phi(theta_bar)``. Then ``e_c`` is linear in ``(X, Y)`` and ``e_l`` in
  ``(X, Y, theta)``, the lap wrap-around is a numpy ``mod``, and the compiled NLP does not depend on
  the track (interpolants of the exact path inside the NLP would tie the compiled code to one
  track and make each solve slower, for the same laps).
* ``R = diag(r_ddelta, r_accel / m^2)`` in SI units, i.e. the drive force is weighted as the
  acceleration ``Fa / m``, which is also the NLP's variable (good scaling); see
  ``MPCCConfig.r_accel`` for why its default makes ``q_v`` matter.
* Track edge: soft, with an exact (linear) plus quadratic penalty ``edge_slack``; ``margin`` is
  kept free for the car's body and for the linearisation.
* Tyre slip: soft bounds at the peak ``alpha_peak = tan(pi / (2 C)) / B`` of each axle's magic
  formula (``tyre_slack``). Past the peak a tyre only loses grip and scrubs; without these rows
  the plans use full lock as an extra brake (the model has no friction ellipse) and spin or run
  wide.
* Driving line (``line``, default on): the stages are linearised on a line through the corridor
  that the car can drive (:mod:`admpcc.model.line`: least curvature and curvature change, near
  the centre line where that costs nothing, never tighter than needed), not on the centre line
  itself: ``e_c`` and the edges are measured from the line (the widths from it to the edges),
  ``e_l`` is the line's along-track error in centre-line metres (``e_perp / sigma``, ``sigma``
  the line's metres per centre-line metre), so that ``theta`` stays the centre line's progress
  (the race's, PaIML's and the Diff-MPCC's). In a hairpin tighter than the car's turning circle
  the line is a wider arc through the corridor; a tangent linearisation of the centre line there
  would turn by half a radian per metre and misplace the edges by metres.
* Viability: a 1 s horizon braking at 3.5 m/s^2 sees 3.5 m/s of speed reduction, far less than a
  hairpin after a straight needs. Soft rows at every stage after the first hold the plan in
  states that can go on: ``vx_i`` under the viability envelope (``MPCC.speed_envelope``: the
  corner speed of the line's curvature under ``profile_factor`` of the believed peak friction of
  the weaker axle, and of the steering rate for the line's curvature change, braked back at
  ``profile_factor`` of full braking; it tightens when the MHE's ``eta`` drops) and within
  ``tube`` of the line (the envelope is the line's), each with its slack and an exact (linear)
  penalty larger than ``T_h`` times the largest ``q_v`` of ``Q``. At every stage, because with
  a terminal row alone the plan keeps its speed and its place and moves only in its last
  stages, which it never reaches (before a hairpin it scrubbed speed by steering, cheaper in its
  cost than braking, and ended on the inside). The end state's edge rows are repeated for its
  position extrapolated ``terminal_lookahead`` seconds along the lateral velocity, so that no
  plan ends heading into an edge.
* Solvers: IPOPT with MUMPS (reference) and FATROP (fast path) on the same NLP, stage-wise
  ``[x_i, theta_i, ddelta_i, Fa_i/m, v_i, s_i, t_i]`` with the dynamics rows of each stage before
  its path rows and ``x_0`` fixed by equality rows at stage 0, the layout FATROP's manual structure
  detection needs (:mod:`admpcc.mpcc.formulation`). The NLP's functions are generated as C and
  compiled once (``compiled``, :mod:`admpcc.mpcc.codegen`); both solvers then evaluate the rows'
  Jacobian and the Lagrangian's Hessian assembled from per-stage SX derivatives (exact, fewer
  instructions than CasADi's derivatives of the whole graph), the middle stages several per
  vector instruction (:mod:`admpcc.mpcc.lanes`, behind the library's ``nlp_g``, ``nlp_jac_g``
  and ``nlp_hess_l``). FATROP also keeps its warm start
  near the solution (``mu_init = 1e-3``, ``bound_push = bound_frac = 1e-5``, barrier decrease
  factor 0.1), which saves iterations.
* Road parameters per stage: ``eta`` is a parameter of each stage of the compiled NLP, so that a
  controller can plan each stage with the friction expected where it will be (a friction map,
  :mod:`admpcc.grip`); :meth:`MPCC.solve` takes one ``eta`` for all stages or a function of
  ``theta``, evaluated at each stage's ``theta_bar`` and along the lap for the envelope.
* Failure: a solve that does not report success, or returns non-finite values, is replaced by the
  previous plan shifted by one stage and counted in ``failures``; the returned input is always
  finite and within the limits. A solve that ends after its ``deadline`` (:meth:`MPCC.solve`) is
  treated the same way, since its answer came too late to be applied, and counted in ``late``;
  IPOPT also stops itself after ``MPCCConfig.max_wall_time`` (FATROP has no such limit).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..defaults import ETA_GT
from ..model import NETA, NU, NX, ReferencePath
from ..model.envelope import Envelope
from ..model.line import driving_line
from ..model.twin import build_model, default_params
from . import lanes
from .codegen import compiled_library
from .formulation import NEND, NPC, NREF, NW, NZ, StageNLP
from .settings import MPCCConfig


def _clamp(value: float, bound: float) -> float:
    """``value`` limited to ``[-bound, bound]``, 0 if it is not a number."""
    return min(max(float(value), -bound), bound) if value == value else 0.0


@dataclass
class MPCCResult:
    """One solve: first input, plan, and solver report (``failures`` counts since ``reset``).
    ``success``: the plan is the solver's (converged, or ``capped``: stopped at its limit at an
    iterate that holds the constraint rows); else it is the shifted previous plan."""

    u0: np.ndarray
    v0: float
    x_pred: np.ndarray
    theta_pred: np.ndarray
    ref_xy: np.ndarray
    status: str
    solve_time_s: float
    iterations: int
    success: bool
    failures: int
    late: bool = False
    capped: bool = False  # the solver stopped at its limit and its iterate was used (``success``)


@dataclass
class _Plan:
    z: np.ndarray  # (T_h+1, NZ) stage states
    w: np.ndarray  # (T_h, NW) stage inputs
    end: np.ndarray  # (NEND,) slacks of stage T_h


class MPCC:
    """The MPCC of eq. 5, built once per track and configuration and solved many times."""

    def __init__(self, ref: ReferencePath, config: MPCCConfig = MPCCConfig(), params=None):
        self.ref = ref
        self.config = config
        self.line = driving_line(ref, config.line_settings) if config.line else None
        # The path the stages are linearised on: the driving line, or the centre line itself.
        self.path = ref if self.line is None else self.line["path"]
        self._inv_sigma = np.ones(ref.theta.size) if self.line is None else 1.0 / self.line["sigma"]
        self.params = default_params() if params is None else params
        self.limits = config.limits(self.params)
        self._model = build_model(self.params, config.dt, config.M)
        self.envelope = Envelope(ref, self.line, self.params, config)
        self._function_envelope = (None, None)  # (envelope_key, envelope) of the last eta function
        self._no_speed_limit = np.full(ref.theta.size, config.v_max)
        self._stage_starts = np.arange(config.T_h + 1) * (NZ + NW)  # in the packed variables
        self._build()
        self.failures = 0
        self.late = 0
        self.capped = 0  # plans taken from a solve stopped at its limit (_usable_at_limit)
        self._plan: _Plan | None = None
        self._multipliers = None  # (lam_x, lam_g) of the last successful solve
        self._fresh = False  # True while the plan is reset's guess, not yet shifted
        self._misses = 0  # failed solves in a row: the plan is that many shifts past its last solution

    # -- NLP ----------------------------------------------------------------------------------
    def _build(self) -> None:
        c, n = self.config, self.config.T_h
        stages = StageNLP(c, self.params, self._model.step)
        self._lbg, self._ubg = stages.lbg, stages.ubg
        self._row_offsets = np.cumsum([0] + stages.ng)  # first row of g of each stage
        self._lbx, self._ubx = self._variable_bounds()
        self._weights = np.array([c.r_ddelta, c.r_accel, *c.edge_slack, *c.speed_slack,
                                  *c.tyre_slack])
        self._nlp = {"x": stages.x, "p": stages.p, "f": stages.f, "g": stages.g}
        opts = {"print_time": False, "calc_lam_p": False}
        self._library = None
        if c.solver == "fatrop":
            opts.update(structure_detection="manual", N=n, nx=[NZ] * (n + 1),
                        nu=[NW] * n + [NEND], ng=stages.path_rows,
                        # Warm-start settings: see the module docstring.
                        fatrop={"print_level": 0, "max_iter": c.max_iter, "tol": c.tol,
                                "mu_init": 1e-3, "bound_push": 1e-5, "bound_frac": 1e-5,
                                "mu_linear_decrease_factor": 0.1})
        elif c.solver == "ipopt":
            opts["ipopt"] = {"print_level": 0, "sb": "yes", "max_iter": c.max_iter,
                             "tol": c.tol, "linear_solver": "mumps"}
            if c.max_wall_time is not None:
                opts["ipopt"]["max_wall_time"] = c.max_wall_time
        else:
            raise ValueError(f"unknown solver {c.solver!r}")
        solver = ca.nlpsol("mpcc", c.solver, self._nlp, {**opts, "expand": not c.compiled})
        if c.compiled:
            own = {k: solver.get_function(k) for k in ("nlp_jac_g", "nlp_hess_l")}
            faster = stages.derivative_functions(own)
            simd = lanes.source(stages, faster["nlp_jac_g"], faster["nlp_hess_l"])
            self._library = compiled_library(solver, faster, simd, lanes.ENTRY_POINTS)
            solver = ca.nlpsol("mpcc", c.solver, self._library, opts)
        self._solver = solver
        # The solver's inputs and outputs bound once to numpy arrays: a call with numpy
        # arguments converts each to a DM and back, a tenth of a FATROP solve.
        self._buffer, self._evaluate = solver.buffer()
        self._args = {name: np.zeros(solver.nnz_in(i)) for i, name in enumerate(solver.name_in())}
        self._res = {name: np.zeros(solver.nnz_out(i)) for i, name in enumerate(solver.name_out())}
        for i, a in enumerate(self._args.values()):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res.values()):
            self._buffer.set_res(i, memoryview(r))
        for name, bound in (("lbx", self._lbx), ("ubx", self._ubx), ("lbg", self._lbg), ("ubg", self._ubg)):
            self._args[name][:] = bound

    def _variable_bounds(self):
        c, n, lim = self.config, self.config.T_h, self.limits
        lz, uz = np.full(NZ, -np.inf), np.full(NZ, np.inf)
        lz[3], lz[6], uz[6] = c.vx_min, -lim["delta_max"], lim["delta_max"]
        lw = np.array([-lim["ddelta_max"], -lim["accel_max"], 0.0, 0.0, 0.0, 0.0, 0.0])
        uw = np.array([lim["ddelta_max"], lim["accel_max"], c.v_max, np.inf, np.inf, np.inf, np.inf])
        free = np.full(NZ, np.inf)  # x_0 is fixed by equality rows, not by bounds
        lbx = [-free, lw] + [lz, lw] * (n - 1) + [lz, np.zeros(NEND)]
        ubx = [free, uw] + [uz, uw] * (n - 1) + [uz, np.full(NEND, np.inf)]
        return np.concatenate(lbx), np.concatenate(ubx)

    def speed_envelope(self, eta) -> np.ndarray:
        """The viability envelope (m/s, on ``ref``'s grid) under the believed ``eta`` that the
        speed rows hold the plan under (:class:`admpcc.model.envelope.Envelope` of this
        configuration, on the driving line; one ``eta`` or one per grid point)."""
        return self.envelope(eta)

    def _speed_grid(self, eta) -> np.ndarray:
        """The speed rows' limit on ``ref``'s grid under ``eta`` (as for :meth:`solve`)."""
        if not self.config.speed_rows:
            return self._no_speed_limit
        if not callable(eta):
            return self.speed_envelope(eta)
        # A function of theta may say what its lap's values depend on (``envelope_key``, e.g.
        # admpcc.grip's): the envelope over the whole lap is then computed once per key.
        key = getattr(eta, "envelope_key", None)
        if key is None or key != self._function_envelope[0]:
            self._function_envelope = (key, self.speed_envelope(eta(self.ref.theta)))
        return self._function_envelope[1]

    # -- warm start ---------------------------------------------------------------------------
    def reset(self, x0, theta0: float) -> None:
        """Forget the previous plan; start from a coasting roll-out of ``x0`` along the line."""
        self._seed(x0, theta0)
        self.failures = self.late = self.capped = 0

    def _seed(self, x0, theta0: float) -> None:
        c, n = self.config, self.config.T_h
        z, w = np.zeros((n + 1, NZ)), np.zeros((n, NW))
        z[0, :NX], z[0, NX] = np.asarray(x0, dtype=float), theta0
        for i in range(n):
            w[i, 2] = max(z[i, 3], c.vx_min)
            z[i + 1, :NX] = self._model.step(z[i, :NX], np.zeros(NU), ETA_GT).full().ravel()
            z[i + 1, 3] = max(z[i + 1, 3], c.vx_min)
            z[i + 1, NX] = z[i, NX] + c.dt * w[i, 2]
        self._plan, self._fresh, self._misses = _Plan(z, w, np.zeros(NEND)), True, 0

    @staticmethod
    def _shifted(plan: _Plan) -> _Plan:
        """The plan one period later: stage ``i`` takes stage ``i + 1``; the new last stage is a
        linear extrapolation (cheaper than a model call, and the solver corrects it anyway)."""
        z = np.vstack([plan.z[1:], 2 * plan.z[-1] - plan.z[-2]])
        w = np.vstack([plan.w[1:], plan.w[-1:]])
        return _Plan(z, w, plan.end.copy())

    # -- the NLP, for tools built on the same problem ------------------------------------------
    def nlp(self) -> dict:
        """The NLP exactly as ``solve`` hands it to the solver (used by :mod:`admpcc.smoothed`).

        ``x, p, f, g``: CasADi MX expressions; ``lbx, ubx, lbg, ubg``: their bounds;
        ``nlp_f``, ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``: the Functions the solver
        evaluates (compiled when ``config.compiled``, the last two then assembled from the
        stage derivatives of :mod:`admpcc.mpcc.formulation`); ``library``: the compiled library's path
        (``None`` unless compiled); ``layout``: indices into ``x`` of the
        first input ``(ddelta, Fa / m)`` (``x_u0``), the first progress rate (``x_v0``), every
        stage's progress (``x_theta``) and the stage-0 state (``x_state0``), and into ``p`` of
        ``x0``, ``theta0``, ``q`` and every stage's ``eta`` (``p_x0`` ...); ``stages``: the stage structure
        (the first variable of each stage and the end, the stage state's size ``NZ``, the rows
        of ``g`` of each stage's dynamics, component by component, of the stage-0 rows
        that fix ``x_0, theta_0``, and the first row of each stage and the end).
        """
        n, k = self.config.T_h, NZ + NW
        rows = self._row_offsets
        layout = {"x_u0": np.array([NZ, NZ + 1]), "x_v0": NZ + 2,
                  "x_theta": self._stage_starts + NX, "x_state0": np.arange(NX),
                  "p_x0": np.arange(NX), "p_theta0": NX, "p_q": np.arange(NX + 1, NX + 4),
                  "p_eta": NPC + np.arange(NETA * (n + 1)),
                  "stages": {"offsets": np.append(self._stage_starts, n * k + NZ + NEND), "nx": NZ,
                             "dynamics": (rows[:n, None] + np.arange(NZ)).ravel(),
                             "initial": rows[0] + NZ + np.arange(NZ), "rows": rows}}
        functions = {k: self._solver.get_function(k)
                     for k in ("nlp_f", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")}
        return {**self._nlp, **functions, "lbx": self._lbx, "ubx": self._ubx, "lbg": self._lbg,
                "ubg": self._ubg, "layout": layout, "library": self._library}

    def plan_vector(self) -> np.ndarray:
        """The current plan as packed NLP variables (after ``solve``: its solution, or the
        shifted previous plan when it failed)."""
        return self._pack(self._plan)

    def plan_multipliers(self):
        """``(lam_x, lam_g)`` of the solver at the current plan (CasADi's signs), ``None`` when
        the last solve failed."""
        return self._multipliers

    def parameters(self, x0, theta0: float, q, eta, guess: np.ndarray) -> np.ndarray:
        """The parameter vector ``p`` that ``solve`` uses for ``x0, theta0, q, eta`` and the warm
        start ``guess`` (packed NLP variables, its progress taken relative to its stage 0);
        ``eta`` as for :meth:`solve`."""
        guess = np.asarray(guess, dtype=float)
        xy = self._stage_starts[1:]  # X of every stage state but the first (then Y, ..., theta)
        thbar = guess[self._stage_starts + NX] + (theta0 - guess[NX])
        # Linearise at the centre-line points nearest to the warm-start positions: the
        # warm-start theta itself runs ahead of the car by the lag error, which at the end of the
        # horizon is about q_v / (2 q_l dt) = 2.5 m with the default weights.
        thbar[1:] = self.path.refine(guess[xy], guess[xy + 1], thbar[1:])
        # The path shares ref's grid, so the grids of ref sample in the path's cells.
        ref = self.path.stage_rows(thbar, self._inv_sigma, self._speed_grid(eta))
        p = np.empty(NPC + thbar.size * NETA + ref.size)
        p[:NX], p[NX], p[NX + 1:NX + 4], p[NX + 4:NPC] = x0, theta0, q, self._weights
        stages = p[NPC:NPC + thbar.size * NETA].reshape(thbar.size, NETA)
        stages[:] = eta(np.mod(thbar, self.ref.length)) if callable(eta) else eta
        p[NPC + stages.size:] = ref.ravel()
        return p

    # -- solve --------------------------------------------------------------------------------
    def solve(self, x0, theta0: float, q=None, eta=None, deadline: float | None = None) -> MPCCResult:
        """Plan from state ``x0`` at progress ``theta0``; ``q`` and ``eta`` default to SPEC's.

        ``eta``: one (7,) for every stage, or a function of ``theta`` (an array of centre-line
        positions in ``[0, length)``) giving one ``eta`` per position (``(n, 7)``): each stage is
        then planned with the ``eta`` where it is, and the viability envelope with the ``eta``
        of every point of the lap (a friction map, :mod:`admpcc.grip`). ``deadline``: the
        ``time.perf_counter()`` by which the plan must exist; one that comes later is replaced
        by the shifted previous plan (``late`` in the result, counted in :attr:`late`)."""
        t_start = time.perf_counter()
        c, m = self.config, self.params.m
        q = np.asarray(c.q if q is None else q, dtype=float)
        eta = ETA_GT if eta is None else eta if callable(eta) else np.asarray(eta, dtype=float)
        # Below vx_min the model is not valid (with M_MPCC sub-steps RK4 turns unstable under
        # 1.35 m/s, see admpcc.model.twin): plan as if the car were at vx_min, which drives it back up.
        x0 = np.array(x0, dtype=float)
        x0[3] = max(x0[3], c.vx_min) if x0[3] == x0[3] else x0[3]
        if self._plan is None:
            self.reset(x0, theta0)
        elif self._misses >= c.T_h:
            # After T_h failures in a row every stage of the guess is an extrapolation of
            # extrapolations (speeds of -100 m/s, steering past its bounds were seen), from which
            # FATROP's restoration phase can loop without end: start again from the car.
            self._seed(x0, theta0)
        guess = self._plan if self._fresh else self._shifted(self._plan)
        self._fresh = False
        # Progress is kept relative to theta0, which makes the lap wrap-around invisible here.
        guess.z[:, NX] += theta0 - guess.z[0, NX]
        guess.z[0, :NX] = x0
        x_guess = self._pack(guess)
        p = self.parameters(x0, theta0, q, eta, x_guess)
        ref_xy = p[-(c.T_h + 1) * NREF:].reshape(c.T_h + 1, NREF)[:, :2]
        if np.all(np.isfinite(p)):
            self._args["x0"][:], self._args["p"][:] = x_guess, p
            self._evaluate()
            if self._buffer.ret() != 0:  # CasADi's own error, which a plain call raises
                raise RuntimeError(f"{c.solver}: the solver's evaluation failed (flag {self._buffer.ret()})")
            stats, sol_x = self._buffer.stats(), self._res["x"].copy()
        else:  # a NaN measurement or estimate: not worth a solver call
            stats, sol_x = {"return_status": "non-finite parameters"}, np.full(1, np.nan)
        converged = bool(stats.get("success", False)) and bool(np.all(np.isfinite(sol_x)))
        capped = not converged and self._usable_at_limit(stats, sol_x)
        success = converged or capped
        late = deadline is not None and time.perf_counter() > deadline
        if success and not late:
            self._plan, self._misses = self._unpack(sol_x), 0
            # A capped iterate is no optimum: its multipliers are not the sensitivities' (P_j's).
            self._multipliers = (self._res["lam_x"].copy(), self._res["lam_g"].copy()) if converged else None
            self.capped += capped
        else:
            self.failures += not success
            self.late += late
            self._misses += 1
            self._plan, self._multipliers = guess, None  # the shifted previous plan
        plan, lim = self._plan, self.limits
        u0 = np.array([_clamp(plan.w[0, 0], lim["ddelta_max"]),
                       m * _clamp(plan.w[0, 1], lim["accel_max"])])
        return MPCCResult(
            u0=u0, v0=float(plan.w[0, 2]), x_pred=plan.z[:, :NX].copy(),
            theta_pred=plan.z[:, NX].copy(), ref_xy=ref_xy,
            status=str(stats.get("return_status", "unknown")),
            solve_time_s=time.perf_counter() - t_start,
            iterations=int(stats.get("iter_count", -1)), success=success, failures=self.failures, late=late,
            capped=capped)

    def _usable_at_limit(self, stats: dict, sol_x: np.ndarray) -> bool:
        """Whether a solve that stopped at its iteration limit (or IPOPT's wall time) ended at an
        iterate whose constraint rows hold within ``config.accept_violation``: a plan as good as
        its rows say, where the alternative is the shifted plan of the step before."""
        c = self.config
        at_limit = (int(stats.get("iter_count", 0)) >= c.max_iter
                    or stats.get("return_status") in ("Maximum_Iterations_Exceeded", "Maximum_WallTime_Exceeded"))
        if not at_limit or not np.all(np.isfinite(sol_x)):
            return False
        g = self._res["g"]
        return float(np.max(np.maximum(self._lbg - g, g - self._ubg), initial=0.0)) <= c.accept_violation

    def _pack(self, plan: _Plan) -> np.ndarray:
        n = self.config.T_h
        body = np.concatenate([plan.z[:n], plan.w], axis=1).ravel()
        return np.concatenate([body, plan.z[n], plan.end])

    def _unpack(self, v: np.ndarray) -> _Plan:
        n, k = self.config.T_h, self.config.T_h * (NZ + NW)
        body = v[:k].reshape(n, NZ + NW)
        return _Plan(np.vstack([body[:, :NZ], v[k:k + NZ]]), body[:, NZ:], v[k + NZ:])
