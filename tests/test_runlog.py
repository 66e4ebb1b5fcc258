"""The MCAP race log (admpcc.runlog): schemas, one message per step, cut-off files, CLI.

Synthetic rows test the writer and reader quickly; one real one-lap race (``admpcc race``, shared
by a module fixture) checks the whole chain, and one race killed with SIGKILL checks that a run
that dies mid-lap leaves a readable log.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from admpcc import SurfaceMap, Track, cli
from admpcc.controllers import Action
from admpcc.model import ETA_GT, STATE_NAMES, eta_from_mu
from admpcc.runlog import (
    PER_STEP_TOPICS,
    SCENE_TOPICS,
    STEP_SCHEMAS,
    RaceLogWriter,
    format_info,
    read_log,
)
from admpcc.tracks import resolve_track

DT = 0.05
ZONES = [(340.0, 400.0, 0.7), (670.0, 740.0, 0.75)]


@pytest.fixture(scope="module")
def kart():
    return Track.from_csv(resolve_track("kart"))


def synthetic_row(k: int) -> dict:
    """Step ``k`` with values that encode ``k``, so the reader's output can be checked exactly."""
    action = Action(u=np.array([0.01 * k, 10.0 * k]), eta=eta_from_mu(1.0), q=np.array([1.0, 1000.0, 250.0 + k]),
                    plan_xy=np.full((21, 2), float(k)), ref_xy=np.ones((21, 2)), solver_ok=k % 7 != 0,
                    status="ok", timings_ms={"mpcc": 1.0 + k, "total": 2.0 + k})
    info = {"state": np.arange(7.0) + k, "theta": 0.5 * k, "progress": 0.5 * k, "lateral_offset": -0.01 * k,
            "laps": k // 50, "lap_completed": k % 50 == 49, "crashed": False, "applied": np.array([0.0, 5.0 * k]),
            "saturated": (k % 2 == 0, False), "mu": 1.2}
    return {"time": DT * (k + 1), "info": info, "action": action, "mu_true": 1.2, "eta_true": ETA_GT}


def write_synthetic(path: Path, track, n: int, summary: dict | None = None, **kw) -> Path:
    with RaceLogWriter(path, track=track, surface=SurfaceMap(1.2, ZONES), half_width=4.0,
                       metadata={"controller": "mpcc", "dt": DT}, **kw) as log:
        for k in range(n):
            log.write_step(synthetic_row(k))
        log.finish(summary)
    return path


def mcap_counts_and_schemas(path: Path):
    """Per-topic message counts and (schema name, schema encoding, message encoding) from the
    file's own summary section, as any MCAP tool would see them."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_id = {c.id: c for c in summary.channels.values()}
    counts = {by_id[i].topic: n for i, n in summary.statistics.channel_message_counts.items()}
    kinds = {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                       c.message_encoding) for c in by_id.values()}
    return counts, kinds


def test_channels_use_foxglove_protobuf_or_json_schema(tmp_path, kart):
    path = write_synthetic(tmp_path / "run.mcap", kart, 30, summary={"steps": 30})
    counts, kinds = mcap_counts_and_schemas(path)
    for topic, cls in SCENE_TOPICS.items():
        assert kinds[topic] == (cls.DESCRIPTOR.full_name, "protobuf", "protobuf")
        assert kinds[topic][0].startswith("foxglove.")
    for topic in [*STEP_SCHEMAS, "/summary"]:
        assert kinds[topic][1:] == ("jsonschema", "json")
    assert {t: counts[t] for t in PER_STEP_TOPICS} == dict.fromkeys(PER_STEP_TOPICS, 30)
    assert counts["/track"] == counts["/car/body"] == counts["/summary"] == 1


def test_messages_decode_and_log_time_is_simulation_time(tmp_path, kart):
    path = write_synthetic(tmp_path / "run.mcap", kart, 25)
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        schemas = {}
        for schema, channel, message in reader.iter_messages():
            schemas[channel.topic] = schema
            if channel.topic in PER_STEP_TOPICS:
                assert message.log_time % round(DT * 1e9) == 0 and message.log_time > 0
            if channel.message_encoding == "json":
                json.loads(message.data)
        f.seek(0)
        poses = [m for _, _, _, m in make_reader(f, decoder_factories=[DecoderFactory()])
                 .iter_decoded_messages(topics=["/car/pose"])]
    assert [p.pose.position.x for p in poses] == [float(k) for k in range(25)]
    # Every JSON Schema is an object schema, which Foxglove requires.
    for topic in STEP_SCHEMAS:
        assert json.loads(schemas[topic].data)["type"] == "object"


def test_reader_returns_one_row_per_step_with_named_columns(tmp_path, kart):
    log = read_log(write_synthetic(tmp_path / "run.mcap", kart, 40, summary={"steps": 40}))
    assert log.complete and log.n_steps == 40 and log.summary == {"steps": 40}
    np.testing.assert_allclose(log.steps["time"], DT * (np.arange(40) + 1))
    np.testing.assert_array_equal(log.steps["state.vx"], np.arange(40) + 3.0)
    np.testing.assert_array_equal(log.steps["input.Fa"], 10.0 * np.arange(40))
    np.testing.assert_array_equal(log.steps["q.q_v"], 250.0 + np.arange(40))
    np.testing.assert_array_equal(log.steps["timing.total"], 2.0 + np.arange(40))
    np.testing.assert_array_equal(log.steps["progress.lap"], np.arange(40) // 50)
    np.testing.assert_allclose(log.steps["eta.used.Df"], eta_from_mu(1.0)[3])
    np.testing.assert_allclose(log.steps["eta.true.Df"], ETA_GT[3])
    np.testing.assert_allclose(log.steps["eta.mu_used"], 1.0, rtol=1e-9)
    assert log.steps["timing.solver_ok"].dtype == bool and not log.steps["timing.solver_ok"][0]
    assert log.metadata == {"controller": "mpcc", "dt": str(DT)}


def test_track_scene_holds_edges_and_zones(tmp_path, kart):
    geom = read_log(write_synthetic(tmp_path / "run.mcap", kart, 1)).track
    assert geom.zones == ZONES and geom.default_mu == 1.2
    assert geom.length == pytest.approx(kart.length)
    np.testing.assert_allclose(np.linalg.norm(geom.left - geom.right, axis=1), 8.0, rtol=1e-6)
    np.testing.assert_allclose(geom.centre, (geom.left + geom.right) / 2, atol=1e-9)


def test_cut_off_file_reads_whole_steps_up_to_its_last_record(tmp_path, kart):
    data = write_synthetic(tmp_path / "full.mcap", kart, 200, flush_every=10).read_bytes()
    seen = []
    for cut in [*range(9), *np.linspace(9, len(data), 40).astype(int)]:
        part = tmp_path / "part.mcap"
        part.write_bytes(data[:cut])
        log = read_log(part)
        assert not log.complete or cut == len(data)
        counts = {log.counts.get(t, 0) for t in PER_STEP_TOPICS}
        assert counts == {log.n_steps}  # chunks end between steps: no step is half there
        np.testing.assert_array_equal(log.steps.get("state.X", []), np.arange(log.n_steps, dtype=float))
        seen.append(log.n_steps)
    assert seen == sorted(seen) and seen[-1] == 200 and any(0 < n < 200 for n in seen)


def test_info_and_csv_export(tmp_path, kart, capsys):
    path = write_synthetic(tmp_path / "run.mcap", kart, 12, summary={"steps": 12})
    assert cli.main(["log", "info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "12 control steps" in out and "foxglove.SceneUpdate" in out and "admpcc.Timing" in out
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.startswith("  /")}
    assert all(rows[t][0] == "12" for t in PER_STEP_TOPICS) and rows["/track"] == ["1", "foxglove.SceneUpdate"]
    csv_path = tmp_path / "steps.csv"
    assert cli.main(["log", "export", str(path), "--csv", str(csv_path)]) == 0
    lines = csv_path.read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 13 and header[0] == "time"
    for col in (*(f"state.{n}" for n in STATE_NAMES), "input.ddelta", "input.Fa", "eta.used.Bf", "q.q_c",
                "progress.theta", "progress.lateral_offset", "progress.lap", "timing.total", "timing.mpcc"):
        assert col in header
    assert format_info(read_log(path)).splitlines()[0].endswith("run.mcap")
    (tmp_path / "notes.txt").write_text("not a log")
    assert cli.main(["log", "info", str(tmp_path / "notes.txt")]) == 2
    assert "not an MCAP file" in capsys.readouterr().err


def _has_path(schema: dict, fields: list[str]) -> bool:
    """Whether a JSON Schema allows the field path (``/timing`` takes any extra number)."""
    if not fields:
        return True
    props = schema.get("properties", {})
    if fields[0] in props:
        return _has_path(props[fields[0]], fields[1:])
    return len(fields) == 1 and bool(schema.get("additionalProperties"))


def test_foxglove_layout_shows_only_logged_topics_and_fields():
    layout = json.loads((Path(__file__).resolve().parents[1] / "foxglove" / "admpcc-layout.json").read_text())
    panels = layout["configById"]
    assert set(panels["3D!race"]["topics"]) <= set(SCENE_TOPICS) and panels["3D!race"]["followTf"] == "car"
    plotted = [p["value"] for key, panel in panels.items() if key.startswith("Plot!") for p in panel["paths"]]
    assert len(plotted) >= 10
    for path in plotted:
        topic, *fields = path.split(".")
        assert topic in STEP_SCHEMAS and _has_path(STEP_SCHEMAS[topic][1], fields), path
    placed = json.dumps(layout["layout"])
    assert all(f'"{key}"' in placed for key in panels)


# -- real races ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def one_lap(tmp_path_factory) -> Path:
    """``admpcc race`` of the quick scenario (one lap of kart with the MPCC), run in-process."""
    out = tmp_path_factory.mktemp("race")
    assert cli.main(["race", "--out", str(out), "--quiet"]) == 0
    return out


def test_race_log_has_one_message_per_control_step(one_lap):
    summary = json.loads((one_lap / "summary.json").read_text())
    counts, kinds = mcap_counts_and_schemas(one_lap / "run.mcap")
    assert summary["completed_laps"] == 1
    assert {t: counts[t] for t in PER_STEP_TOPICS} == dict.fromkeys(PER_STEP_TOPICS, summary["steps"])
    assert all(kinds[t][0].startswith("foxglove.") for t in SCENE_TOPICS)
    log = read_log(one_lap / "run.mcap")
    assert log.complete and log.summary == summary and log.n_steps == summary["steps"]
    np.testing.assert_allclose(np.diff(log.steps["time"]), DT, atol=1e-9)
    # The log holds what the summary was computed from.
    assert np.mean(np.abs(log.steps["progress.lateral_offset"])) == pytest.approx(summary["avg_lateral_offset_m"])
    assert np.mean(log.steps["timing.total"]) == pytest.approx(summary["compute_ms"]["mean"])
    assert np.mean(log.steps["state.vx"]) == pytest.approx(summary["avg_vx_mps"])


def test_race_writes_the_plots(one_lap):
    for name in ("trajectory", "speed", "eta", "q", "compute"):
        png = one_lap / f"{name}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_race_killed_mid_lap_leaves_a_readable_log(tmp_path):
    out, errors = tmp_path / "killed", tmp_path / "stderr.txt"
    with open(errors, "wb") as err:  # a file, not a pipe: nobody reads it while the race runs
        proc = subprocess.Popen([sys.executable, "-m", "admpcc.cli", "race", "--out", str(out), "--quiet"],
                                stdout=subprocess.DEVNULL, stderr=err)
    try:
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and proc.poll() is None:
            if (out / "run.mcap").exists() and read_log(out / "run.mcap").n_steps >= 60:
                break
            time.sleep(0.5)
        assert proc.poll() is None, f"race ended before it was killed: {errors.read_text()[-2000:]}"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    log = read_log(out / "run.mcap")
    assert not log.complete and log.summary is None and not (out / "summary.json").exists()
    assert log.n_steps >= 60 and {log.counts[t] for t in PER_STEP_TOPICS} == {log.n_steps}
    assert log.track is not None and log.metadata["controller"] == "mpcc"
    np.testing.assert_allclose(log.steps["time"], DT * (np.arange(log.n_steps) + 1), atol=1e-9)
    assert 0 < log.steps["progress.progress"][-1] < log.track.length  # mid-lap
