"""The MPCC's stage derivatives evaluated several stages at once (SIMD lanes), for the solvers'
iterations (FATROP, IPOPT) and the ``P_j`` Newton iteration of the Rust core
(``rust/sim/src/casadi.rs``).

The rows' Jacobian and the Lagrangian's Hessian of the NLP are assembled from per-stage SX
functions (:class:`admpcc.mpcc.formulation.StageNLP`), and all middle stages share one. Its generated C
is straight-line code on scalar temporaries; :func:`_vectorise` rewrites it with every temporary
a vector of ``LANES`` doubles (GCC and Clang vector extensions), so that one call evaluates
``LANES`` stages in vector instructions: 8 with AVX-512, 4 with AVX2, else 2 (what the compiler
is allowed: :mod:`admpcc.mpcc.codegen`, ``ADMPCC_SIMD``). Sines, cosines
and arctangents go to glibc's vector math library (libmvec, within 4 ulp) on x86-64 with
glibc >= 2.35, else to the scalar libm lane by lane. The first stage's Hessian takes an idle
middle lane where it is the middle stages' with zero multipliers on their path rows, and its
gradient that one's plus the initial rows' constant ``J' lam`` (checked at random points,
:func:`_first_as_middle`); the other first- and last-stage derivatives keep CasADi's scalar
functions.

``lanes_jac_g(x, p, g, jac)`` and ``lanes_hess_l(x, p, sigma, lam, grad, hess)`` (C) give the
nonzeros of the stage-assembled ``nlp_jac_g`` and of the last output of ``nlp_hess_l`` in their
sparsity patterns, and the Lagrangian's gradient in ``x`` (dense), to about 1e-15 relative; a
NULL output is skipped. ``lanes_g(x, p, g)`` gives the rows alone (the stages' row functions,
without the Jacobian's work). Each stage's inputs are gathered and its outputs scattered by
index tables built here from the NLP's own expressions (:func:`_gather`) and patterns, and
checked to give every nonzero once. The library's ``nlp_g``, ``nlp_jac_g`` and ``nlp_hess_l``,
which the solvers call, run these (:data:`ENTRY_POINTS`). gcc takes longer for the library with
the lanes, once per cache.
"""

from __future__ import annotations

import re
import warnings

import casadi as ca
import numpy as np

from .. import _sim
from ..model import eta_from_mu

LANES_G = "lanes_g"
"""``int lanes_g(const double* x, const double* p, double* g)``: the rows alone."""
ENTRY_POINTS = {"nlp_g": "lanes_nlp_g", "nlp_jac_g": "lanes_nlp_jac_g", "nlp_hess_l": "lanes_nlp_hess_l"}
"""CasADi's entry points of the compiled library and the functions of :func:`source` that their
bodies call instead (:func:`admpcc.mpcc.codegen.compiled_library`'s ``redirect``)."""

_LANE_MATH = ("sin", "cos", "tan", "atan", "atan2", "casadi_sq")  # each has a v<name> below
_CALL = re.compile(r"\b(" + "|".join(_LANE_MATH) + r")\(")
_VECTOR = r"""
#include <math.h>
#include <string.h>
#if defined(__AVX512F__)
#define LANES 8
#define MVEC(n, v) _ZGVeN8##v##_##n
#elif defined(__AVX2__)
#define LANES 4
#define MVEC(n, v) _ZGVdN4##v##_##n
#else
#define LANES 2
#define MVEC(n, v) _ZGVbN2##v##_##n
#endif
typedef double lanes_v __attribute__((vector_size(8 * LANES)));
#define BC(c) ((lanes_v){} + (double)(c))
static inline lanes_v LD(const double* p) { lanes_v v; memcpy(&v, p, sizeof v); return v; }
static inline void ST(double* p, lanes_v v) { memcpy(p, &v, sizeof v); }
static inline lanes_v vsq(lanes_v x) { return x * x; }
#if defined(__x86_64__) && defined(__GLIBC__) && !defined(LANES_SCALAR_MATH)
#if __GLIBC_PREREQ(2, 35)
#define LANES_MVEC
#endif
#endif
#ifdef LANES_MVEC
lanes_v MVEC(sin, v)(lanes_v); lanes_v MVEC(cos, v)(lanes_v); lanes_v MVEC(tan, v)(lanes_v);
lanes_v MVEC(atan, v)(lanes_v); lanes_v MVEC(atan2, vv)(lanes_v, lanes_v);
#define UNARY(f) static inline lanes_v v##f(lanes_v x) { return MVEC(f, v)(x); }
static inline lanes_v vatan2(lanes_v y, lanes_v x) { return MVEC(atan2, vv)(y, x); }
#else
#define UNARY(f) static inline lanes_v v##f(lanes_v x) { \
  lanes_v r; for (int k = 0; k < LANES; k++) r[k] = f(x[k]); return r; }
static inline lanes_v vatan2(lanes_v y, lanes_v x) {
  lanes_v r; for (int k = 0; k < LANES; k++) r[k] = atan2(y[k], x[k]); return r; }
#endif
UNARY(sin) UNARY(cos) UNARY(tan) UNARY(atan)
"""
_RUN = r"""
typedef int (*lanes_fn)(const double**, double**, long long*, double*, int);
/* Stages s of one kind, `lanes` at a time (padding lanes repeat the last stage): input k of
   stage s is src[in[k][s * in_n[k] + j]], output k goes to dst[out_to[k]][out[k][...]] (< 0:
   not wanted; a NULL dst: the caller wants none of that output). */
static void lanes_run(lanes_fn f, int lanes, int n, int n_in, const int* in_n, const int* const* in,
                      const char* shared, int n_out, const int* out_n, const int* const* out,
                      const int* out_to, const double* src, double** dst, double* w) {
  double buf_in[LANES_IN * LANES], buf_out[LANES_OUT * LANES];
  const double* arg[8]; double* res[4];
  for (int b = 0; b < n; b += lanes) {
    double* p = buf_in;
    for (int k = 0; k < n_in; k++) {
      arg[k] = p;
      for (int j = 0; j < in_n[k]; j++) {
        if (shared[k]) { *p++ = src[in[k][j]]; continue; }
        for (int l = 0; l < lanes; l++) {
          int s = b + l < n ? b + l : n - 1;
          *p++ = src[in[k][s * in_n[k] + j]];
        }
      }
    }
    double* q = buf_out;
    for (int k = 0; k < n_out; k++) { res[k] = q; q += out_n[k] * lanes; }
    f(arg, res, 0, w, 0);
    for (int k = 0; k < n_out; k++) {
      double* d = dst[out_to[k]];
      if (!d) continue;
      for (int l = 0; l < lanes && b + l < n; l++)
        for (int j = 0; j < out_n[k]; j++) {
          int t = out[k][(b + l) * out_n[k] + j];
          if (t >= 0) d[t] = res[k][j * lanes + l];
        }
    }
  }
}
"""


def _vectorise(code: str, name: str, shared: set, keep: set) -> str:
    """CasADi's C for one SX function (``static int casadi_fN(...) { ... }``) as a function
    ``name`` on ``LANES`` stages: input ``k`` holds value ``j`` of lane ``l`` at ``j * LANES + l``
    (inputs in ``shared``: one value for all lanes, at ``j``); only outputs in ``keep`` are
    written. Raises ``ValueError`` on a statement it does not know."""
    body = code[code.index("{") + 1: code.rindex("return 0;")]
    out = []
    for line in filter(None, (s.strip() for s in body.splitlines())):
        if line.startswith("casadi_real "):
            out.append("lanes_v " + line[len("casadi_real "):])
        elif m := re.fullmatch(r"(a\d+)=arg\[(\d+)\]\? arg\[\2\]\[(\d+)\] : 0;", line):
            a, k, j = m.group(1), int(m.group(2)), int(m.group(3))
            out.append(f"{a}=BC(arg[{k}][{j}]);" if k in shared else f"{a}=LD(arg[{k}]+{j}*LANES);")
        elif m := re.fullmatch(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[(\d+)\]=(a\d+);", line):
            if int(m.group(1)) in keep:
                out.append(f"ST(res[{m.group(1)}]+{m.group(2)}*LANES,{m.group(3)});")
        elif m := re.fullmatch(r"(a\d+)=(-?[0-9.]+(?:e[-+]?\d+)?);", line):
            out.append(f"{m.group(1)}=BC({m.group(2)});")
        elif re.fullmatch(r"a\d+=[-+*/(),.\w]+;", line) and all(
                re.fullmatch(r"a\d+", w) or w in _LANE_MATH for w in re.findall(r"\b[a-z_]\w*", line)):
            out.append(re.sub(_CALL, lambda c: "v" + c.group(1).removeprefix("casadi_") + "(", line))
        else:
            raise ValueError(f"{name}: cannot vectorise {line!r}")
    head = f"static int {name}(const double** arg, double** res, long long* iw, double* w, int mem) {{"
    return "\n  ".join([head, *out, "return 0;"]) + "\n}\n"


def _body(fn: ca.Function) -> str:
    """CasADi's C for the SX function ``fn`` alone: its one ``static int casadi_f0``."""
    code = ca.CodeGenerator("lanes_body.c", {"with_header": False})
    code.add(fn)
    text = code.dump()
    start = text.index("static int casadi_f0(")
    return text[start:text.index("\n}\n", start) + 3]


def _gather(stages, i: int, sigma, lam) -> list:
    """Where each input of stage ``i``'s derivative functions lives in
    ``src = [x, p, sigma, lam, 0]`` (the NLP's variables and parameters, the Hessian's cost
    weight and multipliers on ``g``): one index array per input, from the stage's own arguments
    (``StageNLP.args``) evaluated on the indices (a structural zero: the final 0)."""
    rows = np.cumsum([0] + stages.ng)
    srcs = [stages.x, stages.p, sigma, lam]
    args = [*stages.args(i), sigma, lam[int(rows[i]):int(rows[i + 1])]]
    n = sum(s.numel() for s in srcs)
    marks = np.split(np.arange(1.0, n + 1), np.cumsum([s.numel() for s in srcs])[:-1])
    values = ca.Function("where", srcs, args)(*marks)
    return [np.where(v == 0, n, v - 1) for v in (np.asarray(v).ravel().astype(int) for v in values)]


def _positions(sp: ca.Sparsity) -> dict:
    """``(row, col) -> nonzero index`` of a CasADi sparsity pattern."""
    rows, cols = sp.get_triplet()
    return {(r, c): k for k, (r, c) in enumerate(zip(rows, cols))}


def _table(name: str, values) -> str:
    values = np.asarray(values, dtype=int).ravel()
    return f"static const int {name}[{max(values.size, 1)}] = {{{','.join(map(str, values)) or '0'}}};\n"


def _first_as_middle(stages, n_dynamics: int):
    """The first stage's rows past its ``n_dynamics`` dynamics rows (they fix ``x_0`` and
    ``theta_0``) as a constant dense Jacobian ``J`` in ``[z_0, w_0]``, where the first stage's
    Hessian is the middle stages' with zero multipliers on their path rows and its gradient that
    one's plus ``J' lam`` (at random points): then stage 0 takes an idle middle lane. Else
    ``None``."""
    first, middle, jac = stages.hess["first"], stages.hess["middle"], stages.jac["first"]
    if any(first.sparsity_in(k) != middle.sparsity_in(k) for k in range(first.n_in() - 1)):
        return None
    rng = np.random.default_rng(0)
    rows = None
    for _ in range(3):
        args = [rng.uniform(0.5, 1.5, first.nnz_in(k)) for k in range(first.n_in())]
        args[4] = eta_from_mu(rng.uniform(0.6, 1.2))  # tan(pi / (2 eta)) is finite for these
        lam = np.zeros(middle.nnz_in(7))
        lam[:n_dynamics] = args[7][:n_dynamics]
        (ga, ha), (gb, hb) = ([np.array(ca.DM(o)) for o in f(*x)]
                              for f, x in ((first, args), (middle, [*args[:7], lam])))
        j = np.array(ca.DM(jac(*args[:6])[1]))[n_dynamics:]
        if rows is not None and not np.array_equal(j, rows):
            return None
        rows, gb = j, gb.ravel() + j.T @ args[7][n_dynamics:]
        for a, b in ((ha, hb), (ga.ravel(), gb)):
            if not np.allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(a).max()):
                return None
    return rows


def _kind(stages, where, family: str, kind: str, outputs, scalar, stage: list) -> tuple[str, list]:
    """Tables and the ``lanes_run`` calls of one derivative ``family`` ("jac" or "hess") of
    ``kind`` on the stages ``stage`` (inputs at ``where``): of its function, and for "jac" of the
    rows alone (the jac tables' first output); ``outputs(i, k, fn)``: where each nonzero of
    output ``k`` of stage ``i`` goes. The middle stages run in lanes, the others (and a function
    :func:`_vectorise` cannot rewrite, with a warning) through CasADi's scalar C, added to the
    generator ``scalar``."""
    fn = (stages.jac if family == "jac" else stages.hess)[kind]
    tag, n_in, n_out = f"{family}_{kind}", fn.n_in(), fn.n_out()
    ins = [np.array([where[i][k] for i in stage]) for k in range(n_in)]
    shared = [bool(np.all(a == a[0])) for a in ins]
    code = "".join(_table(f"{tag}_in{k}", a[0] if sh else a) for k, (a, sh) in enumerate(zip(ins, shared)))
    code += "".join(_table(f"{tag}_out{k}", [outputs(i, k, fn) for i in stage]) for k in range(n_out))
    code += f"static const int* const {tag}_in[] = {{{', '.join(f'{tag}_in{k}' for k in range(n_in))}}};\n"
    code += f"static const int* const {tag}_out[] = {{{', '.join(f'{tag}_out{k}' for k in range(n_out))}}};\n"
    code += _table(f"{tag}_in_n", [a.shape[1] for a in ins])
    code += _table(f"{tag}_out_n", [fn.nnz_out(k) for k in range(n_out)])
    code += f"static const char {tag}_shared[] = {{{', '.join(str(int(x)) for x in shared)}}};\n"
    code += _table(f"{tag}_out_to", range(n_out))
    calls = []
    lanes_of = [(fn, f"lanes_{tag}")] + ([(stages.rows[kind], f"lanes_g_{kind}")] if family == "jac" else [])
    for f, vector in lanes_of:
        name, lanes = f.name(), "1"
        if kind == "middle":
            try:
                shared_in = {k for k, sh in enumerate(shared) if sh}
                code += _vectorise(_body(f), vector, shared_in, set(range(f.n_out())))
                name, lanes = vector, "LANES"
            except ValueError as e:
                warnings.warn(f"{e}: the middle stages run one at a time", stacklevel=2)
        if lanes == "1":
            scalar.add(f)
        calls.append(f"  lanes_run({name}, {lanes}, {len(stage)}, {n_in}, {tag}_in_n, {tag}_in, "
                     f"{tag}_shared, {f.n_out()}, {tag}_out_n, {tag}_out, {tag}_out_to, src, dst, w);\n")
    return code, calls


def source(stages, jac: ca.Function, hess: ca.Function) -> str:
    """C source of ``lanes_g``, ``lanes_jac_g``, ``lanes_hess_l`` and :data:`ENTRY_POINTS`' functions
    (module docstring) for the NLP of ``stages`` (a :class:`admpcc.mpcc.formulation.StageNLP`)
    whose ``nlp_jac_g`` and ``nlp_hess_l`` are ``jac`` and ``hess``; raises ``ValueError`` where
    the stage outputs do not give each of their nonzeros exactly once."""
    sigma, lam = ca.MX.sym("sigma"), ca.MX.sym("lam", stages.g.numel())
    nx, n_p, ng = stages.x.numel(), stages.p.numel(), stages.g.numel()
    where = [_gather(stages, i, sigma, lam) for i in range(len(stages.kinds))]
    g_rows = np.cumsum([0] + stages.ng)
    jac_at, hess_at = _positions(jac.sparsity_out(1)), _positions(hess.sparsity_out(hess.n_out() - 1))
    cover = {"jac": np.zeros(len(jac_at), int), "hess": np.zeros(len(hess_at), int)}
    grad_cover = np.zeros(nx, int)  # the stages may leave structural zeros: at most once each
    if hess.n_out() == 2 and not hess.sparsity_out(0).is_dense():
        raise ValueError("nlp_hess_l's gradient must be dense: its entry point hands it on to lanes_hess_l")

    def columns(i):
        return np.concatenate(where[i][:2])  # the stage's variables [z_i, w_i] in x

    def jac_out(i, k, fn):
        if k == 0:
            return g_rows[i] + np.arange(fn.nnz_out(0))
        r, c = fn.sparsity_out(1).get_triplet()
        at = np.array([jac_at[(g_rows[i] + a, columns(i)[b])] for a, b in zip(r, c)])
        cover["jac"][at] += 1
        return at

    def hess_out(i, k, fn):
        if k == 0:
            at = columns(i)[fn.sparsity_out(0).get_triplet()[0]]
            grad_cover[at] += 1
            return at
        r, c = fn.sparsity_out(1).get_triplet()  # IPOPT's pattern holds the upper triangle only
        at = np.array([hess_at.get((columns(i)[a], columns(i)[b]), -1) for a, b in zip(r, c)])
        cover["hess"][at[at >= 0]] += 1
        return at

    # A stage's first rows are its dynamics, z_{i+1} - (...): +I in z_{i+1}, also in the gradient.
    n_dyn = where[0][2].size
    ones = [jac_at[(g_rows[i] + r, where[i][2][r])] for i, kind in enumerate(stages.kinds)
            if kind != "last" for r in range(n_dyn)]
    link = [(where[i][0][r], where[i - 1][7][r], 1.0)  # (gradient index, src index, factor)
            for i in range(1, len(stages.kinds)) for r in range(n_dyn)]
    # Stage 0's Hessian in an idle middle lane (19 middle stages leave 5 of 24 lanes free); its
    # gradient then lacks the initial rows' J' lam.
    initial = _first_as_middle(stages, n_dyn) if "middle" in stages.kinds else None
    if initial is not None:
        link += [(columns(0)[c], where[0][7][n_dyn + r], initial[r, c])
                 for r, c in zip(*np.nonzero(initial))]
    zero = nx + n_p + 1 + ng  # src's structural zero, its last value (_gather)
    scalar = ca.CodeGenerator("mpcc_lanes.c", {"with_header": False})
    tables, calls = "", {"jac": "", "hess": "", "g": ""}
    for kind in dict.fromkeys(stages.kinds):  # first, middle (if T_h > 1), last
        for family, out in (("jac", jac_out), ("hess", hess_out)):
            stage, at = [i for i, k in enumerate(stages.kinds) if k == kind], where
            if family == "hess" and initial is not None and kind == "first":
                continue
            if family == "hess" and initial is not None and kind == "middle":
                lam = np.full(stages.hess["middle"].nnz_in(7), zero)
                lam[:n_dyn] = where[0][7][:n_dyn]
                stage, at = [0, *stage], [[*where[0][:7], lam], *where[1:]]
            code, call = _kind(stages, at, family, kind, out, scalar, stage)
            tables, calls[family] = tables + code, calls[family] + call[0]
            calls["g"] += "".join(call[1:])
    cover["jac"][ones] += 1
    for family, counts in cover.items():
        if not np.all(counts == 1):
            raise ValueError(f"the stages' {family} outputs do not give the NLP's nonzeros once each")
    if np.any(grad_cover > 1):
        raise ValueError("the stages' gradient outputs give a value twice")
    fns = [f[k] for f in (stages.rows, stages.jac, stages.hess) for k in set(stages.kinds)]
    sizes = {"NX": nx, "NP": n_p, "NG": ng, "NSRC": zero + 1, "SZW": max(f.sz_w() for f in fns),
             "LANES_IN": max(sum(a.size for a in w) for w in where),
             "LANES_OUT": max(sum(f.nnz_out(k) for k in range(f.n_out())) for f in fns),
             "NLINK": len(link)}
    to, frm, coef = zip(*link)
    return (scalar.dump() + "".join(f"#define {k} {v}\n" for k, v in sizes.items()) + _VECTOR + _RUN
            + tables + _table("jac_ones", ones) + _table("link_to", to) + _table("link_from", frm)
            + f"static const double link_coef[NLINK] = {{{','.join(map(repr, map(float, coef)))}}};\n"
            + f"""
CASADI_SYMBOL_EXPORT int {_sim.LANES_WIDTH}(void) {{ return LANES; }}
CASADI_SYMBOL_EXPORT int {_sim.LANES_SIZES}(long long* out) {{
  out[0] = NX; out[1] = NP; out[2] = NG; out[3] = {len(jac_at)}; out[4] = {len(hess_at)};
  return 0;
}}
CASADI_SYMBOL_EXPORT int {_sim.LANES_JAC_G}(const double* x, const double* p, double* g, double* jac) {{
  double src[NSRC], w[SZW + 1];
  double* dst[2] = {{g, jac}};
  memcpy(src, x, sizeof(double) * NX);
  memcpy(src + NX, p, sizeof(double) * NP);
  src[NSRC - 1] = 0.0;
  if (jac) for (int k = 0; k < {len(ones)}; k++) jac[jac_ones[k]] = 1.0;
{calls["jac"]}  return 0;
}}
CASADI_SYMBOL_EXPORT int {LANES_G}(const double* x, const double* p, double* g) {{
  double src[NSRC], w[SZW + 1];
  double* dst[1] = {{g}};
  memcpy(src, x, sizeof(double) * NX);
  memcpy(src + NX, p, sizeof(double) * NP);
  src[NSRC - 1] = 0.0;
{calls["g"]}  return 0;
}}
CASADI_SYMBOL_EXPORT int {_sim.LANES_HESS_L}(const double* x, const double* p, double sigma, const double* lam,
                                      double* grad, double* hess) {{
  double src[NSRC], w[SZW + 1];
  double* dst[2] = {{grad, hess}};
  memcpy(src, x, sizeof(double) * NX);
  memcpy(src + NX, p, sizeof(double) * NP);
  src[NX + NP] = sigma;
  memcpy(src + NX + NP + 1, lam, sizeof(double) * NG);
  src[NSRC - 1] = 0.0;
  if (grad) memset(grad, 0, sizeof(double) * NX);
{calls["hess"]}  if (grad)
    for (int k = 0; k < NLINK; k++) grad[link_to[k]] += link_coef[k] * src[link_from[k]];
  return 0;
}}
""" + _entry_points(jac, hess))


def _entry_points(jac: ca.Function, hess: ca.Function) -> str:
    """:data:`ENTRY_POINTS`' functions: CasADi's calling convention (``arg``, ``res``, unused
    work) on ``lanes_g``, ``lanes_jac_g`` and ``lanes_hess_l``, for the solvers' ``jac`` and
    ``hess``."""
    if (jac.n_in(), jac.n_out(), hess.n_in()) != (2, 2, 4) or hess.n_out() not in (1, 2):
        raise ValueError("nlp_jac_g must map (x, p) to (g, jac) and nlp_hess_l (x, p, lam_f, lam_g) "
                         "to the Hessian, after the gradient where there are two outputs")
    grad = "res[0]" if hess.n_out() == 2 else "0"
    head = "(const double** arg, double** res, long long* iw, double* w, int mem)"
    return f"""
/* A NULL input is zeros and a NULL output not wanted (CasADi's convention): IPOPT wants the
   Jacobian without g, FATROP the Hessian with the gradient. */
static const double lanes_zeros[NX > NP ? (NX > NG ? NX : NG) : (NP > NG ? NP : NG)];
#define LANES_IN_OR_ZERO(k) (arg[k] ? arg[k] : lanes_zeros)
__attribute__((visibility("hidden"))) int {ENTRY_POINTS["nlp_g"]}{head} {{
  return {LANES_G}(LANES_IN_OR_ZERO(0), LANES_IN_OR_ZERO(1), res[0]);
}}
__attribute__((visibility("hidden"))) int {ENTRY_POINTS["nlp_jac_g"]}{head} {{
  return {_sim.LANES_JAC_G}(LANES_IN_OR_ZERO(0), LANES_IN_OR_ZERO(1), res[0], res[1]);
}}
__attribute__((visibility("hidden"))) int {ENTRY_POINTS["nlp_hess_l"]}{head} {{
  return {_sim.LANES_HESS_L}(LANES_IN_OR_ZERO(0), LANES_IN_OR_ZERO(1), arg[2] ? arg[2][0] : 0.0,
                      LANES_IN_OR_ZERO(3), {grad}, res[{hess.n_out() - 1}]);
}}
"""
