"""admpcc sweep on two project tracks, one lap each, FATROP, in process: the table against the
races' summary.json, the montage, resuming, and the plan of ``all`` (made, not raced)."""

import csv
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from admpcc import cli
from admpcc.defaults import SOLVER
from admpcc.runs import RaceTimeout
from admpcc.sweep import (
    COLUMNS,
    StaleRunError,
    check_resumable,
    plan_sweep,
    resolve_tracks,
    run_spec,
    scenario_of,
    sweep,
)
from admpcc.tracks import TRACK_PATH_ENV, TrackNotFoundError, list_tracks

TRACKS = ("kart", "hard")


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    result = sweep(",".join(TRACKS), "mpcc", "quick", ("fatrop",), laps=1, out=out, executor="serial",
                   progress=False)
    return out, result


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def _number(cell):
    return None if cell == "" else float(cell)


def test_the_table_has_the_races_numbers(swept):
    out, result = swept
    rows = _csv(out / "sweep.csv")
    assert tuple(rows[0]) == COLUMNS
    assert [(r["track"], r["solver"]) for r in rows] == [(t, "fatrop") for t in TRACKS]
    for row in rows:
        s = json.loads((out / "runs" / f"{row['track']}-fatrop" / "summary.json").read_text())
        assert s["track"] == row["track"] and s["solver"] == "fatrop" and s["controller"] == "mpcc"
        assert _number(row["lap_s"]) == s["avg_lap_time_s"] and _number(row["vx"]) == s["avg_vx_mps"]
        assert _number(row["offset_m"]) == s["avg_lateral_offset_m"]
        assert _number(row["max_offset_m"]) == s["max_lateral_offset_m"]
        assert _number(row["compute_median_ms"]) == s["compute_ms"]["median"]
        assert _number(row["compute_p99_ms"]) == s["compute_ms"]["p99"]
        assert int(row["solver_failures"]) == s["solver_failures"] and int(row["steps"]) == s["steps"]
        assert int(row["completed_laps"]) == s["completed_laps"] and int(row["laps"]) == 1
        assert row["outcome"] == s["outcome"] and _number(row["failure_m"]) == s["failure_m"]
        assert row["completed"] == str(s["outcome"] == "completed" and s["completed_laps"] == 1)
        assert (row["failure_reason"] or None) == s["failure_reason"]
        assert (s["failure_reason"] is None) == (s["outcome"] == "completed")
        assert row["error"] == ""
    md = (out / "sweep.md").read_text()
    done = sum(r["completed"] == "True" for r in rows)
    assert f"Completed: fatrop {done}/{len(rows)}." in md
    for r, mine in zip(rows, result.rows):
        assert f"| {r['track']} | fatrop | {r['completed_laps']}/1 |" in md
        assert mine["failure_reason"] is None or mine["failure_reason"] in md
    assert result.montage == out / "montage.png" and result.montage.read_bytes()[:4] == b"\x89PNG"


def test_a_second_sweep_reuses_the_finished_races(swept, capsys):
    out, _ = swept
    stamps = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")}
    assert len(stamps) == len(TRACKS)
    code = cli.main(["sweep", "--tracks", *TRACKS, "--scenario", "quick", "--laps", "1", "--solver", "fatrop",
                     "--executor", "serial", "--out", str(out), "--quiet"])
    assert code == 0 and "| kart | fatrop |" in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")} == stamps
    spec = plan_sweep("kart", "mpcc", "quick", ("fatrop",), laps=1)[0]
    assert run_spec(spec.to_dict(), str(out)) == json.loads((out / "runs" / "kart-fatrop" / "summary.json").read_text())


def test_a_folder_raced_with_other_settings_is_refused(swept):
    out, _ = swept
    assert sorted(check_resumable(plan_sweep(list(TRACKS), "mpcc", "quick", ("fatrop",), laps=1), out)) == \
        sorted(f"{t}-fatrop" for t in TRACKS)
    with pytest.raises(StaleRunError, match="laps 1 .now 2."):
        check_resumable(plan_sweep("kart", "mpcc", "quick", ("fatrop",), laps=2), out)


def test_all_plans_every_listed_track_without_racing(monkeypatch, tmp_path):
    extra = tmp_path / "extra"
    extra.mkdir()
    (extra / "ring.csv").write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(
        f"{x},{y},4.0,4.0" for x, y in ((50, 0), (0, 50), (-50, 0), (0, -50))) + "\n")
    monkeypatch.setenv(TRACK_PATH_ENV, str(extra))
    names = [e.name for e in list_tracks()]
    assert "ring" in names and {"kart", "hard"} <= set(names)
    plan = plan_sweep("all", "a-mpcc", "single-surface", ("fatrop", "ipopt"), scale=0.5, laps=1)
    assert [s.key for s in plan] == [f"{n}-{solver}" for n in names for solver in ("fatrop", "ipopt")]
    assert all(s.controller == "a-mpcc" and s.scale == 0.5 and s.laps == 1 for s in plan)
    assert [n for n, _ in resolve_tracks(["kart", "all"])] == ["kart"] + [n for n in names if n != "kart"]
    # What each race would drive: the scenario with the track, scale, laps and solver replaced.
    s = scenario_of(plan[1].to_dict())
    assert (s.track, s.scale, s.laps, s.controller.mpcc.solver, s.half_width) == (names[0], 0.5, 1, "ipopt", 4.0)
    # No --solver: the scenario's own, the default one for a built-in scenario.
    assert scenario_of(plan_sweep("kart", "mpcc", "quick")[0].to_dict()).controller.mpcc.solver == SOLVER


def test_seeded_zone_layouts_and_grip_reach_each_race():
    from admpcc.layouts import ZONE_COUNT, ZONE_MU

    plan = plan_sweep("kart", "a-mpcc", "multi-surface", ("fatrop", "ipopt"), 1.0, 3, zones_seed=7, grip="map")
    assert plan[0].zones == plan[1].zones  # per track, not per solver
    assert plan == plan_sweep("kart", "a-mpcc", "multi-surface", ("fatrop", "ipopt"), 1.0, 3,
                              zones_seed=7, grip="map")  # seeded
    assert plan[0].zones != plan_sweep("kart", "a-mpcc", "multi-surface", scale=1.0, zones_seed=8)[0].zones
    s = scenario_of(plan[1].to_dict())
    assert s.controller.grip.mode == "map" and s.laps == 3 and s.track == "kart" and s.scale == 1.0
    assert ZONE_COUNT[0] <= len(s.zones) <= ZONE_COUNT[1]
    assert all(ZONE_MU[0] <= z.mu <= ZONE_MU[1] for z in s.zones)
    with pytest.raises(ValueError, match="unknown grip"):
        plan_sweep("kart", "a-mpcc", "quick", grip="sometimes")
    with pytest.raises(ValueError, match="hard: no layout of .* longer laps"):  # a lap of 57 m
        plan_sweep("hard", "a-mpcc", "multi-surface", zones_seed=7)


def test_bad_requests_fail_before_any_race(tmp_path, capsys):
    with pytest.raises(TrackNotFoundError, match="nosuchtrack"):
        plan_sweep("kart,nosuchtrack", "mpcc", "quick")
    for kwargs, message in (({"laps": 0}, "--laps"), ({"scale": -1.0}, "--scale"),
                            ({"solvers": ("osqp",)}, "unknown solver")):
        with pytest.raises(ValueError, match=message):
            plan_sweep("kart", "mpcc", "quick", **kwargs)
    with pytest.raises(ValueError, match="at least one track"):
        plan_sweep(" , ", "mpcc", "quick")
    code = cli.main(["sweep", "--tracks", "nosuchtrack", "--scenario", "quick", "--executor", "serial",
                     "--out", str(tmp_path / "x")])
    assert code == 2 and "unknown track 'nosuchtrack'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_race_past_its_time_limit_is_stopped_and_left_unfinished(tmp_path):
    spec = plan_sweep("kart", "mpcc", "quick", ("fatrop",), laps=1)[0].to_dict()
    with pytest.raises(RaceTimeout, match=r"stopped after 0 s of wall time \(0 s per lap\)"):
        run_spec(spec, str(tmp_path), timeout_per_lap_s=0.01)
    assert not (tmp_path / "runs" / "kart-fatrop" / "summary.json").exists()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux's")
def test_a_race_process_ends_with_the_process_that_started_it(tmp_path):
    spec = plan_sweep("kart", "mpcc", "quick", ("fatrop",), laps=1)[0].to_dict()
    code = "import json, sys; from admpcc.runs import run_spec; run_spec(json.loads(sys.argv[1]), sys.argv[2], 300)"
    parent = subprocess.Popen([sys.executable, "-c", code, json.dumps(spec), str(tmp_path)])
    children, deadline = [], time.monotonic() + 60
    while not children and time.monotonic() < deadline:
        children = subprocess.run(["pgrep", "-P", str(parent.pid)], capture_output=True, text=True).stdout.split()
        time.sleep(0.05)
    assert children, "the race's process did not start"
    parent.kill()
    parent.wait()
    child, deadline = Path(f"/proc/{children[0]}"), time.monotonic() + 10
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)


def _alive(proc: Path) -> bool:
    try:
        return proc.joinpath("stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


def test_the_time_limit_counts_the_scenarios_laps_when_the_spec_leaves_them(tmp_path):
    spec = plan_sweep("kart", "mpcc", "single-surface", ("fatrop",))[0].to_dict()
    assert spec["laps"] is None  # 10 laps, the scenario's
    with pytest.raises(RaceTimeout, match=r"stopped after 1 s of wall time \(0 s per lap\)"):
        run_spec(spec, str(tmp_path), timeout_per_lap_s=0.1)
