"""A car that spins is reported where it spun (admpcc.spin): the race ends there, as ``spun``, at
the furthest progress it reached, and driving the wrong way never counts as progress."""

from __future__ import annotations

import math

import numpy as np
import pytest

from admpcc.controllers import Action
from admpcc.defaults import ETA_GT, Q0
from admpcc.race import run_race
from admpcc.runlog import read_log
from admpcc.scenarios import parse_scenario
from admpcc.spin import SPIN_BACK_M, SPIN_HOLD_S, SpinWatch

DT = 0.05


class Straight:
    """A track along +x: the direction is 0 everywhere."""

    length = 1000.0

    def point(self, theta):
        return theta, 0.0, 1.0, 0.0, 0.0, 0.0


def _watch(headings_deg, progress):
    watch = SpinWatch(Straight(), DT)
    for k, (h, p) in enumerate(zip(headings_deg, progress)):
        if watch.update(np.array([p, 0.0, math.radians(h), 5.0, 0, 0, 0]), p, p):
            return watch, k
    return watch, None


def test_a_heading_held_against_the_track_is_a_spin_where_the_car_was_furthest():
    hold = round(SPIN_HOLD_S / DT)
    headings = [0.0] * 20 + list(np.linspace(0, 150, 10)) + [150.0] * 40
    progress = list(np.arange(30) * 0.2) + [5.8] * 40
    watch, k = _watch(headings, progress)
    first_past = next(i for i, h in enumerate(headings) if h > 100.0)
    assert k == first_past + hold - 1
    assert watch.spun and watch.furthest == pytest.approx(5.8) and watch.furthest_step == 29


def test_driving_the_wrong_way_is_a_spin_and_never_progress():
    progress = list(np.linspace(0.0, 50.0, 51)) + list(np.linspace(49.5, 30.0, 40))
    watch, k = _watch([0.0] * len(progress), progress)  # the heading alone says nothing here
    assert watch.spun and watch.furthest == 50.0
    assert progress[k] < 50.0 - SPIN_BACK_M and progress[k - 1] >= 50.0 - SPIN_BACK_M


def test_a_brief_slide_that_recovers_is_not_a_spin():
    hold = round(SPIN_HOLD_S / DT)
    headings = [0.0] * 10 + [120.0] * (hold - 1) + [30.0] * 10 + [0.0] * 50
    progress = list(np.arange(len(headings)) * 0.5)
    watch, k = _watch(headings, progress)
    assert k is None and not watch.spun


class TurnAround:
    """Drives on, then steers to full lock at walking pace: the car turns round in a corridor wider
    than its U-turn, and would drive the wrong way."""

    name = "turn-around"
    failures = 0

    def reset(self, obs):
        pass

    def act(self, obs):
        steer = 0.4 if obs.time >= 2.0 else 0.0
        drive = 1225.887 * (0.5 * (4.0 - obs.state[3]))
        return Action(u=np.array([steer, drive]), eta=np.asarray(ETA_GT), q=np.asarray(Q0),
                      plan_xy=np.zeros((1, 2)), ref_xy=np.zeros((1, 2)), solver_ok=True, status="scripted")


@pytest.fixture
def wide_circle(tmp_path):
    a = 2 * np.pi * np.arange(400) / 400
    path = tmp_path / "wide.csv"
    rows = [f"{100 * np.sin(t):.4f},{100 * (1 - np.cos(t)):.4f},25.0,25.0" for t in a]
    path.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n")
    return path


def test_a_race_that_turns_round_ends_spun_where_it_turned(wide_circle, tmp_path):
    scenario = parse_scenario({"track": str(wide_circle), "vx0": 4.0, "laps": 1}, "wide", "test")
    summary, rec, sim, *_ = run_race(scenario, progress=False, controller_factory=lambda track: TurnAround(),
                                     log_path=tmp_path / "run.mcap")
    progress = np.array([r["info"]["progress"] for r in rec.rows])
    assert summary["outcome"] == "spun" and summary["spun"] and not summary["crashed"]
    assert summary["failure_m"] == pytest.approx(progress.max()) and summary["failure_m"] > 0
    assert progress.max() - progress[-1] < SPIN_BACK_M  # it ended before driving far the wrong way
    assert summary["completed_laps"] == 0 and summary["crash_progress_m"] is None
    assert summary["failure_reason"].startswith(f"spun at {summary['failure_m']:.0f} m")
    assert "against the track" in summary["failure_reason"]
    assert read_log(tmp_path / "run.mcap").summary["outcome"] == "spun"


@pytest.mark.slow
def test_realtime_runs_the_plant_against_the_wall_clock(wide_circle):
    import time

    scenario = parse_scenario({"track": str(wide_circle), "vx0": 4.0, "laps": 1}, "wide", "test")
    started = time.perf_counter()
    summary, *_ = run_race(scenario, progress=False, controller_factory=lambda track: TurnAround(), realtime=True)
    wall = time.perf_counter() - started
    assert summary["realtime"] and summary["overruns"] >= 0
    assert wall >= summary["time_s"] - DT  # one period of wall time per period simulated
