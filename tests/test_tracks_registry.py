"""Track lookup, download and reading (admpcc.tracks), and the project's generated track.

Real TUM tracks are found as :mod:`conftest` finds them (``../shared/tracks`` beside the
repository, ``ADMPCC_SHARED_TRACKS``, else ``ADMPCC_TRACK_PATH`` and the download cache); tests
that need them are skipped, naming the command that enables them, when none has them.
"""

from __future__ import annotations

import functools
import hashlib
import http.server
import importlib.util
import os
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED_TRACKS as SHARED
from conftest import find_real_track

from admpcc import tracks

REPO = Path(__file__).resolve().parents[1]
OSCHERSLEBEN = find_real_track("Oschersleben")  # before any test points the cache elsewhere
def needs_shared(test):
    return pytest.mark.needs_track(pytest.mark.skipif(
        OSCHERSLEBEN is None,
        reason="real circuit Oschersleben not found: `admpcc tracks fetch Oschersleben` enables this test",
    )(test))


def needs_folder(test):
    return pytest.mark.needs_track(pytest.mark.skipif(
        not (SHARED / "Zandvoort.csv").is_file(),
        reason=f"the TUM FTM folder is not at {SHARED} (set ADMPCC_SHARED_TRACKS)",
    )(test))


@pytest.fixture(autouse=True)
def isolated(monkeypatch, tmp_path):
    """No user configuration leaks in; the cache is a fresh temporary folder."""
    monkeypatch.delenv(tracks.TRACK_PATH_ENV, raising=False)
    monkeypatch.delenv(tracks.TRACKS_URL_ENV, raising=False)
    monkeypatch.setenv(tracks.CACHE_ENV, str(tmp_path / "cache"))
    # A proxy from the environment must not intercept the local test server.
    for var in ("no_proxy", "NO_PROXY"):
        monkeypatch.setenv(var, "127.0.0.1,localhost")


def _write_track(path: Path, n: int = 8, radius: float = 20.0) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    angles = np.linspace(0, 2 * np.pi, n, endpoint=False)
    rows = [f"{radius * np.cos(a):.4f},{radius * np.sin(a):.4f},3.0,3.0" for a in angles]
    path.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n")
    return path


# -- resolution ----------------------------------------------------------------------------------


def test_project_track_is_found_by_name():
    # Packaging may link the files into admpcc/data/tracks; either way they are the same files.
    path = tracks.resolve_track("kart")
    assert path.resolve() == (REPO / "tracks" / "kart.csv").resolve()
    entry = {e.name: e for e in tracks.list_tracks()}["kart"]
    assert entry.source in ("package", "project") and entry.path == path
    layout = tracks.surface_layout_path("kart")
    assert layout.resolve() == (REPO / "tracks" / "kart.surface.toml").resolve()


def test_resolution_order(monkeypatch, tmp_path):
    # A fake installation: package data, a checkout's tracks/, two path folders, the cache.
    package = tmp_path / "checkout" / "python" / "admpcc"
    (tmp_path / "checkout" / "pyproject.toml").parent.mkdir(parents=True)
    (tmp_path / "checkout" / "pyproject.toml").write_text("")
    monkeypatch.setattr(tracks, "_PACKAGE_DIR", package)
    first, second = tmp_path / "first", tmp_path / "second"
    monkeypatch.setenv(tracks.TRACK_PATH_ENV, os.pathsep.join([str(first), "", str(second)]))
    places = {
        "package": package / "data" / "tracks",
        "project": tmp_path / "checkout" / "tracks",
        "first": first,
        "second": second,
        "cache": tmp_path / "cache" / "tracks",
    }
    for place in places.values():
        _write_track(place / "t.csv")
    assert [source for _, source in tracks.search_path()] == [
        "package", "project", tracks.TRACK_PATH_ENV, tracks.TRACK_PATH_ENV, "cache"
    ]
    for name, place in places.items():
        expected = place / "t.csv"
        assert tracks.resolve_track("t") == expected, name
        [entry] = [e for e in tracks.list_tracks() if e.name == "t"]
        assert entry.path == expected
        expected.unlink()  # the next place takes over
    with pytest.raises(tracks.TrackNotFoundError):
        tracks.resolve_track("t")


def test_installed_package_ignores_folders_outside_a_checkout(monkeypatch, tmp_path):
    package = tmp_path / "site-packages" / "admpcc"
    _write_track(tmp_path / "tracks" / "stray.csv")  # no pyproject.toml beside it
    monkeypatch.setattr(tracks, "_PACKAGE_DIR", package)
    assert [source for _, source in tracks.search_path()] == ["package", "cache"]
    with pytest.raises(tracks.TrackNotFoundError):
        tracks.resolve_track("stray")


def test_paths_are_used_directly(monkeypatch, tmp_path):
    path = _write_track(tmp_path / "sub" / "kart.csv")  # same stem as the project track
    assert tracks.resolve_track(str(path)) == path
    assert tracks.resolve_track(path) == path
    monkeypatch.chdir(tmp_path)
    assert tracks.resolve_track("sub/kart.csv") == Path("sub/kart.csv")
    assert tracks.is_track_path("x.csv") and not tracks.is_track_path("kart")
    with pytest.raises(tracks.TrackNotFoundError, match="track file not found"):
        tracks.resolve_track("sub/missing.csv")


def test_unknown_name_lists_search_path_and_fetch_command(monkeypatch, tmp_path):
    monkeypatch.setenv(tracks.TRACK_PATH_ENV, str(tmp_path / "extra"))
    with pytest.raises(tracks.TrackNotFoundError) as info:
        tracks.resolve_track("nowhere")
    message = str(info.value)
    assert "'nowhere'" in message and "admpcc tracks fetch" in message
    for folder, source in tracks.search_path():
        assert str(folder) in message and source in message
    # A pinned upstream name gets the exact command; a near miss gets a suggestion.
    with pytest.raises(tracks.TrackNotFoundError, match="admpcc tracks fetch Oschersleben"):
        tracks.resolve_track("Oschersleben")
    with pytest.raises(tracks.TrackNotFoundError, match="did you mean: Oschersleben"):
        tracks.resolve_track("oschersleben")


# -- fetching ------------------------------------------------------------------------------------


@pytest.fixture
def serve():
    """Start an HTTP server on 127.0.0.1 for a folder; returns (root URL, requested paths)."""
    servers = []

    def start(folder: Path) -> tuple[str, list[str]]:
        requests: list[str] = []

        class Handler(http.server.SimpleHTTPRequestHandler):
            def do_GET(self):
                requests.append(self.path)
                super().do_GET()

            def log_message(self, *args):  # keep the test output clean
                pass

        handler = functools.partial(Handler, directory=str(folder))
        server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        # A short poll interval makes shutdown() quick.
        threading.Thread(target=server.serve_forever, args=(0.02,), daemon=True).start()
        servers.append(server)
        return f"http://127.0.0.1:{server.server_address[1]}/", requests

    yield start
    for server in servers:
        server.shutdown()
        server.server_close()


@pytest.fixture
def mirror(tmp_path):
    """A folder laid out like upstream (``tracks/NAME.csv``) that tests may fill."""
    (tmp_path / "mirror" / "tracks").mkdir(parents=True)
    return tmp_path / "mirror"


@needs_shared
def test_fetch_verifies_and_caches(serve, mirror, tmp_path):
    (mirror / "tracks" / "Oschersleben.csv").write_bytes(OSCHERSLEBEN.read_bytes())
    root, requests = serve(mirror)
    url = root + "tracks/"
    path = tracks.fetch_track("Oschersleben", base_url=url)
    assert path == tmp_path / "cache" / "tracks" / "Oschersleben.csv"
    assert path.read_bytes() == OSCHERSLEBEN.read_bytes()
    assert hashlib.sha256(path.read_bytes()).hexdigest() == tracks.TUM_SHA256["Oschersleben"]
    assert tracks.resolve_track("Oschersleben") == path
    assert {e.name: e.source for e in tracks.list_tracks()}["Oschersleben"] == "cache"
    assert tracks.fetch_track("Oschersleben", base_url=url) == path
    assert requests == ["/tracks/Oschersleben.csv"]  # the verified copy was reused


@needs_folder
def test_fetch_uses_env_url_and_explicit_cache_dir(serve, monkeypatch, tmp_path):
    root, _ = serve(SHARED.parent)
    monkeypatch.setenv(tracks.TRACKS_URL_ENV, root + SHARED.name)  # no trailing slash
    path = tracks.fetch_track("Zandvoort", cache_dir=tmp_path / "elsewhere")
    assert path == tmp_path / "elsewhere" / "Zandvoort.csv"
    assert hashlib.sha256(path.read_bytes()).hexdigest() == tracks.TUM_SHA256["Zandvoort"]


@needs_shared
def test_fetch_rejects_checksum_mismatch(serve, mirror, tmp_path):
    data = bytearray(OSCHERSLEBEN.read_bytes())
    data[-3] = ord("9") if data[-3] != ord("9") else ord("8")
    (mirror / "tracks" / "Oschersleben.csv").write_bytes(bytes(data))
    root, _ = serve(mirror)
    with pytest.raises(tracks.TrackFetchError, match="checksum mismatch") as info:
        tracks.fetch_track("Oschersleben", base_url=root + "tracks")
    assert tracks.TUM_SHA256["Oschersleben"] in str(info.value)
    cache = tmp_path / "cache" / "tracks"
    assert not cache.exists() or list(cache.iterdir()) == []  # nothing saved, no partial file


def test_fetch_refuses_unknown_names_and_reports_http_errors(serve, mirror):
    with pytest.raises(tracks.TrackFetchError, match="not a track admpcc can fetch"):
        tracks.fetch_track("kart")
    root, _ = serve(mirror)  # empty mirror
    with pytest.raises(tracks.TrackFetchError, match="HTTP 404"):
        tracks.fetch_track("Austin", base_url=root + "tracks/")


def test_pinned_checksums_match_upstream_list():
    sums = SHARED / "SHA256SUMS"
    if not sums.is_file():
        pytest.skip(f"{sums} not found")
    upstream = dict(reversed(line.split()) for line in sums.read_text().splitlines() if line)
    assert {f"{name}.csv": digest for name, digest in tracks.TUM_SHA256.items()} == upstream


# -- reading and drawing -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "body, problem",
    [
        ("1,2,3\n", ":2: expected 4 values"),
        ("0,0,1,1\n1,0,1,x\n", ":3: not a number"),
        ("0,0,1,1\n1,0,-1,1\n1,1,1,1\n0,1,1,1\n", ":3: widths must be > 0"),
        ("0,0,1,1\n1,0,1,1\n1,1,1,1\n0,1,1,1\n0,0,1,1\n", ":6: the last point repeats the first"),
        ("0,0,1,1\n1,0,1,1\n", "needs at least 4 points"),
    ],
)
def test_read_track_csv_names_the_problem(tmp_path, body, problem):
    path = tmp_path / "bad.csv"
    path.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + body)
    with pytest.raises(tracks.TrackFormatError, match=problem):
        tracks.read_track_csv(path)


@needs_shared
def test_read_real_track():
    xy, w_right, w_left = tracks.read_track_csv(OSCHERSLEBEN)
    assert xy.shape == (len(w_right), 2) and len(w_left) == len(w_right) > 100
    length = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1).sum()
    assert 0.25 * length == pytest.approx(923, abs=5)  # SPEC section 2


def test_plot_track_writes_png(tmp_path):
    out = tracks.plot_track(
        tracks.resolve_track("kart"), tmp_path / "kart.png", scale=0.5, half_width=3.0,
        zones=[(100.0, 150.0, 0.7)], default_mu=1.2,
    )
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- the project's generated track ---------------------------------------------------------------


@functools.cache
def _generator():
    path = REPO / "tracks" / "generate.py"
    spec = importlib.util.spec_from_file_location("track_generator", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while it executes
    spec.loader.exec_module(module)
    return module


def test_kart_csv_is_up_to_date_with_its_description():
    _, xy, widths, _ = _generator().generate(REPO / "tracks" / "kart.toml")
    committed, w_right, w_left = tracks.read_track_csv(REPO / "tracks" / "kart.csv")
    assert committed.shape == xy.shape
    np.testing.assert_allclose(committed, xy, atol=1e-4)
    assert np.all(w_right == widths[0]) and np.all(w_left == widths[1]) and widths == (4.0, 4.0)


def test_kart_is_closed_long_enough_and_drivable():
    xy, _, _ = tracks.read_track_csv(REPO / "tracks" / "kart.csv")
    step = np.roll(xy, -1, axis=0) - xy
    chord = np.linalg.norm(step, axis=1)
    # Closed: the chord back to the first point is an ordinary step, and the heading turns
    # across it no more than anywhere else.
    assert chord.max() < 1.01 * np.median(chord) and chord.min() > 0.99 * np.median(chord)
    assert 2.0 <= np.median(chord) <= 5.0
    assert 800.0 <= chord.sum() <= 1200.0
    # Circumradius of every three consecutive points (wrapping round).
    a, b, c = xy, np.roll(xy, -1, axis=0), np.roll(xy, -2, axis=0)
    cross = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore"):
        radius = (np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - b, axis=1)
                  * np.linalg.norm(c - a, axis=1)) / (2 * cross)
    wheelbase, max_steer = 2.39268, 0.4189
    assert radius.min() >= 8.0 > wheelbase / np.tan(max_steer)
    # Net turning of exactly one anticlockwise loop.
    heading = np.arctan2(step[:, 1], step[:, 0])
    turn = np.angle(np.exp(1j * (np.roll(heading, -1) - heading)))
    assert turn.sum() == pytest.approx(2 * np.pi, abs=1e-9)


@pytest.mark.parametrize(
    "change, problem",
    [
        ({1: {"angle_deg": 80.0}}, "turn by 350"),
        ({1: {"radius_m": 5.0}}, "below the minimum"),
        ({2: {"length_m": 30.0}}, 'exactly two straights must have length_m = "close"'),
        ({4: {"length_m": 30.0}, 6: {"length_m": "close"}}, "parallel"),
        ({1: {"spiral_m": 100.0}}, "spiral_m: must lie in"),
    ],
)
def test_generator_rejects_bad_designs(change, problem):
    gen = _generator()
    quarter = {"type": "curve", "radius_m": 20.0, "angle_deg": 90.0, "turn": "left"}
    design = {"segment": [
        {"type": "straight", "length_m": 50.0}, dict(quarter),
        {"type": "straight", "length_m": "close"}, dict(quarter),
        {"type": "straight", "length_m": "close"}, dict(quarter),
        {"type": "straight", "length_m": 50.0}, dict(quarter),
    ]}
    pieces = gen.build_pieces(design)  # unchanged, a rounded square of side 90 m: fine
    assert sum(p.length for p in pieces) == pytest.approx(4 * 50 + 2 * np.pi * 20)
    for index, values in change.items():
        design["segment"][index].update(values)
    with pytest.raises(gen.DesignError, match=problem):
        gen.build_pieces(design)


def test_generator_rejects_stretches_that_share_tarmac():
    gen = _generator()
    quarter = {"type": "curve", "radius_m": 8.0, "angle_deg": 90.0, "turn": "left"}
    design = {"segment": [
        {"type": "straight", "length_m": "close"}, quarter,
        {"type": "straight", "length_m": 2.0}, quarter,
        {"type": "straight", "length_m": 60.0}, quarter,
        {"type": "straight", "length_m": "close"}, quarter,
    ]}
    pieces = gen.build_pieces(design)  # a long thin loop, its two long legs 18 m apart
    xy = gen.sample(pieces, 2.0)
    gen.check(pieces, xy, (2.0, 2.0))  # 2 + 2 m of tarmac and 3 m of grass fit
    with pytest.raises(gen.DesignError, match="apart"):
        gen.check(pieces, xy, (7.9, 7.9))
