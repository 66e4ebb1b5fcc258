"""admpcc.mpcc.lanes: CasADi's scalar C rewritten to evaluate several inputs at once, against CasADi.

The MPCC's own lane functions are checked against its compiled derivatives in test_mpcc.py."""

import ctypes
import os
import subprocess

import casadi as ca
import numpy as np
import pytest

from admpcc.mpcc import lanes


def _toy():
    """Every operation the stage functions use, a shared input among per-lane ones."""
    x, c, y = ca.SX.sym("x", 3), ca.SX.sym("c", 2), ca.SX.sym("y")
    u = ca.atan2(x[1] + c[0], x[0]) * ca.sin(x[2]) - ca.cos(x[2]) ** 2 / (1.5 + y * y)
    v = ca.tan(c[1] * x[0]) + ca.atan(-2.5e-3 * x[1] * y) - ca.sin(ca.atan(x[0] / c[1]))
    out = ca.vertcat(u, v, 2 * u * v)
    return ca.Function("toy", [x, c, y], [out, ca.jacobian(out, x)], {"cse": True})


def _compile(tmp_path, code: str, *flags) -> ctypes.CDLL:
    src, lib = tmp_path / "toy.c", tmp_path / "toy.so"
    src.write_text("#define CASADI_SYMBOL_EXPORT\n" + lanes._VECTOR + code + """
int toy_call(const double** arg, double** res) { return toy_lanes(arg, res, 0, 0, 0); }
int toy_width(void) { return LANES; }
""")
    cc = os.environ.get("CC", "gcc")
    subprocess.run([cc, "-O2", "-march=native", "-shared", "-fPIC", str(src), "-o", str(lib), *flags],
                   check=True, capture_output=True)
    return ctypes.CDLL(str(lib))


@pytest.mark.parametrize("math", ["vector", "scalar"])
def test_vectorised_function_matches_casadi_lane_by_lane(tmp_path, math):
    fn = _toy()
    code = lanes._vectorise(lanes._body(fn), "toy_lanes", shared={1}, keep={0, 1})
    flags = ("-lmvec", "-lm") if math == "vector" else ("-DLANES_SCALAR_MATH", "-lm")
    try:
        lib = _compile(tmp_path, code, *flags)
    except subprocess.CalledProcessError:
        if math == "vector":
            pytest.skip("no vector math library here (the scalar one is tested)")
        raise
    n = lib.toy_width()
    rng = np.random.default_rng(1)
    x, c, y = rng.uniform(-1.5, 1.5, (n, 3)), np.array([0.4, 0.7]), rng.uniform(-1, 1, (n, 1))
    args = [np.ascontiguousarray(x.T), c, np.ascontiguousarray(y.T)]  # value j of lane l at j*n + l
    outs = [np.zeros((fn.nnz_out(k), n)) for k in range(fn.n_out())]
    arg = (ctypes.c_void_p * 3)(*[a.ctypes.data for a in args])
    res = (ctypes.c_void_p * 2)(*[o.ctypes.data for o in outs])
    assert lib.toy_call(arg, res) == 0
    for lane in range(n):
        want = fn(x[lane], c, y[lane])
        for got, w in zip(outs, want):
            w = np.array(ca.DM(w).nonzeros())
            np.testing.assert_allclose(got[:, lane], w, rtol=1e-14, atol=1e-15)


def test_vectorise_refuses_what_it_does_not_know():
    x = ca.SX.sym("x")
    fn = ca.Function("f", [x], [ca.fmin(x, 1.0) + ca.if_else(x > 0, x, -x)])
    with pytest.raises(ValueError, match="cannot vectorise"):
        lanes._vectorise(lanes._body(fn), "f_lanes", shared=set(), keep={0})
