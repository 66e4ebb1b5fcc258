"""ADMPCC_SIMD: each vector path this CPU runs, and the default one, gives the scalar path's
results (the batch plant bit for bit, the MPCC's stage derivatives and a short closed loop to
rounding), and a value that cannot be used is a clear error. The path is fixed per process, so
each runs in a subprocess, the reference forced to ``scalar`` so that no case compares a path
with itself."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from admpcc import _sim

# Batch rollouts of 9 cars (a full and a padded pack), the lanes at a perturbed plan and 15
# closed-loop FATROP steps on the project's kart track.
_SCRIPT = r"""
import ctypes, json
import numpy as np
import admpcc
from admpcc import _sim
from admpcc.model import ReferencePath, eta_from_mu
from admpcc.mpcc import MPCC

track = admpcc.Track.from_csv(admpcc.resolve_track("kart"))
rng = np.random.default_rng(0)
batch = admpcc.BatchSim(track, x0=[track.start_state(10.0 * i, 8.0 + i) for i in range(9)])
u = np.stack([rng.uniform(-0.3, 0.3, (9, 60)), rng.uniform(-2000.0, 3000.0, (9, 60))], axis=-1)
states = batch.rollout(u)["states"]

mpcc = MPCC(ReferencePath.from_export(track.export()))
lib, nlp = ctypes.CDLL(mpcc.nlp()["library"]), mpcc.nlp()
x = np.asarray(track.start_state(0.0, 10.0), dtype=float)
mpcc.reset(x, 0.0)
plan = mpcc.plan_vector() + 0.05 * rng.standard_normal(mpcc.plan_vector().size)
p = np.asarray(mpcc.parameters(x, 0.0, (2.0, 800.0, 300.0), eta_from_mu(0.9), plan), dtype=float)
lam = rng.standard_normal(nlp["lbg"].size)
sizes = np.zeros(5, dtype=np.int64)
lib.lanes_sizes(ctypes.c_void_p(sizes.ctypes.data))
g, jac, hess = (np.zeros(n) for n in sizes[2:])
grad = np.zeros(plan.size)
ptr = [ctypes.c_void_p(a.ctypes.data) for a in (plan, p, g, jac, lam, grad, hess)]
lib.lanes_jac_g(*ptr[:4])
lib.lanes_hess_l(ptr[0], ptr[1], ctypes.c_double(0.7), *ptr[4:])

sim = admpcc.Sim(track, admpcc.SurfaceMap(1.2, []), x0=x, theta0=0.0)
inputs, eta = [], eta_from_mu(1.2)
mpcc.reset(sim.state, sim.theta)
for _ in range(15):
    res = mpcc.solve(sim.state, sim.theta, eta=eta)
    inputs.append(res.u0.tolist())
    sim.step(res.u0)
print(json.dumps({"simd": _sim.simd(), "lanes": lib.lanes_width(), "states": states.tolist(),
                  "derivatives": [a.tolist() for a in (g, jac, grad, hess)], "inputs": inputs,
                  "state": sim.state.tolist()}))
"""


def _run(simd: str | None, code: str = _SCRIPT) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "ADMPCC_SIMD"}
    if simd is not None:
        env["ADMPCC_SIMD"] = simd
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)


@pytest.fixture(scope="module")
def scalar_path():
    done = _run("scalar")
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout)


@pytest.mark.slow
@pytest.mark.parametrize("simd", ["avx512", "avx2", None])
def test_every_vector_path_gives_the_scalar_paths_results(scalar_path, simd):
    if simd is not None and simd not in _sim.simd_paths():
        pytest.skip(f"this CPU cannot run {simd}")
    if simd is None and _sim.simd_paths()[0] == "scalar":
        pytest.skip("this CPU's default path is the scalar one itself")
    done = _run(simd)
    assert done.returncode == 0, done.stderr[-3000:]
    ours, want = json.loads(done.stdout), scalar_path
    expected = simd or _sim.simd_paths()[0]  # unset: the best path the CPU runs
    assert ours["simd"] == expected != "scalar" and ours["lanes"] == {"avx512": 8, "avx2": 4}[expected]
    assert want["simd"] == "scalar" and want["lanes"] == 2
    assert ours["states"] == want["states"]  # the Rust core never contracts to FMA: same bits
    for a, b in zip(ours["derivatives"], want["derivatives"]):
        a, b = np.array(a), np.array(b)
        assert np.max(np.abs(a - b)) <= 1e-13 * max(1.0, np.max(np.abs(b)))
    # The solver's iterations amplify rounding (gcc fuses multiply-adds where AVX2 has FMA).
    np.testing.assert_allclose(ours["inputs"], want["inputs"], rtol=1e-8, atol=1e-8)
    np.testing.assert_allclose(ours["state"], want["state"], rtol=1e-10, atol=1e-10)


def test_a_path_that_cannot_be_used_is_a_clear_error():
    check = "from admpcc import _sim\ntry:\n    _sim.simd()\nexcept ValueError as e:\n    print(e)"
    done = _run("avx1024", check)
    assert 'ADMPCC_SIMD="avx1024" is none of avx512, avx2, scalar' in done.stdout
    for simd in {"avx512", "avx2"} - set(_sim.simd_paths()):
        done = _run(simd, check)
        assert f"ADMPCC_SIMD={simd}: this CPU cannot run it" in done.stdout
    done = _run("avx1024", "import admpcc\nt = admpcc.Track.from_csv(admpcc.resolve_track('kart'))\n"
                           "admpcc.BatchSim(t, x0=[t.start_state(0.0, 10.0)])")
    assert done.returncode != 0 and "ValueError: ADMPCC_SIMD=" in done.stderr
    cli = subprocess.run([sys.executable, "-m", "admpcc.cli", "bench", "paiml", "--json"], capture_output=True,
                         text=True, env={**os.environ, "ADMPCC_SIMD": "avx1024"})
    assert cli.returncode == 2 and "admpcc bench: ADMPCC_SIMD=" in cli.stderr
