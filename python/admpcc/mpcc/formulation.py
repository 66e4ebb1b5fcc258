"""The MPCC's NLP (paper eq. 5) stage by stage: the stage functions and the whole problem.

Notation as in :mod:`admpcc.mpcc`. The problem is stage-wise, the layout FATROP needs: variables
``[z_0, w_0, z_1, w_1, ..., z_T_h, end]`` with ``z_i = [x_i, theta_i]``,
``w_i = [ddelta_i, Fa_i / m, v_i, s_i, t_i, u_i, n_i]`` (edge, tyre, speed and tube slacks) and ``end`` the slacks of
stage ``T_h`` (edge, speed, tyre, tube); each stage's rows are its dynamics (``z_{i+1} - [x_i + g, theta_i + dt v_i]``)
followed by its path rows; ``x_0`` and ``theta_0`` are fixed by equality rows at stage 0.
Parameters ``p = [x0, theta0, q, weights, eta_0, ..., eta_T_h, ref_0, ..., ref_T_h]`` with
``eta_i`` the road parameters stage ``i`` is planned with (one ``eta`` for the whole horizon is
``T_h + 1`` equal copies) and ``ref_i`` the stage's linearised reference (``NREF`` values, see
:meth:`admpcc.mpcc.MPCC.parameters`).

Every stage is one CasADi SX Function of its own variables (three kinds: first, middle, last), and
the NLP calls them. The compiled solvers evaluate the Jacobian of the rows and the Hessian of the
Lagrangian assembled from per-stage SX derivatives (``StageNLP.derivative_functions``) instead
of CasADi's derivatives of the whole graph: the same exact values, in about half the instructions, because each stage's
derivative is one flat expression in its 13 variables, with no directions for ``eta`` (held fixed,
never differentiated) or for the other stages. In the compiled library these assembled functions
give the interface (patterns, names) and :mod:`admpcc.mpcc.lanes` the values.
"""


from __future__ import annotations

import casadi as ca
import numpy as np

from ..model import NETA, NU, NX
from ..model.reference import contour_lag
from ..model.vehicle import peak_slip, slip_angles

NZ = NX + 1  # stage state: vehicle state and theta
NW = NU + 5  # stage input: ddelta, Fa/m, v, edge, tyre, speed and tube slacks
NEND = 4  # stage T_h's input: edge, speed, tyre and tube slacks
NREF = 9  # per stage: xc, yc, cos Phi, sin Phi, theta_bar, w_left, w_right, 1 / sigma, v_lim
NPC = NX + 1 + 3 + 8  # stage parameters shared by all stages but eta: x0, theta0, q, weights
_KINDS = ("first", "middle", "last")


def _stage(kind: str, config, params, step):
    """Cost and rows ``(expr, lo, hi)`` of one stage of ``kind`` in SX, and its symbols."""
    c, m = config, params.m
    z, z_next = ca.SX.sym("z", NZ), ca.SX.sym("z_next", NZ)
    w = ca.SX.sym("w", NEND if kind == "last" else NW)
    pc, eta, ref = ca.SX.sym("pc", NPC), ca.SX.sym("eta", NETA), ca.SX.sym("ref", NREF)
    x0p, th0p, qp = pc[:NX], pc[NX], pc[NX + 1:NX + 4]
    r_dd, r_acc, s_l1, s_l2, v_l1, v_l2, t_l1, t_l2 = (pc[NX + 4 + j] for j in range(8))
    xi, th = z[:NX], z[NX]
    xc, yc, cphi, sphi, thbar, wl, wr, inv_sigma, vlim = (ref[j] for j in range(NREF))
    e_c, e_perp = contour_lag(xi[0], xi[1], xc, yc, cphi, sphi)
    e_l = e_perp * inv_sigma + (th - thbar)  # in centre-line metres, like theta
    s, s_v, s_t, s_n = (w[0], w[1], w[2], w[3]) if kind == "last" else (w[3], w[5], w[4], w[6])
    cost = (qp[0] * e_c**2 + qp[1] * e_l**2 + s_l1 * s + s_l2 * s**2 + t_l1 * s_t + t_l2 * s_t**2
            + v_l1 * (s_v + s_n) + v_l2 * (s_v**2 + s_n**2))
    rows = []
    if kind != "last":
        dd, acc, v = w[0], w[1], w[2]
        cost += -qp[2] * v + r_dd * dd**2 + r_acc * acc**2
        x_next = step(xi, ca.vertcat(dd, m * acc), eta)
        rows.append((z_next - ca.vertcat(x_next, th + c.dt * v), 0.0, 0.0))
    if kind == "first":
        rows += [(xi - x0p, 0.0, 0.0), (th - th0p, 0.0, 0.0)]
    else:
        # Slip angles limited at the peak of D sin(C atan(B alpha)): beyond it a tyre gives less
        # grip, only scrub, which the plan would otherwise use as a brake.
        peak_r = peak_slip(eta[1], eta[2], ca.tan, c.slip_factor)
        peak_f = peak_slip(eta[4], eta[5], ca.tan, c.slip_factor)
        a_f, a_r = slip_angles(xi, params, ca.atan2)
        rows += [(e_c - s - wr, -np.inf, -c.boundary_margin),
                 (-e_c - s - wl, -np.inf, -c.boundary_margin),
                 (ca.vertcat(a_f, -a_f) - s_t - peak_f, -np.inf, 0.0),
                 (ca.vertcat(a_r, -a_r) - s_t - peak_r, -np.inf, 0.0),
                 # Viability, at every stage and not only the last (or the plan keeps its speed
                 # and its place and moves only in its last stages, which it never reaches):
                 # under the envelope and, with the driving line, near it (the envelope is the
                 # line's). A slack each: a shared one let a plan off the tube go over the
                 # envelope for free.
                 (xi[3] - s_v - vlim, -np.inf, 0.0)]
        if c.line and c.tube is not None:
            rows.append((ca.vertcat(e_c, -e_c) - s_n, -np.inf, c.tube))
    if kind == "last":
        # The end state, which a 1 s horizon cannot see past, not heading into an edge: its
        # lateral position extrapolated by terminal_lookahead seconds stays on the track.
        dpsi = xi[2] - ca.atan2(sphi, cphi)
        e_look = e_c - c.terminal_lookahead * (xi[3] * ca.sin(dpsi) + xi[4] * ca.cos(dpsi))
        rows += [(e_look - s - wr, -np.inf, -c.boundary_margin),
                 (-e_look - s - wl, -np.inf, -c.boundary_margin)]
    return (z, w, z_next, pc, eta, ref), cost, rows


class StageNLP:
    """The NLP of :mod:`admpcc.mpcc` for one configuration.

    ``x, p, f, g``: the whole problem's MX variables, parameters, cost and rows, ``lbg, ubg``
    the rows' bounds; ``kinds``: each stage's kind (``first``, ``middle`` or ``last``);
    ``ng``: rows per stage, ``path_rows``: the same without the dynamics (FATROP's ``ng``);
    ``rows[kind]``: a stage's SX rows, ``jac[kind]`` and ``hess[kind]``: the same and their
    Jacobian in its variables ``[z_i, w_i]``, and the gradient and Hessian of its Lagrangian;
    ``args(i)``: the MX arguments of stage ``i``'s functions; ``derivative_functions``: the
    compiled solvers' Jacobian and Hessian assembled from the stages."""

    def __init__(self, config, params, step):
        self.config, n = config, config.T_h
        self._cost, self.rows, self.jac, self.hess = {}, {}, {}, {}
        self._ng, self._bounds = {}, {}
        for kind in _KINDS:
            syms, cost, rows = _stage(kind, config, params, step)
            g = ca.vertcat(*[e for e, _, _ in rows])
            # cse: each sine once in the C; gcc merges repeated scalar calls itself, but not the
            # vector math library's calls of admpcc.mpcc.lanes.
            diff = {"is_diff_in": [True, True, True, True, False, True], "cse": True}
            names = ["z", "w", "z_next", "pc", "eta", "ref"]
            # Cost and rows apart: the objective and its gradient then skip the dynamics.
            self._cost[kind] = ca.Function(f"stage_{kind}_cost", list(syms), [cost], names,
                                           ["cost"], diff)
            self.rows[kind] = ca.Function(f"stage_{kind}_rows", list(syms), [g], names, ["g"],
                                           diff)
            zw = ca.vertcat(syms[0], syms[1])
            sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
            hess, grad = ca.hessian(sigma * config.cost_scale * cost + ca.dot(lam, g), zw)
            self.jac[kind] = ca.Function(f"stage_{kind}_jac", list(syms), [g, ca.jacobian(g, zw)],
                                          names, ["g", "jac"], diff)
            self.hess[kind] = ca.Function(f"stage_{kind}_hess", [*syms, sigma, lam], [grad, hess],
                                           [*names, "sigma", "lam"], ["grad", "hess"], {"cse": True})
            self._ng[kind] = g.numel()
            self._bounds[kind] = (np.concatenate([[lo] * e.numel() for e, lo, _ in rows]),
                                  np.concatenate([[hi] * e.numel() for e, _, hi in rows]))
        self.kinds = ["first"] + ["middle"] * (n - 1) + ["last"]
        self.z = [ca.MX.sym(f"z{i}", NZ) for i in range(n + 1)]
        self.w = [ca.MX.sym(f"w{i}", NW if i < n else NEND) for i in range(n + 1)]
        self.x = ca.vertcat(*[ca.vertcat(self.z[i], self.w[i]) for i in range(n + 1)])
        x0p, th0p, qp = ca.MX.sym("x0", NX), ca.MX.sym("theta0"), ca.MX.sym("q", 3)
        self.eta, wp = ca.MX.sym("eta", NETA, n + 1), ca.MX.sym("weights", 8)
        self.ref = ca.MX.sym("ref", NREF, n + 1)
        self.pc = ca.vertcat(x0p, th0p, qp, wp)
        self.p = ca.vertcat(self.pc, ca.vec(self.eta), ca.vec(self.ref))
        stages = list(enumerate(self.kinds))
        self.f = config.cost_scale * sum(self._cost[k](*self.args(i)) for i, k in stages)
        self.g = ca.vertcat(*[self.rows[k](*self.args(i)) for i, k in stages])
        self.ng = [self._ng[k] for k in self.kinds]  # rows per stage
        self.path_rows = [k - NZ for k in self.ng[:-1]] + self.ng[-1:]  # FATROP's ng
        self.lbg = np.concatenate([self._bounds[k][0] for k in self.kinds])
        self.ubg = np.concatenate([self._bounds[k][1] for k in self.kinds])

    def args(self, i: int):
        """``(z_i, w_i, z_{i+1}, shared parameters, eta, ref_i)`` of stage ``i`` in ``x`` and ``p``
        (``z_{i+1}`` is zero for the last stage)."""
        z_next = self.z[i + 1] if i < self.config.T_h else ca.MX.zeros(NZ)
        return self.z[i], self.w[i], z_next, self.pc, self.eta[:, i], self.ref[:, i]

    def derivative_functions(self, like: dict) -> dict:
        """``nlp_jac_g`` and ``nlp_hess_l`` from the stage derivatives, with the names and I/O
        of the solver's own ``like[name]``: the rows' Jacobian is block bidiagonal (a stage's
        rows depend on its variables, and its dynamics on ``z_{i+1}`` through ``+I``) and the
        Lagrangian's Hessian block diagonal (FATROP: gradient and full Hessian; IPOPT: the
        upper triangle alone)."""
        n, kinds = self.config.T_h, self.kinds
        width = [NZ + (NW if i < n else NEND) for i in range(n + 1)]
        link = ca.DM.eye(NZ)
        g_parts, blocks = [], []
        for i, kind in enumerate(kinds):
            g_i, jac_i = self.jac[kind](*self.args(i))
            g_parts.append(g_i)
            row = [ca.MX(self._ng[kind], width[j]) for j in range(n + 1)]
            row[i] = jac_i
            if i < n:
                row[i + 1] = ca.MX(ca.diagcat(link, ca.DM(self._ng[kind] - NZ, width[i + 1] - NZ)))
            blocks.append(row)
        lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", self.g.numel())
        offsets = np.cumsum([0] + self.ng)
        grads, hessians = [], []
        for i, kind in enumerate(kinds):
            lam_i = lam_g[int(offsets[i]):int(offsets[i + 1])]
            grad_i, hess_i = self.hess[kind](*self.args(i), lam_f, lam_i)
            if i > 0:  # z_i enters the previous stage's dynamics rows as +I
                grad_i += ca.vertcat(lam_g[int(offsets[i - 1]):int(offsets[i - 1]) + NZ],
                                     ca.MX(width[i] - NZ, 1))
            grads.append(grad_i)
            hessians.append(hess_i)
        jac, hess = like["nlp_jac_g"], like["nlp_hess_l"]
        hess_out = [ca.vertcat(*grads), ca.diagcat(*hessians)]
        if hess.n_out() == 1:
            hess_out = [ca.triu(hess_out[1])]
        return {
            "nlp_jac_g": ca.Function("nlp_jac_g", [self.x, self.p],
                                     [ca.vertcat(*g_parts), ca.blockcat(blocks)],
                                     jac.name_in(), jac.name_out()),
            "nlp_hess_l": ca.Function("nlp_hess_l", [self.x, self.p, lam_f, lam_g], hess_out,
                                      hess.name_in(), hess.name_out()),
        }
