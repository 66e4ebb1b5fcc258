"""The MPCC's NLP (paper eq. 5): stage functions, the whole problem, and its compiled form.

Notation as in :mod:`admpcc.mpcc`. The problem is stage-wise, the layout FATROP needs: variables
``[z_0, w_0, z_1, w_1, ..., z_T_h, end]`` with ``z_i = [x_i, theta_i]``,
``w_i = [ddelta_i, Fa_i / m, v_i, s_i, t_i]`` (edge and tyre slacks) and ``end`` the slacks of
stage ``T_h``; each stage's rows are its dynamics (``z_{i+1} - [x_i + g, theta_i + dt v_i]``)
followed by its path rows; ``x_0`` and ``theta_0`` are fixed by equality rows at stage 0.
Parameters ``p = [x0, theta0, q, eta, weights, v_lim, ref_0, ..., ref_T_h]`` with ``ref_i`` the
stage's linearised reference (``NREF`` values, see ``MPCC.parameters``).

Every stage is one CasADi SX Function of its own variables (three kinds: first, middle, last), and
the NLP calls them. The compiled solvers evaluate the Jacobian of the rows and the Hessian of the
Lagrangian assembled from per-stage SX derivatives (``StageNLP.derivative_functions``) instead
of CasADi's derivatives of the whole graph: the same exact values, in about half the instructions, because each stage's
derivative is one flat expression in its 13 variables, with no directions for ``eta`` (held fixed,
never differentiated) or for the other stages.
"""

from __future__ import annotations

import functools
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np

from admpcc.model import NU, NX

NZ = NX + 1  # stage state: vehicle state and theta
NW = NU + 3  # stage input: ddelta, Fa/m, v, edge slack, tyre slack
NEND = 3  # stage T_h's input: edge, speed and tyre slacks
NREF = 7  # per-stage reference: xc, yc, cos Phi, sin Phi, theta_bar, w_left, w_right
NPC = NX + 1 + 3 + 8 + 1  # stage parameters shared by all stages but eta: x0, theta0, q, weights, v_lim
_KINDS = ("first", "middle", "last")
# -O2 with the host's instructions (vector units, FMA): at theta 323.8 m of `admpcc bench label`
# a Hessian took 93 us against 115 us with -O1 and a Jacobian 60 against 67 us, for 12 s of gcc
# against 7 s (-O2 or -O3 alone gained 3 %). The cache key holds what "native" means here.
_CFLAGS = ("-O2",)
_NATIVE = "-march=native"


@functools.cache
def _native_target(cc: str) -> str | None:
    """The compiler's resolved target options for ``-march=native`` (instruction sets, tuning),
    or ``None`` where it has no such option."""
    try:
        return subprocess.run([cc, _NATIVE, "-Q", "--help=target"], capture_output=True, text=True,
                              check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return None


@functools.cache
def _links_vector_math(cc: str) -> bool:
    """Whether ``cc`` links against glibc's vector math library (``-lmvec``, :mod:`admpcc.lanes`)."""
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "main.c"
        src.write_text("int main(void) { return 0; }\n")
        try:
            return subprocess.run([cc, str(src), "-lmvec", "-o", str(Path(tmp) / "main")],
                                  capture_output=True).returncode == 0
        except OSError:
            return False


def _stage(kind: str, config, params, step):
    """Cost and rows ``(expr, lo, hi)`` of one stage of ``kind`` in SX, and its symbols."""
    c, m = config, params.m
    z, z_next = ca.SX.sym("z", NZ), ca.SX.sym("z_next", NZ)
    w = ca.SX.sym("w", NEND if kind == "last" else NW)
    pc, eta, ref = ca.SX.sym("pc", NPC), ca.SX.sym("eta", 7), ca.SX.sym("ref", NREF)
    x0p, th0p, qp = pc[:NX], pc[NX], pc[NX + 1:NX + 4]
    r_dd, r_acc, s_l1, s_l2, v_l1, v_l2, t_l1, t_l2 = (pc[NX + 4 + j] for j in range(8))
    vlim = pc[NPC - 1]
    xi, th = z[:NX], z[NX]
    xc, yc, cphi, sphi, thbar, wl, wr = (ref[j] for j in range(NREF))
    e_c = sphi * (xi[0] - xc) - cphi * (xi[1] - yc)
    e_l = -cphi * (xi[0] - xc) - sphi * (xi[1] - yc) + (th - thbar)
    s, s_t = (w[0], w[2]) if kind == "last" else (w[3], w[4])
    cost = qp[0] * e_c**2 + qp[1] * e_l**2 + s_l1 * s + s_l2 * s**2 + t_l1 * s_t + t_l2 * s_t**2
    rows = []
    if kind != "last":
        dd, acc, v = w[0], w[1], w[2]
        cost += -qp[2] * v + r_dd * dd**2 + r_acc * acc**2
        x_next = step(xi, ca.vertcat(dd, m * acc), eta)
        rows.append((z_next - ca.vertcat(x_next, th + c.dt * v), 0.0, 0.0))
    if kind == "first":
        rows += [(xi - x0p, 0.0, 0.0), (th - th0p, 0.0, 0.0)]
    else:
        # Slip angles as in admpcc.model, limited at the peak of D sin(C atan(B alpha)): beyond
        # it a tyre gives less grip, only scrub, which the plan would otherwise use as a brake.
        peak_r = c.slip_factor * ca.tan(np.pi / (2 * eta[1])) / eta[2]
        peak_f = c.slip_factor * ca.tan(np.pi / (2 * eta[4])) / eta[5]
        a_f = xi[6] - ca.atan2(xi[4] + params.lf * xi[5], xi[3])
        a_r = ca.atan2(params.lr * xi[5] - xi[4], xi[3])
        rows += [(e_c - s - wr, -np.inf, -c.boundary_margin),
                 (-e_c - s - wl, -np.inf, -c.boundary_margin),
                 (ca.vertcat(a_f, -a_f) - s_t - peak_f, -np.inf, 0.0),
                 (ca.vertcat(a_r, -a_r) - s_t - peak_r, -np.inf, 0.0)]
    if kind == "last":
        # Viability of the end state, which a 1 s horizon cannot see past: slow enough to brake
        # for every corner ahead, and not heading into an edge (its lateral position
        # extrapolated by terminal_lookahead seconds stays on the track).
        s_v = w[1]
        cost += v_l1 * s_v + v_l2 * s_v**2
        dpsi = xi[2] - ca.atan2(sphi, cphi)
        e_look = e_c - c.terminal_lookahead * (xi[3] * ca.sin(dpsi) + xi[4] * ca.cos(dpsi))
        rows += [(xi[3] - s_v - vlim, -np.inf, 0.0),
                 (e_look - s - wr, -np.inf, -c.boundary_margin),
                 (-e_look - s - wl, -np.inf, -c.boundary_margin)]
    return (z, w, z_next, pc, eta, ref), cost, rows


class StageNLP:
    """The NLP of :mod:`admpcc.mpcc` for one configuration: MX expressions, bounds, the per-stage
    row counts (``ng``: all, ``path_rows``: without the dynamics) and
    (``derivative_functions``) the compiled solvers' derivative functions."""

    def __init__(self, config, params, step):
        self.config, n = config, config.T_h
        self._cost, self._rows, self._jac, self._hess = {}, {}, {}, {}
        self._ng, self._bounds = {}, {}
        for kind in _KINDS:
            syms, cost, rows = _stage(kind, config, params, step)
            g = ca.vertcat(*[e for e, _, _ in rows])
            # cse: each sine once in the C (a middle stage's Jacobian called sin 108 times, 45
            # with it; its Hessian 213): gcc merged the scalar calls itself, not the vector
            # math library's of admpcc.lanes.
            diff = {"is_diff_in": [True, True, True, True, False, True], "cse": True}
            names = ["z", "w", "z_next", "pc", "eta", "ref"]
            # Cost and rows apart: the objective and its gradient then skip the dynamics.
            self._cost[kind] = ca.Function(f"stage_{kind}_cost", list(syms), [cost], names,
                                           ["cost"], diff)
            self._rows[kind] = ca.Function(f"stage_{kind}_rows", list(syms), [g], names, ["g"],
                                           diff)
            zw = ca.vertcat(syms[0], syms[1])
            sigma, lam = ca.SX.sym("sigma"), ca.SX.sym("lam", g.numel())
            hess, grad = ca.hessian(sigma * config.cost_scale * cost + ca.dot(lam, g), zw)
            self._jac[kind] = ca.Function(f"stage_{kind}_jac", list(syms), [g, ca.jacobian(g, zw)],
                                          names, ["g", "jac"], diff)
            self._hess[kind] = ca.Function(f"stage_{kind}_hess", [*syms, sigma, lam], [grad, hess],
                                           [*names, "sigma", "lam"], ["grad", "hess"], {"cse": True})
            self._ng[kind] = g.numel()
            self._bounds[kind] = (np.concatenate([[lo] * e.numel() for e, lo, _ in rows]),
                                  np.concatenate([[hi] * e.numel() for e, _, hi in rows]))
        self.kinds = ["first"] + ["middle"] * (n - 1) + ["last"]
        self.z = [ca.MX.sym(f"z{i}", NZ) for i in range(n + 1)]
        self.w = [ca.MX.sym(f"w{i}", NW if i < n else NEND) for i in range(n + 1)]
        self.x = ca.vertcat(*[ca.vertcat(self.z[i], self.w[i]) for i in range(n + 1)])
        x0p, th0p, qp = ca.MX.sym("x0", NX), ca.MX.sym("theta0"), ca.MX.sym("q", 3)
        self.eta, wp, vlim = ca.MX.sym("eta", 7), ca.MX.sym("weights", 8), ca.MX.sym("v_lim")
        self.ref = ca.MX.sym("ref", NREF, n + 1)
        self.pc = ca.vertcat(x0p, th0p, qp, wp, vlim)
        self.p = ca.vertcat(x0p, th0p, qp, self.eta, wp, vlim, ca.vec(self.ref))
        stages = list(enumerate(self.kinds))
        self.f = config.cost_scale * sum(self._cost[k](*self._args(i)) for i, k in stages)
        self.g = ca.vertcat(*[self._rows[k](*self._args(i)) for i, k in stages])
        self.ng = [self._ng[k] for k in self.kinds]  # rows per stage
        self.path_rows = [k - NZ for k in self.ng[:-1]] + self.ng[-1:]  # FATROP's ng
        self.lbg = np.concatenate([self._bounds[k][0] for k in self.kinds])
        self.ubg = np.concatenate([self._bounds[k][1] for k in self.kinds])

    def _args(self, i: int):
        z_next = self.z[i + 1] if i < self.config.T_h else ca.MX.zeros(NZ)
        return self.z[i], self.w[i], z_next, self.pc, self.eta, self.ref[:, i]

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
            g_i, jac_i = self._jac[kind](*self._args(i))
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
            grad_i, hess_i = self._hess[kind](*self._args(i), lam_f, lam_i)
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


def compiled_library(solver: ca.Function, replace: dict | None = None, extra: str = "") -> str:
    """Shared library with ``solver``'s NLP functions (those in ``replace`` substituted) and the C
    source ``extra`` (:func:`admpcc.lanes.source`), compiled once per distinct C source.

    The NLP depends on the horizon, model and vehicle only (track, weights and eta are
    parameters), so one library serves every track. Cache: ``$ADMPCC_CACHE/mpcc``, default
    ``${XDG_CACHE_HOME:-~/.cache}/admpcc/mpcc`` (as ``admpcc.tracks``); compiler: ``$CC`` or gcc.
    """
    replace = replace or {}
    # The file name prefixes the library's symbols; the Rust core (casadi.rs) checks its
    # mpcc_nlp_casadi_int_size before calling the functions in place.
    gen = ca.CodeGenerator("mpcc_nlp.c", {"with_header": False})
    gen.add(solver.oracle())
    for name in solver.get_function():
        gen.add(replace.get(name) or solver.get_function(name))
    xdg = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    cache = Path(os.environ.get("ADMPCC_CACHE") or Path(xdg) / "admpcc") / "mpcc"
    cc = os.environ.get("CC", "gcc")
    target = _native_target(cc)
    flags = [*_CFLAGS, _NATIVE] if target is not None else list(_CFLAGS)
    libs = ["-lm"]
    if _links_vector_math(cc):
        libs.insert(0, "-lmvec")
    else:  # admpcc.lanes calls the scalar libm lane by lane
        flags.append("-DLANES_SCALAR_MATH")
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(gen.generate(tmp + os.sep))
        more = Path(tmp) / "mpcc_lanes.c"
        more.write_text(extra)
        # A cache shared by machines of other CPUs (a cluster's home directory) must not hand
        # them a library with instructions they lack.
        key = src.read_bytes() + extra.encode() + " ".join(flags + libs).encode() + (target or "").encode()
        digest = hashlib.sha256(key).hexdigest()
        lib = cache / f"mpcc_{digest[:20]}.so"
        if not lib.exists():
            cache.mkdir(parents=True, exist_ok=True)
            part = lib.with_suffix(f".{os.getpid()}.part")  # parallel builds must not collide
            done = subprocess.run([cc, *flags, "-shared", "-fPIC", str(src), str(more), "-o", str(part), *libs],
                                  capture_output=True, text=True)
            if done.returncode != 0:
                raise RuntimeError(f"{cc} could not compile the MPCC's library:\n{done.stderr[-2000:]}")
            os.replace(part, lib)
    return str(lib)
