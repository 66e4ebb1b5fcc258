"""The compiled module ``admpcc._sim`` against its stubs, its ``VehicleParams``, and its typed dicts."""

import ast
import copy
import inspect
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import admpcc
from admpcc import _sim

STUB = Path(_sim.__file__).with_name("_sim.pyi")
BINDING = Path(__file__).resolve().parents[1] / "rust" / "sim" / "src" / "python"

# The defaults of the Python dataclass admpcc.vehicle.VehicleParams as of 80e165a (SPEC §1).
DATACLASS_DEFAULTS = {
    "m": 1225.887, "Iz": 1560.3729, "lf": 0.88392, "lr": 1.50876, "Cr0": 2.3451, "Cr2": 0.0095,
    "g": 9.81, "delta_max": 0.4189, "ddelta_max": 0.4, "accel_max": 3.5, "v_kin_lo": 0.5,
    "v_kin_hi": 1.5, "v_stop": 0.5, "tau_kin": 0.05,
}


@pytest.mark.slow
def test_stubs_match_the_compiled_module():
    done = subprocess.run([sys.executable, "-m", "mypy.stubtest", "admpcc._sim"], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr


def _typed_dict_keys(name: str) -> set[str]:
    """The keys of the stub's TypedDict ``name``."""
    for node in ast.parse(STUB.read_text()).body:
        if isinstance(node, ast.ClassDef) and node.name == name:
            return {s.target.id for s in node.body if isinstance(s, ast.AnnAssign)}
    raise KeyError(name)


def test_vehicle_params_defaults_and_field_order():
    p = _sim.VehicleParams()
    assert _sim.VehicleParams.field_names() == tuple(DATACLASS_DEFAULTS)
    assert {k: getattr(p, k) for k in DATACLASS_DEFAULTS} == DATACLASS_DEFAULTS
    # Whatever admpcc.VehicleParams is (the dataclass, or this class once the package switches).
    other = admpcc.VehicleParams()
    assert all(getattr(other, k) == v for k, v in DATACLASS_DEFAULTS.items())
    assert p.L == pytest.approx(0.88392 + 1.50876) and p.fa_max == pytest.approx(3.5 * 1225.887)
    assert p.axle_loads() == pytest.approx(other.axle_loads())
    assert inspect.signature(_sim.VehicleParams).parameters["m"].default == 1225.887
    assert "kg" in type(p).m.__doc__ and "rad/s" in type(p).ddelta_max.__doc__
    with pytest.raises(AttributeError):
        p.m = 1.0


def test_vehicle_params_validation():
    with pytest.raises(ValueError, match="vehicle parameter m"):
        _sim.VehicleParams(m=-5.0)
    with pytest.raises(ValueError, match="vehicle parameter Cr0 must be finite and >= 0"):
        _sim.VehicleParams(Cr0=-1.0)
    with pytest.raises(ValueError, match="v_kin_lo .* must be below v_kin_hi"):
        _sim.VehicleParams(v_kin_lo=2.0)
    for bad in ("heavy", None, True, [1.0]):
        with pytest.raises(TypeError, match="must be a number"):
            _sim.VehicleParams(m=bad)
    with pytest.raises(TypeError):
        _sim.VehicleParams(1225.887)  # keyword arguments only
    with pytest.raises(TypeError):
        _sim.VehicleParams(mass=1.0)
    assert _sim.VehicleParams(m=1000, Cr2=np.float64(0.0)).m == 1000.0


def test_vehicle_params_eq_hash_repr_replace_pickle():
    p = _sim.VehicleParams()
    q = p.replace(m=1000.0, tau_kin=0.1)
    assert (q.m, q.tau_kin, q.Iz) == (1000.0, 0.1, p.Iz) and p.m == 1225.887
    assert p == _sim.VehicleParams() and p != q and q == _sim.VehicleParams(m=1000.0, tau_kin=0.1)
    assert hash(p) == hash(_sim.VehicleParams()) == hash(tuple(DATACLASS_DEFAULTS.values()))
    assert len({p, _sim.VehicleParams(), q}) == 2
    assert p != object() and p != tuple(DATACLASS_DEFAULTS.values())
    assert repr(p) == "VehicleParams(" + ", ".join(f"{k}={v!r}" for k, v in DATACLASS_DEFAULTS.items()) + ")"
    assert p.replace() == p
    with pytest.raises(TypeError, match="unexpected keyword argument 'mass'"):
        p.replace(mass=1.0)
    with pytest.raises(TypeError, match="VehicleParams.m must be a number"):
        p.replace(m="x")
    with pytest.raises(ValueError, match="vehicle parameter g"):
        p.replace(g=0.0)
    assert pickle.loads(pickle.dumps(q)) == q and copy.deepcopy(q) == q and copy.copy(q) == q


def test_every_params_argument_takes_the_class_and_any_object_with_its_attributes(kart):
    changes = {"m": 2000.0, "lf": 1.0}
    heavy = _sim.VehicleParams(**changes)

    class Like:  # what the dataclass admpcc.vehicle.VehicleParams is to the binding
        def __init__(self, **changes):
            for k, v in {**DATACLASS_DEFAULTS, **changes}.items():
                setattr(self, k, v)

    x = kart.start_state(10.0, 12.0)
    x[4:7] = [0.3, 0.2, 0.05]
    eta = _sim.eta_from_mu(1.0)
    assert _sim.tyre_friction(x, eta, heavy) == _sim.tyre_friction(x, eta, Like(**changes))
    assert _sim.tyre_friction(x, eta, _sim.VehicleParams()) == _sim.tyre_friction(x, eta)
    assert _sim.tyre_friction(x, eta, heavy) != _sim.tyre_friction(x, eta)
    assert np.array_equal(_sim.dynamics(x, [0.0, 1000.0], eta, heavy), _sim.dynamics(x, [0.0, 1000.0], eta, Like(**changes)))
    with pytest.raises(ValueError, match="vehicle parameter m"):
        _sim.tyre_friction(x, eta, Like(m=-1.0))
    with pytest.raises(AttributeError):
        _sim.tyre_friction(x, eta, object())
    u = [0.02, 3000.0]
    runs = [_sim.Sim(kart, x0=x, theta0=10.0, params=p).step(u)["state"] for p in (heavy, Like(**changes), None)]
    assert np.array_equal(runs[0], runs[1]) and not np.array_equal(runs[0], runs[2])
    batch = _sim.BatchSim(kart, np.array([x]), theta0=[10.0], params=heavy).step(np.array([u]))
    assert np.array_equal(batch["states"][0], runs[0])
    jac = _sim.step_jacobians(np.array([x]), np.array([u]), eta, 0.05, 2, heavy)
    assert np.array_equal(jac[0], _sim.step_jacobians(np.array([x]), np.array([u]), eta, 0.05, 2, Like(**changes))[0])


def test_returned_dicts_have_the_keys_of_their_typed_dicts(kart):
    sim = _sim.Sim(kart, x0=kart.start_state(0.0, 10.0), theta0=0.0)
    assert set(sim.step([0.0, 500.0])) == _typed_dict_keys("StepInfo")
    assert set(kart.export(64)) == _typed_dict_keys("TrackExport")
    batch = _sim.BatchSim(kart, np.array([kart.start_state(t, 10.0) for t in (0.0, 100.0)]))
    assert set(batch.rollout(np.zeros((2, 3, 2)))) == _typed_dict_keys("BatchRollout")
    assert set(batch.step(np.zeros((2, 2)))) == _typed_dict_keys("BatchStep")


@pytest.mark.skipif(not BINDING.exists(), reason="needs the Rust sources of a checkout")
def test_pj_newton_result_dicts_have_the_keys_of_their_typed_dicts():
    """``PjNewton``'s results need the MPCC's compiled library: their keys are read from the
    binding's source instead."""
    source = (BINDING / "smoothed.rs").read_text()

    def keys(fn: str) -> set[str]:
        body = source[source.index(f"fn {fn}"):]
        body = body[:body.index("Ok(d)")]
        return set(__import__("re").findall(r'd\.set_item\("(\w+)"', body))

    assert keys("solution_dict") == _typed_dict_keys("PjSolution")
    assert keys("work") == _typed_dict_keys("PjWork")


def _small_kkt_dicts():
    """``K`` of two stages ``(z_i, w_i)`` with one dynamics row ``c0 z0 + c1 w0 + z1 = b`` (row 4)
    and one initial row ``g z0 = c`` (row 5): the pattern and assembly dicts of ``KKT``, with
    ``hnz`` the diagonal of ``Q`` and ``jnz = (c0, c1, 1, g)``."""
    # CSC by column: (0,0) (4,0) (5,0) | (1,1) (4,1) | (2,2) (4,2) | (3,3) | (0,4) (1,4) (2,4) | (0,5)
    pattern = {"dim": 6, "indptr": np.array([0, 3, 5, 7, 8, 11, 12]),
               "indices": np.array([0, 4, 5, 1, 4, 2, 4, 3, 0, 1, 2, 0]), "offsets": [0, 2, 4], "nx": 1,
               "dynamics": [4], "initial": [5]}
    assembly = {"hused": [0, 1, 2, 3], "hoff": [], "outer_a": [], "outer_b": [], "outer_k": [], "bounded": [],
                "nz": 4, "eps2": 0.5, "jeq": [0, 1, 2, 3], "slot": [0, 3, 5, 7, 0, 3, 5, 7, 1, 4, 6, 2, 8, 9, 10, 11]}
    return pattern, assembly


def test_kkt_takes_the_keys_of_its_typed_dicts():
    pattern, assembly = _small_kkt_dicts()
    assert set(pattern) == _typed_dict_keys("KKTPattern") and set(assembly) == _typed_dict_keys("KKTAssembly")
    kkt = _sim.KKT(pattern, assembly)
    hnz, jnz = np.array([2.0, 3.0, 4.0, 5.0]), np.array([0.5, -1.0, 1.0, 2.0])
    data = kkt.assemble(hnz, jnz, np.zeros(0))
    dense = np.zeros((6, 6))
    col = np.repeat(np.arange(6), np.diff(pattern["indptr"]))
    np.add.at(dense, (pattern["indices"], col), data)
    expect = np.diag([2.5, 3.5, 4.5, 5.5, 0.0, 0.0])
    expect[4, :3] = expect[:3, 4] = [0.5, -1.0, 1.0]
    expect[5, 0] = expect[0, 5] = 2.0
    assert np.array_equal(dense, expect)
    rhs = np.arange(1.0, 7.0)
    assert np.allclose(kkt.solve(data, rhs), np.linalg.solve(expect, rhs), rtol=1e-12, atol=1e-12)
    for d, key in [(pattern, k) for k in pattern] + [(assembly, k) for k in assembly]:
        short = {k: v for k, v in d.items() if k != key}
        args = (short, assembly) if d is pattern else (pattern, short)
        with pytest.raises(ValueError, match=f'missing entry "{key}"'):
            _sim.KKT(*args)


def test_pj_newton_reads_the_keys_of_its_typed_dict(tmp_path):
    """Every entry of ``PjStructure`` is read, and nothing else, before the library is loaded."""
    kkt = _sim.KKT(*_small_kkt_dicts())
    structure = {"nz": 4, "eq": [0, 1], "eq_rhs": [0.0, 1.0], "rows": [], "xb": [], "sign": [], "bound": [],
                 "floor": [], "restore": [], "slack": [], "widen": [], "jrow": [0, 0, 0, 1], "jcol": [0, 1, 2, 0],
                 "eps1": 1e-5, "eps2": 0.5}
    assert set(structure) == _typed_dict_keys("PjStructure")
    missing = str(tmp_path / "no_such_library.so")
    with pytest.raises(OSError, match="cannot load"):
        _sim.PjNewton(missing, structure, kkt)
    for key in structure:
        with pytest.raises(ValueError, match=f'missing entry "{key}"'):
            _sim.PjNewton(missing, {k: v for k, v in structure.items() if k != key}, kkt)


def test_library_interface_names():
    assert (_sim.LIBRARY_PREFIX, _sim.NLP_F, _sim.NLP_GRAD_F) == ("mpcc_nlp", "nlp_f", "nlp_grad_f")
    assert (_sim.LANES_JAC_G, _sim.LANES_HESS_L, _sim.LANES_SIZES, _sim.LANES_WIDTH) == (
        "lanes_jac_g", "lanes_hess_l", "lanes_sizes", "lanes_width")


def test_surface_default_is_the_signatures(kart):
    default = inspect.signature(_sim.SurfaceMap).parameters["default_mu"].default
    assert _sim.SurfaceMap().default_mu == default == 1.2
    assert _sim.Sim(kart).mu == default  # Sim's surface=None


def test_bad_input_raises_instead_of_panicking(kart):
    batch = _sim.BatchSim(kart, np.array([kart.start_state(0.0, 10.0)] * 2))
    out = batch.rollout(np.zeros((2, 0, 2)))  # no step: the start states
    assert out["states"].shape == (2, 1, 7) and out["theta"].shape == (2, 0)
    assert np.array_equal(out["states"][:, 0], batch.states)
    e = kart.export()
    ref = _sim.Reference(e["x"], e["y"], e["dx"], e["dy"], e["ddx"], e["ddy"], e["w_left"], e["w_right"], e["length"])
    for bad in (-1.0, float("nan")):
        with pytest.raises(ValueError, match="max_step must be >= 0"):
            ref.refine([0.0], [0.0], [0.0], bad, 3)
    with pytest.raises(ValueError, match="start_state needs finite theta"):
        kart.start_state(float("nan"), 1.0)
    with pytest.raises(ValueError, match="mu must be finite and > 0"):
        _sim.eta_from_mu(0.0)
