"""admpcc reproduce on a tiny setting: both tables and the robustness table, with the expected
columns, and their numbers equal to the races' summary.json."""

import csv
import json

import numpy as np
import pytest

from admpcc.training.train import train
from admpcc.reproduce import reproduce
from admpcc.layouts import ZONE_MU, zone_layout
from admpcc.reproduce.tables import ROBUST_COLUMNS, TABLE_COLUMNS


@pytest.fixture(scope="module")
def report(small_labels, tmp_path_factory):
    model = tmp_path_factory.mktemp("model")
    train([small_labels], model, trees=20, depth=3, include_invalid=True)
    out = tmp_path_factory.mktemp("reproduce")
    path = reproduce(out, laps=1, solvers=("fatrop",), variants=1, executor="serial", single="quick",
                     multi="kart-multi", controllers=("mpcc", "ad-mpcc", "oracle"), model=str(model),
                     progress=False)
    return out, path


def _csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def test_tables_have_the_expected_columns_and_the_races_numbers(report):
    out, path = report
    text = path.read_text()
    for heading in ("## Table I", "## Table II", "## Robustness"):
        assert heading in text
    for name, columns, n in (("table1.csv", TABLE_COLUMNS, 3), ("table2.csv", TABLE_COLUMNS, 3),
                             ("robustness.csv", ROBUST_COLUMNS, 3)):
        rows = _csv(out / name)
        assert tuple(rows[0]) == columns and len(rows) == n
    for table, name in (("I", "table1.csv"), ("II", "table2.csv")):
        for row in _csv(out / name):
            s = json.loads((out / "runs" / f"{table}-fatrop-{row['controller']}" / "summary.json").read_text())
            assert float(row["vx"]) == s["avg_vx_mps"] and float(row["offset_m"]) == s["avg_lateral_offset_m"]
            assert float(row["compute_p99_ms"]) == s["compute_ms"]["p99"]
            assert int(row["steps"]) == s["steps"] and int(row["completed_laps"]) == s["completed_laps"]
            assert (row["lap_s"] == "") == (s["avg_lap_time_s"] is None)
    for row in _csv(out / "robustness.csv"):
        s = json.loads((out / "runs" / f"robust000-fatrop-{row['controller']}" / "summary.json").read_text())
        assert int(row["completed"]) == int(s["outcome"] == "completed") and int(row["variants"]) == 1
    assert "table1-fatrop-trajectories.png" in text and (out / "table1-fatrop-trajectories.png").is_file()


def test_ratios_and_analysis_follow_from_the_summaries(report):
    """Table I's ratios are each race's lap time and offset over the MPCC's of the same solver,
    and the analysis's verdicts are the ones those numbers give."""
    out, path = report
    text = path.read_text()
    summaries = {c: json.loads((out / "runs" / f"I-fatrop-{c}" / "summary.json").read_text())
                 for c in ("mpcc", "ad-mpcc")}
    base = summaries["mpcc"]
    rows = {r["controller"]: r for r in _csv(out / "table1.csv")}
    for c, s in summaries.items():
        if s["outcome"] == "completed" and base["outcome"] == "completed":
            assert float(rows[c]["lap_ratio"]) == pytest.approx(s["avg_lap_time_s"] / base["avg_lap_time_s"], rel=1e-12)
            assert float(rows[c]["offset_ratio"]) == pytest.approx(
                s["avg_lateral_offset_m"] / base["avg_lateral_offset_m"], rel=1e-12)
        else:
            assert rows[c]["lap_ratio"] == ""
    learned = summaries["ad-mpcc"]
    faster = learned["outcome"] == "completed" and learned["avg_lap_time_s"] < base["avg_lap_time_s"]
    assert ("**holds** here." if faster else "**does not hold** here.") in text
    if learned["outcome"] == "completed":
        assert f"ad-mpcc: lap / MPCC {float(rows['ad-mpcc']['lap_ratio']):.3f}" in text
    multi = {c: json.loads((out / "runs" / f"II-fatrop-{c}" / "summary.json").read_text()) for c in ("mpcc", "ad-mpcc")}
    done = [c for c in ("mpcc", "ad-mpcc") if multi[c]["outcome"] == "completed"]
    assert f"Completed: {', '.join(done) or 'none'};" in text
    assert ("**is reproduced**" if done == ["ad-mpcc"] else "**is not reproduced**") in text
    for row in _csv(out / "robustness.csv"):
        assert float(row["completion_rate"]) == int(row["completed"]) / int(row["variants"])
    oracle = json.loads((out / "runs" / "II-fatrop-oracle" / "summary.json").read_text())
    assert "## Against the oracle" in text
    if oracle["outcome"] == "completed":
        assert f"the oracle laps in {oracle['avg_lap_time_s']:.2f} s" in text
        if multi["ad-mpcc"]["outcome"] == "completed":
            share = multi["ad-mpcc"]["avg_lap_time_s"] / oracle["avg_lap_time_s"]
            assert f"ad-mpcc {share:.3f} of its lap time" in text
    assert "Most completions: oracle" not in text  # a reference, not a rival


def test_a_second_run_reuses_the_finished_races(report):
    out, path = report
    before = {p: p.stat().st_mtime_ns for p in (out / "runs").glob("*/summary.json")}
    from admpcc.runs import run_spec

    key = "I-fatrop-mpcc"
    spec = json.loads((out / "runs" / key / "summary.json").read_text())["spec"]
    run_spec(spec, str(out))
    assert (out / "runs" / key / "summary.json").stat().st_mtime_ns == before[out / "runs" / key / "summary.json"]


def test_zone_layouts_are_seeded_and_valid():
    rng = np.random.default_rng
    assert zone_layout(900.0, rng(3)) == zone_layout(900.0, rng(3))
    for seed in range(50):
        zones = zone_layout(900.0, rng(seed))
        assert 1 <= len(zones) <= 3
        for (a, b, mu), nxt in zip(zones, zones[1:] + ((None, None, None),)):
            assert 0 <= a < b < 900.0 and ZONE_MU[0] <= mu <= ZONE_MU[1]
            assert nxt[0] is None or nxt[0] >= b + 29.9


def test_tuned_rows_race_the_tuned_constants(tmp_path):
    from admpcc.reproduce.plan import build_plan
    from admpcc.reproduce.tables import row_name
    from admpcc.runs import scenario_of

    best = tmp_path / "best.toml"
    best.write_text("[controller.mpcc]\nq = [2.0, 900.0, 1500.0]\nprofile_factor = 0.9\n")
    plan = build_plan("quick", "kart-multi", 1, ["fatrop"], 1, 0, 900.0, ("mpcc",), tuned={"mpcc": str(best)})
    keys = {s.key for s in plan}
    assert {"I-fatrop-mpcc", "I-fatrop-mpcc-tuned", "robust000-fatrop-mpcc-tuned"} <= keys
    tuned = next(s for s in plan if s.key == "I-fatrop-mpcc-tuned").to_dict()
    s = scenario_of(tuned)
    assert s.controller.mpcc.q == (2.0, 900.0, 1500.0) and s.controller.mpcc.profile_factor == 0.9
    assert s.controller.tuned == str(best.resolve())
    assert scenario_of(next(s for s in plan if s.key == "I-fatrop-mpcc").to_dict()).controller.mpcc.q == (1.0, 1000.0, 250.0)
    assert row_name({"controller": "mpcc", "spec": tuned}) == "mpcc-tuned"
