"""Shared test fixtures: where the real circuits are, found as the CLI finds them.

A real circuit (TUM FTM racetrack database) is read from ``../shared/tracks`` beside the checkout
when present (``ADMPCC_SHARED_TRACKS`` overrides the folder), else wherever
:func:`admpcc.tracks.resolve_track` finds it (``ADMPCC_TRACK_PATH``, the download cache), so
that on a fresh clone ``admpcc tracks fetch Oschersleben`` turns the real-track tests on. It is
read there, never copied into the repository.
"""

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_TRACKS = Path(os.environ.get("ADMPCC_SHARED_TRACKS", REPO.parent / "shared" / "tracks"))


def find_real_track(name: str = "Oschersleben") -> Path | None:
    """The CSV of the real circuit ``name``, or ``None`` where neither place has it."""
    from admpcc import tracks

    if (SHARED_TRACKS / f"{name}.csv").is_file():
        return SHARED_TRACKS / f"{name}.csv"
    try:
        return tracks.resolve_track(name)
    except tracks.TrackNotFoundError:
        return None


def real_track(name: str = "Oschersleben") -> Path:
    """:func:`find_real_track`, or a skip that says which command enables the test."""
    path = find_real_track(name)
    if path is None:
        pytest.skip(f"real circuit {name} not found: `admpcc tracks fetch {name}` enables this test "
                    f"(or the TUM FTM folder at {SHARED_TRACKS})")
    return path


REAL_TRACK_FIXTURES = {"oschersleben"}
"""Fixtures that read a real circuit: their tests are marked ``needs_track``."""
SLOW_FIXTURES = {"small_states", "small_labels", "report", "swept", "one_lap", "crash"}
"""Fixtures that race or label (seconds to tens of seconds): their tests are marked ``slow``."""


def pytest_collection_modifyitems(items):
    for item in items:
        used = set(getattr(item, "fixturenames", ()))
        if REAL_TRACK_FIXTURES & used:
            item.add_marker(pytest.mark.needs_track)
        if SLOW_FIXTURES & used:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def oschersleben():
    import admpcc

    return admpcc.Track.from_csv(real_track("Oschersleben"), scale=0.25)


@pytest.fixture(scope="session")
def kart():
    import admpcc

    return admpcc.Track.from_csv(REPO / "tracks" / "kart.csv")


@pytest.fixture(scope="session")
def small_states(tmp_path_factory):
    """About ten states of the project's kart track at two frictions (``admpcc labels collect``)."""
    from admpcc.labels import collect

    out = tmp_path_factory.mktemp("states")
    manifest = collect(out, "quick", mus=(0.8, 1.2), every=240, progress=False)
    assert 8 <= manifest["rows"] <= 14
    return out


@pytest.fixture(scope="session")
def small_labels(small_states, tmp_path_factory):
    """Their labels with a small setting (``H = 10``, 2 rollouts), made in process."""
    from admpcc.labels import LabelSettings, generate

    out = tmp_path_factory.mktemp("labels")
    generate(small_states, out, settings=LabelSettings(H=10, iters=2), progress=False)
    return out
