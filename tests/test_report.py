"""``admpcc report`` (admpcc.report): the tables in the paper's layout and the overlay figures.

The runs here are open-loop: the real plant (``Sim``) driven straight on full throttle until it
leaves the kart track at the first corner, logged by the real writer and summarised by the real
``summarize``, so the report reads genuine folders in a second instead of minutes of MPCC.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from admpcc import Sim, SurfaceMap, Track, cli
from admpcc.controllers import Action
from admpcc.model import ETA_GT, VehicleParams
from admpcc.race import RaceRecorder, summarize
from admpcc.report import ReportError, Run, load_runs, results_table, write_report
from admpcc.runlog import RaceLogWriter
from admpcc.scenarios import load_scenario
from admpcc.tracks import resolve_track


def straight_run(folder: Path, controller: str, drive_force: float) -> Path:
    """A run folder (``summary.json``, ``run.mcap``) of a car that never steers."""
    scenario = load_scenario("kart-multi")
    track = Track.from_csv(resolve_track(scenario.track))
    surface = SurfaceMap(scenario.mu, list(scenario.zones_m(track.length)))
    sim = Sim(track, surface, x0=track.start_state(0.0, scenario.vx0), theta0=0.0, dt=scenario.dt)
    rec, u = RaceRecorder(), np.array([0.0, drive_force])
    folder.mkdir(parents=True)
    meta = {"controller": controller, "scenario": scenario.name, "dt": scenario.dt}
    with RaceLogWriter(folder / "run.mcap", track=track, surface=surface, metadata=meta) as log:
        while not sim.crashed and sim.time < 60.0:
            x = sim.state
            ahead = x[:2] + np.outer(np.arange(21), [np.cos(x[2]), np.sin(x[2])])
            action = Action(u=u, eta=ETA_GT, q=np.array([1.0, 1000.0, 250.0]), plan_xy=ahead, ref_xy=ahead,
                            solver_ok=True, status="open loop", timings_ms={"total": 0.5 + drive_force / 1e4})
            mu_true, eta_true = sim.mu, sim.eta
            rec.record(sim.step(u), action, mu_true, eta_true, sim.time)
            log.write_step(rec.rows[-1])
        assert sim.crashed, "the straight-line car should leave the road at the first corner"
        summary = summarize(scenario, controller, sim, surface, rec, VehicleParams())
        log.finish(summary)
    (folder / "summary.json").write_text(json.dumps(summary))
    return folder


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory) -> list[Path]:
    base = tmp_path_factory.mktemp("runs")
    return [straight_run(base / "slow", "mpcc", 500.0), straight_run(base / "fast", "ad-mpcc", 3000.0)]


def fake_summary(controller: str, crashed: bool, lap_time: float | None, vx: float) -> dict:
    return {"controller": controller, "scenario": "single-surface", "track": "Oschersleben", "scale": 0.25,
            "laps_requested": 10, "completed_laps": 3 if crashed else 10, "crashed": crashed,
            "crash_progress_m": 2412.4 if crashed else None, "avg_lap_time_s": lap_time, "avg_vx_mps": vx,
            "avg_lateral_offset_m": 1.5, "compute_ms": {"mean": 20.0, "p99": 40.0},
            "solver_failures": 0, "steps": 100}


def test_table_has_the_papers_layout_and_marks_the_best_finisher():
    runs = [Run("mpcc", Path("a"), fake_summary("mpcc", False, 75.57, 11.383), None),
            Run("diff-mpcc", Path("b"), fake_summary("diff-mpcc", False, 64.08, 13.591), None),
            Run("a-mpcc", Path("c"), fake_summary("a-mpcc", True, 70.0, 14.0), None)]
    rows = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
            for line in results_table(runs).splitlines()}
    assert rows[""] == ["mpcc", "diff-mpcc", "a-mpcc"]
    assert rows["Avg. lap time [s]"] == ["75.57", "**64.08**", "*crashed*"]
    assert rows["Avg. $v_x$ [m/s]"] == ["11.383", "**13.591**", "*crashed*"]  # a crashed run never wins
    assert rows["Avg. lateral offset [m]"] == ["**1.500**", "**1.500**", "*crashed*"]
    assert rows["Avg. comp. time [ms]"][0] == "**20.00**"
    assert rows["Ended"] == ["completed", "completed", "crashed at 2412 m"]
    assert rows["Completed laps"] == ["10/10", "10/10", "3/10"]


def test_labels_of_the_same_controller_name_their_folders(two_runs, tmp_path):
    again = straight_run(tmp_path / "again", "mpcc", 800.0)
    labels = [r.label for r in load_runs([*two_runs, again])]
    assert labels == ["mpcc (slow)", "ad-mpcc", "mpcc (again)"]


def test_report_of_two_runs_writes_table_and_overlays(two_runs, tmp_path):
    out = tmp_path / "report"
    assert cli.main(["report", *map(str, two_runs), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "## Table 1: kart-multi" in md and "| | mpcc | ad-mpcc |" in md
    assert md.count("*crashed*") == 2 * 5  # both leave the road at the first corner
    for suffix in ("trajectories", "speed", "eta"):
        png = out / f"kart-multi-{suffix}.png"
        assert f"]({png.name})" in md and png.read_bytes()[:4] == b"\x89PNG"


def test_runs_are_grouped_by_scenario(two_runs, tmp_path):
    other = tmp_path / "other"
    other.mkdir()
    summary = json.loads((two_runs[0] / "summary.json").read_text())
    (other / "summary.json").write_text(json.dumps({**summary, "scenario": "quick"}))
    md = write_report([*two_runs, other], tmp_path / "out").read_text()
    assert "## Table 1: kart-multi" in md and "## Table 2: quick" in md
    assert "No run.mcap for mpcc (other): left out of the figures." in md


def test_lap_selection_keeps_only_that_lap(two_runs, tmp_path):
    md = write_report(two_runs, tmp_path / "out", lap=2).read_text()
    assert "No steps, lap 2 in mpcc, ad-mpcc." in md and ".png" not in md


def test_a_folder_without_summary_is_an_error(tmp_path, capsys):
    with pytest.raises(ReportError, match="no summary.json"):
        load_runs([tmp_path])
    assert cli.main(["report", str(tmp_path), "--out", str(tmp_path / "out")]) == 2
    assert "no summary.json" in capsys.readouterr().err
