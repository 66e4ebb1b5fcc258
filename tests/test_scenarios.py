"""Built-in and file scenarios (admpcc.scenarios): values, validation messages, zone conversion."""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path

import pytest

from admpcc import tracks
from admpcc.controllers import ControllerSettings
from admpcc.estimation import MHEConfig
from admpcc.mpcc import MPCCConfig
from admpcc.scenarios import (
    BUILTIN_SCENARIOS,
    Scenario,
    ScenarioError,
    SurfaceChange,
    SurfaceZone,
    load_scenario,
    parse_scenario,
)

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def isolated(monkeypatch, tmp_path):
    monkeypatch.delenv(tracks.TRACK_PATH_ENV, raising=False)
    monkeypatch.setenv(tracks.CACHE_ENV, str(tmp_path / "cache"))


def write(tmp_path: Path, text: str, name: str = "scenario.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_paper_scenarios_match_the_spec():
    single = load_scenario("single-surface")
    assert (single.track, single.scale, single.half_width) == ("Oschersleben", 0.25, 4.0)
    assert (single.mu, single.zones, single.vx0, single.laps) == (1.2, (), 10.0, 10)
    assert single.dt == 0.05
    assert single.controller.mpcc.T_h == 20 and single.controller.mpcc.q == (1.0, 1000.0, 250.0)
    assert single.controller.mhe == MHEConfig(T=10, c=0.8, sigma=1.0)

    multi = load_scenario("multi-surface")
    assert (multi.track, multi.scale, multi.half_width) == ("Oschersleben", 0.25, 4.0)
    assert multi.mu == 1.2
    assert (multi.vx0, multi.laps, multi.dt, multi.controller.mpcc.T_h) == (12.0, 1, 0.05, 20)
    assert multi.zones_m(923.0) == ((250.0, 300.0, 0.75), (750.0, 850.0, 0.70))
    assert multi.controller.mhe == MHEConfig(T=5, c=0.6, sigma=0.2)


def test_quick_is_a_uniform_lap_of_the_kart_track_and_kart_multi_has_its_layout():
    quick = load_scenario("quick")
    assert tracks.resolve_track(quick.track).resolve() == (REPO / "tracks" / "kart.csv").resolve()
    assert quick.laps == 1 and 8.0 <= quick.vx0 <= 10.0 and quick.half_width is None
    assert quick.mu == 1.2 and quick.zones == ()
    multi = load_scenario("kart-multi")
    assert multi.track == quick.track and multi.mu == 1.2 and len(multi.zones) == 2
    assert all(z.unit == "m" and z.mu < 1.0 for z in multi.zones)
    assert set(BUILTIN_SCENARIOS) == {"quick", "kart-multi", "single-surface", "multi-surface", "multi-surface-10"}


def test_scenario_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        load_scenario("quick").laps = 3


def test_full_file_loads(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "oval.csv").write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n")
    path = write(tmp_path, """
        description = "everything set"
        track = "data/oval.csv"
        scale = 0.5
        half_width = 3.5
        vx0 = 0
        laps = 3
        dt = 0.04

        [surface]
        mu = 1.1
        [[surface.zones]]
        start_m = 10.0
        end_m = 20
        mu = 0.6
        [[surface.zones]]
        start_frac = 0.5
        end_frac = 0.75
        mu = 0.9

        [controller]
        mu = 0.8
        [controller.mpcc]
        solver = "fatrop"
        T_h = 25
        q = [2, 500.0, 100.0]
        [controller.mhe]
        T = 8
        c = 0.7
        sigma = 0.5
    """)
    scenario = load_scenario(path)
    assert scenario == Scenario(
        name="scenario",
        track=str((tmp_path / "data" / "oval.csv").resolve()),  # relative to the file
        scale=0.5,
        half_width=3.5,
        mu=1.1,
        zones=(SurfaceZone(10.0, 20.0, 0.6, "m"), SurfaceZone(0.5, 0.75, 0.9, "frac")),
        vx0=0.0,
        laps=3,
        dt=0.04,
        controller=ControllerSettings(MPCCConfig(T_h=25, dt=0.04, solver="fatrop", q=(2.0, 500.0, 100.0)),
                                      MHEConfig(8, 0.7, 0.5), mu=0.8),
        description="everything set",
        source=str(path),
    )
    assert scenario.zones_m(200.0) == ((10.0, 20.0, 0.6), (100.0, 150.0, 0.9))


def test_minimal_file_takes_defaults_and_scales_the_tracks_layout(tmp_path):
    scenario = load_scenario(write(tmp_path, 'track = "kart"\nscale = 0.5\n'))
    assert (scenario.laps, scenario.dt, scenario.controller) == (1, 0.05, ControllerSettings())
    full = load_scenario("kart-multi")
    # Layout zones are metres of the unscaled track, so they shrink with it.
    assert [(z.start, z.end) for z in scenario.zones] == [
        (z.start / 2, z.end / 2) for z in full.zones
    ]
    # A track without a layout file (or not fetched yet) is mu 1.2 everywhere.
    other = load_scenario(write(tmp_path, 'track = "Nuerburgring"\n', "other.toml"))
    assert (other.mu, other.zones) == (1.2, ())


@pytest.mark.parametrize(
    "text, problem",
    [
        ('track = "kart"\nlaps = -1', "laps: must be a positive integer, got -1"),
        ('track = "kart"\nlaps = 1.5', "laps: must be a positive integer, got 1.5"),
        ('track = "kart"\nlaps = true', "laps: must be a positive integer, got True"),
        ('track = "kart"\nlapz = 3', "unknown key lapz"),
        ("laps = 2", "track: must be a track name or CSV path, got None"),
        ('track = "kart"\nscale = 0', "scale: must be > 0, got 0"),
        ('track = "kart"\nvx0 = "fast"', "vx0: must be a number, got 'fast'"),
        ('track = "kart"\ndt = 2.0', "dt: must lie in (0, 1], got 2.0"),
        ('track = "kart"\n[surface]\nmu = 0', "surface.mu: must lie in (0, 2], got 0"),
        ('track = "kart"\n[surface]\nfriction = 1', "unknown key surface.friction"),
        (
            'track = "kart"\n[[surface.zones]]\nstart_m = 10\nend_m = 20\nmu = 2.5',
            "surface.zones[0].mu: must lie in (0, 2], got 2.5",
        ),
        (
            'track = "kart"\n[[surface.zones]]\nstart_m = 10\nend_m = 20',
            "surface.zones[0].mu: is missing",
        ),
        (
            'track = "kart"\n[[surface.zones]]\nstart_m = 30\nend_m = 30\nmu = 0.8',
            "surface.zones[0].end_m: must be greater than start (30), got 30",
        ),
        (
            'track = "kart"\n[[surface.zones]]\nstart_m = 3\nend_frac = 0.5\nmu = 0.8',
            "surface.zones[0]: needs start_m and end_m, or start_frac and end_frac",
        ),
        (
            'track = "kart"\n[[surface.zones]]\nstart_frac = 0.2\nend_frac = 1.5\nmu = 0.8',
            "surface.zones[0].end_frac: must lie in [0, 1], got 1.5",
        ),
        (
            'track = "kart"\n[[surface.zones]]\nstart_m = 0\nend_m = 50\nmu = 0.8\n'
            "[[surface.zones]]\nstart_m = 40\nend_m = 60\nmu = 0.7",
            "surface.zones: zones [0, 50] and [40, 60] overlap",
        ),
        ('track = "kart"\n[controller.mpcc]\nsolver = "osqp"', "controller.mpcc.solver: must be one of"),
        ('track = "kart"\n[controller]\nhorizon = 20', "unknown key controller.horizon"),
        ('track = "kart"\n[controller.mpcc]\nhorizon = 20', "unknown key controller.mpcc.horizon"),
        ('track = "kart"\n[controller.mpcc]\nq = [1, 2]', "controller.mpcc.q: must be a list of 3"),
        ('track = "kart"\n[controller.mpcc]\nq = [1, -2, 3]', "controller.mpcc.q[1]: must be > 0, got -2"),
        ('track = "kart"\n[controller.mpcc]\nT_h = 0', "controller.mpcc.T_h: must be a positive integer"),
        ('track = "kart"\n[controller.mpcc]\nprofile_factor = 1.5', "controller.mpcc.profile_factor: must lie in (0, 1]"),
        ('track = "kart"\n[controller.mpcc]\ndt = 0.1', "controller.mpcc.dt: the MPCC's stage is the control period"),
        ('track = "kart"\n[controller.mpcc.line_settings]\nspacing = 0', "controller.mpcc.line_settings.spacing: must be > 0"),
        ('track = "kart"\n[controller.grip]\nmode = "maybe"', "controller.grip.mode: must be one of none, map"),
        ('track = "kart"\n[controller.paiml]\nq_period = 0', "controller.paiml.q_period: must be a positive integer"),
        ('track = "kart"\n[controller]\nmu = 0', "controller.mu: must lie in (0, 2]"),
        ('track = "kart"\n[controller.mhe]\nT = 1', "controller.mhe.T: must be an integer >= 2"),
        ('track = "kart"\n[controller.mhe]\nc = 1.5', "controller.mhe.c: must lie in (0, 1]"),
        ('track = "kart"\n[controller.mhe]\nsigma = -1', "controller.mhe.sigma: must be >= 0"),
        ('track = "kart"\n[controller.mhe]\nW = 1', "unknown key controller.mhe.W"),
        ('track = "kart"\nlaps = ', "not valid TOML"),
    ],
)
def test_bad_files_name_the_file_and_field(tmp_path, text, problem):
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ")
    assert problem in message


def test_unknown_scenario_and_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="not a built-in .*quick"):
        load_scenario("sprint")
    with pytest.raises(ScenarioError, match="file not found"):
        load_scenario(tmp_path / "absent.toml")


def test_fraction_zones_convert_once_the_length_is_known(tmp_path):
    scenario = load_scenario(write(tmp_path, """
        track = "kart"
        [surface]
        mu = 1.0
        [[surface.zones]]
        start_frac = 0.5
        end_frac = 0.6
        mu = 0.7
        [[surface.zones]]
        start_m = 100
        end_m = 200
        mu = 0.8
        [[surface.zones]]
        start_frac = 0.9
        end_frac = 1.0
        mu = 0.6
    """))
    assert scenario.zones_m(1000.0) == (
        (100.0, 200.0, 0.8), (500.0, 600.0, 0.7), (900.0, 1000.0, 0.6)
    )
    # On a shorter lap the metre zone overlaps a fraction zone, which only now can be seen.
    with pytest.raises(ScenarioError, match="overlap on a lap of 300 m"):
        scenario.zones_m(300.0)
    # On a very short one it starts beyond the end of the lap.
    with pytest.raises(ScenarioError, match=r"surface.zones\[1\]: starts at 100 m, beyond"):
        scenario.zones_m(90.0)


def test_metre_zone_running_past_the_line_is_cut():
    scenario = dataclasses.replace(
        load_scenario("multi-surface"), zones=(SurfaceZone(800.0, 930.0, 0.7),)
    )
    assert scenario.zones_m(923.0) == ((800.0, 923.0, 0.7),)


def _other(value, name):
    """A valid value of a settings field other than its default ``value``."""
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return value + 1
    if isinstance(value, float):
        return value * 0.9
    if isinstance(value, tuple):
        return tuple(_other(v, name) for v in value)
    if value is None:  # the optional limits and the tube
        return 0.3
    if isinstance(value, str):
        return {"solver": "ipopt", "prior": "identified"}[name]
    raise AssertionError(f"no other value for {name} = {value!r}")


@pytest.mark.parametrize("kind", [MPCCConfig, MHEConfig])
def test_a_file_sets_every_mpcc_and_mhe_field(tmp_path, kind):
    from admpcc.model.line import LineSettings

    table = "mpcc" if kind is MPCCConfig else "mhe"
    default = kind()
    for f in dataclasses.fields(kind):
        value = getattr(default, f.name)
        if f.name == "dt":
            continue  # the scenario's dt, tested below
        if isinstance(value, LineSettings):
            text = f"[controller.{table}.{f.name}]\nspacing = 0.4\n"
            want = dataclasses.replace(value, spacing=0.4)
        else:
            want = _other(value, f.name)
            literal = {True: "true", False: "false"}.get(want, repr(list(want)) if isinstance(want, tuple) else
                                                         repr(want) if not isinstance(want, str) else f'"{want}"')
            text = f"[controller.{table}]\n{f.name} = {literal}\n"
        s = load_scenario(write(tmp_path, f'track = "kart"\n{text}'))
        assert getattr(getattr(s.controller, table), f.name) == want, f.name
    assert load_scenario(write(tmp_path, 'track = "kart"\ndt = 0.04\n')).controller.mpcc.dt == 0.04


@pytest.mark.parametrize("name", sorted(BUILTIN_SCENARIOS))
def test_the_settings_tree_round_trips_through_a_dict_and_toml(name):
    import tomllib

    s = load_scenario(name)
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_dict(tomllib.loads(s.to_toml())) == s
    changed = s.with_changes({"controller.mpcc.q": [2.0, 800.0, 300.0], "controller.grip.mode": "none",
                              "laps": 3, "surface.zones": [{"start_m": 10.0, "end_m": 20.0, "mu": 0.6}]})
    assert Scenario.from_dict(changed.to_dict()) == changed
    assert changed.controller.mpcc.q == (2.0, 800.0, 300.0) and changed.laps == 3
    assert changed.zones == (SurfaceZone(10.0, 20.0, 0.6),)


def test_a_change_is_checked_as_a_file_is():
    s = load_scenario("quick")
    with pytest.raises(ScenarioError, match="controller.mpcc.T_h: must be a positive integer"):
        s.with_changes({"controller.mpcc.T_h": 0})
    with pytest.raises(ScenarioError, match="unknown key controller.mpcc.horizon"):
        s.with_changes({"controller.mpcc.horizon": 20})


def test_the_readmes_scenario_file_loads(tmp_path):
    """The scenario file the README shows is a valid one, with the values it says."""
    import re

    block = re.search(r"```toml\n(.*?)```", (REPO / "README.md").read_text(), re.S).group(1)
    s = load_scenario(write(tmp_path, block))
    assert (s.track, s.laps, s.dt, s.controller.mpcc.solver, s.controller.mpcc.q) == ("kart", 1, 0.05, "ipopt",
                                                                                       (2.0, 800.0, 300.0))
    assert s.controller.mhe == MHEConfig(T=5, c=0.6, sigma=0.2) and s.controller.grip.mode == "map"
    assert s.controller.paiml.q_period == 1 and s.zones_m(915.0) == ((250.0, 300.0, 0.75),)


def test_surface_changes_parse_check_and_round_trip():
    import tomllib

    doc = {"track": "kart", "laps": 6, "surface": {"mu": 1.1, "changes": [
        {"lap": 3, "zones": [{"start_m": 10.0, "end_m": 50.0, "mu": 0.6}]}, {"lap": 5, "mu": 0.9}]}}
    s = parse_scenario(doc, "t", "test")
    assert s.surface_changes == (SurfaceChange(3, 1.1, (SurfaceZone(10.0, 50.0, 0.6),)), SurfaceChange(5, 0.9))
    assert [s.surface_on_lap(k, 100.0) for k in (1, 2, 3, 4, 5, 6)] == (
        [(1.1, ())] * 2 + [(1.1, ((10.0, 50.0, 0.6),))] * 2 + [(0.9, ())] * 2)
    assert Scenario.from_dict(s.to_dict()) == s
    assert Scenario.from_dict(tomllib.loads(s.to_toml())) == s
    assert "changes" not in parse_scenario({"track": "kart"}, "t", "test").to_dict()["surface"]
    for bad, field in (({"lap": 1}, "surface.changes[0].lap"), ({"lap": 9}, "surface.changes[0].lap"),
                       ({"lap": 3, "wet": 1}, "surface.changes[0].wet"),
                       ({"lap": 3, "zones": [{"start_m": 5.0, "end_m": 1.0, "mu": 0.5}]}, "surface.changes[0].zones[0]")):
        with pytest.raises(ScenarioError, match=field.replace("[", r"\[").replace("]", r"\]")):
            parse_scenario({"track": "kart", "laps": 6, "surface": {"changes": [bad]}}, "t", "test")
    with pytest.raises(ScenarioError, match=r"surface.changes\[1\].lap"):  # laps must increase
        parse_scenario({"track": "kart", "laps": 6, "surface": {"changes": [{"lap": 4}, {"lap": 3}]}}, "t", "test")
