"""The crash explanation (admpcc.crash) on a logged crash: the kart track at a friction far below
the one the MPCC believes, so the car runs wide in the first corner after the main straight."""

import dataclasses

import numpy as np
import pytest

from admpcc import Track
from admpcc.crash import CrashSteps, analyse_crash, explain_crash, steps_from_log, steps_from_rows
from admpcc.defaults import ETA_GT
from admpcc.race import format_summary, run_race
from admpcc.runlog import read_log
from admpcc.scenarios import load_scenario
from admpcc.tracks import resolve_track

MU_ROAD = 0.4  # the MPCC believes eta(1.2)


@pytest.fixture(scope="module")
def crash(tmp_path_factory):
    s = load_scenario("quick")
    s = s.with_changes({"surface.mu": MU_ROAD, "controller.mpcc.solver": "fatrop"})
    log_path = tmp_path_factory.mktemp("crash") / "run.mcap"
    summary, rec, _, _, track = run_race(s, "mpcc", progress=False, log_path=log_path)
    assert summary["crashed"], "the scenario must crash for these tests"
    return summary, rec, track, log_path


def test_the_sentence_names_the_corner_the_speed_and_the_side(crash):
    summary, rec, track, _ = crash
    facts = analyse_crash(steps_from_rows(rec.rows), track)
    sentence = summary["crash_reason"]
    assert sentence == facts.sentence()
    # The tightest centre-line radius of the stretch, from the Rust core's own curvature.
    e = track.export()
    theta, kappa = np.asarray(e["theta"]), np.abs(np.asarray(e["kappa"]))
    p_crash = summary["crash_progress_m"]
    t0 = rec.rows[max(0, len(rec.rows) - 1 - 40)]["info"]["theta"]
    near = (theta >= t0) & (theta <= p_crash + 10.0)
    radius = 1.0 / kappa[near].max()
    assert facts.corner_radius_m == pytest.approx(radius, rel=0.02)
    assert f"{facts.corner_radius_m:.1f} m-radius left-hand corner" in sentence
    # The first corner after the main straight turns left; the car leaves on the right: outside.
    assert facts.side == "right" and "on the right edge, the outside of the corner" in sentence
    assert f"at {p_crash:.0f} m" in sentence
    # The speed is a recorded one of the last two seconds, above both envelopes here.
    vx = [r["info"]["state"][3] for r in rec.rows[-41:]]
    assert min(vx) <= facts.entry_speed <= max(vx) and f"at {facts.entry_speed:.1f} m/s" in sentence
    assert facts.mu_believed == pytest.approx(1.2) and facts.mu_road == pytest.approx(MU_ROAD)
    assert facts.envelope_road < facts.envelope_speed
    assert f"at the road's mu {MU_ROAD:.2f} the envelope allowed {facts.envelope_road:.1f} m/s" in sentence
    assert facts.entry_speed > facts.envelope_road
    assert "front tyres past their peak slip angle" in sentence


def test_the_log_gives_the_same_explanation_and_the_summary_prints_it(crash):
    summary, _, track, log_path = crash
    log = read_log(log_path)
    assert explain_crash(steps_from_log(log), track) == summary["crash_reason"]
    assert log.summary["crash_reason"] == summary["crash_reason"]
    printed = format_summary(summary)
    assert "crash reason" in printed and " ".join(printed.split()).count(summary["crash_reason"][:60]) == 1


def _steps_on(track, thetas, offsets, crashed, solver_ok=None) -> CrashSteps:
    """A hand-made run along the centre line at 12 m/s, ``offsets`` to its left."""
    states = []
    for th, off in zip(thetas, offsets):
        x, y, dx, dy, _, _ = track.point(th)
        n = np.hypot(dx, dy)
        states.append([x - off * dy / n, y + off * dx / n, np.arctan2(dy, dx), 12.0, 0.0, 0.0, 0.0])
    n = len(thetas)
    return CrashSteps(states=np.array(states), theta=np.asarray(thetas, float), progress=np.asarray(thetas, float),
                      offset=np.asarray(offsets, float), crashed=np.asarray(crashed, bool),
                      eta_used=np.tile(ETA_GT, (n, 1)), eta_true=np.tile(ETA_GT, (n, 1)),
                      solver_ok=np.ones(n, bool) if solver_ok is None else np.asarray(solver_ok, bool))


def test_a_crash_on_a_straight_and_no_crash():
    track = Track.from_csv(resolve_track("kart"))
    thetas = np.linspace(40.0, 64.0, 41)  # the main straight
    offsets = np.linspace(0.0, 4.2, 41)
    ok = np.ones(41, bool)
    ok[-3:] = False
    sentence = explain_crash(_steps_on(track, thetas, offsets, thetas >= 63.9, ok), track)
    assert sentence.startswith("left the track at 64 m on the left edge, on a straight at 12.0 m/s")
    assert "both axles within their peak slip angle" in sentence
    assert "3 failed MPCC solve(s) in the last 2 s" in sentence
    assert explain_crash(_steps_on(track, thetas, offsets * 0, np.zeros(41, bool)), track) is None
    bad = dataclasses.replace(_steps_on(track, thetas, offsets, thetas >= 63.9), crashed=np.ones(3, bool))
    with pytest.raises(ValueError, match="disagree in length"):
        analyse_crash(bad, track)
