"""Finding, downloading, reading and drawing race tracks.

A track is a CSV in the TUM FTM racetrack-database format: one ``#`` header line, then rows
``x_m, y_m, w_tr_right_m, w_tr_left_m`` along a closed centre line (the first point is not
repeated at the end).  The simulator core does the authoritative parsing and builds the spline;
this module only finds files, fetches them, and reads them for plots and quick checks.

Name resolution (:func:`resolve_track`): an argument that contains a path separator or ends in
``.csv`` is a path and is used as is.  Anything else is a name, looked up as ``NAME.csv`` in, in
this order:

1. ``package``: ``admpcc/data/tracks`` inside the installed package (tracks shipped in a wheel);
2. ``project``: the ``tracks/`` folder of a source checkout (beside ``python/``);
3. ``ADMPCC_TRACK_PATH``: the folders in that variable, separated by ``os.pathsep``;
4. ``cache``: ``$ADMPCC_CACHE/tracks``, default ``${XDG_CACHE_HOME:-~/.cache}/admpcc/tracks``,
   where :func:`fetch_track` stores downloads.

The first match wins, so a project track cannot be shadowed by a stale download.
"""

from __future__ import annotations

import difflib
import hashlib
import os
import tempfile
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np

from .provenance import CACHE_ENV, cache_folder

TRACK_PATH_ENV = "ADMPCC_TRACK_PATH"
TRACKS_URL_ENV = "ADMPCC_TRACKS_URL"
DEFAULT_TRACKS_URL = "https://raw.githubusercontent.com/TUMFTM/racetrack-database/master/tracks/"

#: SHA-256 of each track CSV as published by the TUM FTM racetrack database.  Only these names
#: can be fetched, and a download is kept only if it matches, so a changed upstream file is an
#: error rather than a silently different benchmark.
TUM_SHA256 = {
    "Austin": "60d46180320177ba49bec61bad390872039222dbab225fe12781ca662becda55",
    "BrandsHatch": "9c69b09cef717d8abffc7c9450e59d7e339ac0dd0c7ed8121d73fe2f373145bb",
    "Budapest": "3c25a55841af6de1e78a366593108835738d78e75cedfb7acd11c9b36da53d5a",
    "Catalunya": "8d6dc9d50e98bdecd818cb880a4b12bb5cec25d699a6b774e0b593c0f8a9da5e",
    "Hockenheim": "5eb6b7d8ff7b9fc905b38caed9a65d8e76e4bd7af5af9ba82aecdf4a6e0eacc5",
    "IMS": "4254dc23f263bbe6c85c67e48d9a466e4f710da03f1370dff3fdc378de705471",
    "Melbourne": "f9ea4395a25dc4189d8b8c692ce9656682de62ad7b784dfd7c024ac8d4f245e9",
    "MexicoCity": "fc16f83e3e81308a47b8726439f0ff3bb7ce7593f0fdcea053d61e47a14c89f3",
    "Montreal": "0b27cf74193ea20ebab058a300cd935d2c07bb6003a898e108febcd63a3c42be",
    "MoscowRaceway": "843c0f47e7210b5c9bfb3bf2f55cfee02cced0970f9b711a951b650c5cad3753",
    "Nuerburgring": "9fea2a9daa25311bb251be416140b6c55cb2e53bb4f69c28f512fbfce25a3f87",
    "Oschersleben": "9ce893ee1fde37cc0626d654b765e65cd7159ffca922496ab881d61cad6ab304",
    "Sakhir": "bc3c23da42f9474dbf5700341037bb45521acaa2ad1389bd0a48540fe179ee7a",
    "SaoPaulo": "7383caa2b7af9af6c321aa5442cc5b47b6cfe1a56f70b56f3216ba1a3c015a04",
    "Sepang": "89ee026fd439e9b41311fc742b44efb120c3c1148f55e5963b38b62971352eaf",
    "Shanghai": "3bef7580e6ec9f8e2daac23445c4c81ae23e13aa6b92e4204281e143eabee277",
    "Silverstone": "27c51454e81780a75c353d3e6c9f73dbbcd1e82139782e95bd722ade19736e39",
    "Spielberg": "277b2854c4323021b10b6b63ebfe6a6cc971f494c0728202e910d67d7d65dc8c",
    "YasMarina": "befab5a3be5a6ab320ce16d5ac5ec9016d633c5d6e739b9483f4d6364f0fe017",
    "Zandvoort": "f3f2a82c9f41bcee8d7161a6ad6c0b8e6d4b902dd772459918c9fe7f7451bc59",
}

#: The largest upstream file is about 0.3 MB; anything far bigger is not a track.
_MAX_DOWNLOAD_BYTES = 8 * 1024 * 1024
_PACKAGE_DIR = Path(__file__).resolve().parent


class TrackNotFoundError(LookupError):
    """A track name or path that does not lead to a file."""


class TrackFetchError(RuntimeError):
    """A download that was refused, failed, or did not match its pinned checksum."""


class TrackFormatError(ValueError):
    """A track CSV that cannot be read as a closed centre line with widths."""


class TrackEntry(NamedTuple):
    name: str
    path: Path
    source: str  # which search-path entry it came from: package, project, ADMPCC_TRACK_PATH, cache


def user_track_cache() -> Path:
    """The folder downloads go to (it need not exist yet)."""
    return cache_folder("tracks")


def search_path() -> list[tuple[Path, str]]:
    """The folders a track name is looked up in, in order, with their source labels."""
    folders = [(_PACKAGE_DIR / "data" / "tracks", "package")]
    checkout = _PACKAGE_DIR.parent.parent
    # Only a source checkout has pyproject.toml two levels up; an installed package must not pick
    # up some unrelated tracks/ folder next to site-packages.
    if (checkout / "pyproject.toml").is_file():
        folders.append((checkout / "tracks", "project"))
    for entry in os.environ.get(TRACK_PATH_ENV, "").split(os.pathsep):
        if entry:
            folders.append((Path(entry).expanduser(), TRACK_PATH_ENV))
    folders.append((user_track_cache(), "cache"))
    return folders


def is_track_path(name_or_path: str | os.PathLike) -> bool:
    """Whether :func:`resolve_track` treats the argument as a path rather than a name."""
    if isinstance(name_or_path, os.PathLike):
        return True
    text = str(name_or_path)
    return "/" in text or os.sep in text or text.endswith(".csv")


def resolve_track(name_or_path: str | os.PathLike) -> Path:
    """The CSV file of a track name or path; raises :class:`TrackNotFoundError`."""
    if is_track_path(name_or_path):
        path = Path(name_or_path).expanduser()
        if not path.is_file():
            raise TrackNotFoundError(f"track file not found: {path}")
        return path
    name = str(name_or_path)
    folders = search_path()
    for folder, _ in folders:
        candidate = folder / f"{name}.csv"
        if candidate.is_file():
            return candidate
    raise TrackNotFoundError(_not_found_message(name, folders))


def resolve_real_track(name: str) -> Path:
    """:func:`resolve_track`, else ``NAME.csv`` in ``shared/tracks`` beside a source checkout, where
    a development machine keeps the TUM FTM circuits (the tests find them there too); raises the
    search path's :class:`TrackNotFoundError`. For the paper's circuit, which the benchmarks and
    the Diff-MPCC checks need whatever the search path."""
    try:
        return resolve_track(name)
    except TrackNotFoundError:
        checkout = _PACKAGE_DIR.parent.parent
        shared = checkout.parent / "shared" / "tracks" / f"{name}.csv"
        if (checkout / "pyproject.toml").is_file() and shared.is_file():
            return shared
        raise


def _not_found_message(name: str, folders: list[tuple[Path, str]]) -> str:
    lines = [f"unknown track {name!r}; looked for {name}.csv in (first match wins):"]
    for folder, source in folders:
        lines.append(f"  {source:<18} {folder}{'' if folder.is_dir() else '  (missing)'}")
    if not os.environ.get(TRACK_PATH_ENV):
        lines.append(f"  ({TRACK_PATH_ENV} is unset; it may name more folders)")
    # The name itself (a database track not fetched yet) is no suggestion: the fetch line says it.
    known = sorted(({entry.name for entry in list_tracks()} | set(TUM_SHA256)) - {name})
    close = difflib.get_close_matches(name, known, n=3, cutoff=0.6)
    close += [k for k in known if k.lower() == name.lower() and k not in close]
    if close:
        lines.append(f"did you mean: {', '.join(close)}?")
    if name in TUM_SHA256:
        lines.append(f"download it with: admpcc tracks fetch {name}")
    else:
        lines.append(
            "tracks of the TUM FTM racetrack database are downloaded with "
            f"'admpcc tracks fetch NAME' (NAME one of: {', '.join(sorted(TUM_SHA256))})"
        )
    return "\n".join(lines)


def list_tracks() -> list[TrackEntry]:
    """Every track name that resolves, with the file it resolves to (shadowed copies left out)."""
    seen: dict[str, TrackEntry] = {}
    for folder, source in search_path():
        if folder.is_dir():
            for path in sorted(folder.glob("*.csv")):
                seen.setdefault(path.stem, TrackEntry(path.stem, path, source))
    return sorted(seen.values(), key=lambda entry: entry.name.lower())


def surface_layout_path(name_or_path: str | os.PathLike) -> Path | None:
    """The track's default surface layout ``NAME.surface.toml`` beside its CSV, if it has one."""
    candidate = resolve_track(name_or_path).with_suffix(".surface.toml")
    return candidate if candidate.is_file() else None


def fetch_track(
    name: str,
    base_url: str | None = None,
    cache_dir: str | os.PathLike | None = None,
    *,
    timeout: float = 30.0,
) -> Path:
    """Download ``NAME.csv`` of the TUM FTM racetrack database into the cache and return its path.

    ``base_url`` (default ``$ADMPCC_TRACKS_URL``, else :data:`DEFAULT_TRACKS_URL`) is the folder
    holding the CSVs; ``cache_dir`` (default :func:`user_track_cache`) is where the file goes.  A
    cached copy with the pinned checksum is returned without a download.  The file appears in the
    cache only complete and verified (written to a temporary name, then renamed).
    """
    expected = TUM_SHA256.get(name)
    if expected is None:
        raise TrackFetchError(
            f"{name!r} is not a track admpcc can fetch; "
            f"known names: {', '.join(sorted(TUM_SHA256))}"
        )
    folder = Path(cache_dir).expanduser() if cache_dir is not None else user_track_cache()
    target = folder / f"{name}.csv"
    if target.is_file() and hashlib.sha256(target.read_bytes()).hexdigest() == expected:
        return target

    base = base_url or os.environ.get(TRACKS_URL_ENV) or DEFAULT_TRACKS_URL
    url = base.rstrip("/") + "/" + urllib.parse.quote(f"{name}.csv")
    try:
        with urllib.request.urlopen(url, timeout=timeout) as response:
            data = response.read(_MAX_DOWNLOAD_BYTES + 1)
    except urllib.error.HTTPError as exc:
        raise TrackFetchError(f"downloading {url} failed: HTTP {exc.code} {exc.reason}") from exc
    except (urllib.error.URLError, OSError) as exc:
        reason = getattr(exc, "reason", exc)
        raise TrackFetchError(f"downloading {url} failed: {reason}") from exc
    if len(data) > _MAX_DOWNLOAD_BYTES:
        raise TrackFetchError(f"{url} is larger than {_MAX_DOWNLOAD_BYTES} bytes; not a track CSV")
    actual = hashlib.sha256(data).hexdigest()
    if actual != expected:
        raise TrackFetchError(
            f"checksum mismatch for {url}: expected sha256 {expected}, got {actual}; "
            "the file was not saved (upstream changed, or the download was corrupted)"
        )
    _write_atomically(target, data)
    return target


def _write_atomically(target: Path, data: bytes) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".part")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_track_csv(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(xy (N, 2), w_right (N,), w_left (N,))`` of a track CSV.

    Raises :class:`TrackFormatError` naming the file, the line and the problem.
    """
    path = Path(path)
    rows, line_numbers = [], []
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, start=1):
            text = line.strip()
            if not text or text.startswith("#"):
                continue
            fields = text.split(",")
            if len(fields) != 4:
                raise TrackFormatError(
                    f"{path}:{number}: expected 4 values x_m,y_m,w_tr_right_m,w_tr_left_m, "
                    f"got {len(fields)}"
                )
            try:
                rows.append([float(field) for field in fields])
            except ValueError:
                raise TrackFormatError(f"{path}:{number}: not a number in {text!r}") from None
            line_numbers.append(number)
    if len(rows) < 4:
        raise TrackFormatError(f"{path}: needs at least 4 points, got {len(rows)}")
    data = np.array(rows)
    bad = ~np.isfinite(data).all(axis=1)
    if bad.any():
        raise TrackFormatError(f"{path}:{line_numbers[int(np.argmax(bad))]}: value is not finite")
    bad = (data[:, 2:] <= 0).any(axis=1)
    if bad.any():
        raise TrackFormatError(f"{path}:{line_numbers[int(np.argmax(bad))]}: widths must be > 0")
    xy = data[:, :2]
    steps = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)
    if steps[-1] == 0:
        raise TrackFormatError(
            f"{path}:{line_numbers[-1]}: the last point repeats the first; the loop closes "
            "implicitly, drop the last row"
        )
    if (steps == 0).any():
        raise TrackFormatError(f"{path}:{line_numbers[int(np.argmax(steps == 0))]}: repeated point")
    return xy, data[:, 2].copy(), data[:, 3].copy()


def plot_track(
    path: str | os.PathLike,
    out_png: str | os.PathLike,
    scale: float = 1.0,
    *,
    half_width: float | None = None,
    zones: Iterable[tuple[float, float, float]] = (),
    default_mu: float | None = None,
    title: str | None = None,
) -> Path:
    """Draw a track (centre line, both edges, start and direction) to a PNG and return its path.

    ``scale`` multiplies positions and widths; ``half_width`` replaces both widths (as scenarios
    do).  ``zones`` are ``(start_m, end_m, mu)`` along the scaled centre line; their tarmac is
    coloured by ``mu``, the rest by ``default_mu`` (grey if None).  The arc length is the
    polygon's, which the simulator's spline matches to well under a metre: plenty for a picture.
    """
    # Figure without pyplot: no global backend switch, no GUI, safe in threads and under tests;
    # imported here, since every command resolves tracks and only this one draws.
    from matplotlib.cm import ScalarMappable
    from matplotlib.collections import PolyCollection
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    if not scale > 0 or (half_width is not None and not half_width > 0):
        raise ValueError(f"scale and half width must be > 0, got {scale} and {half_width}")
    xy, w_right, w_left = read_track_csv(path)
    xy = xy * scale
    if half_width is not None:
        w_right = w_left = np.full(len(xy), float(half_width))
    else:
        w_right, w_left = w_right * scale, w_left * scale
    tangent = np.roll(xy, -1, axis=0) - np.roll(xy, 1, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])  # points to the left
    left, right = xy + normal * w_left[:, None], xy - normal * w_right[:, None]
    steps = np.linalg.norm(np.roll(xy, -1, axis=0) - xy, axis=1)
    s_mid = np.cumsum(steps) - steps / 2  # arc length at the middle of each quad

    zones = list(zones)
    mu = np.full(len(xy), np.nan if default_mu is None else float(default_mu))
    for start, end, zone_mu in zones:
        mu[(s_mid >= start) & (s_mid < end)] = zone_mu
    quads = np.stack([left, np.roll(left, -1, 0), np.roll(right, -1, 0), right], axis=1)

    fig = Figure(figsize=(8, 8), dpi=110, layout="constrained")
    ax = fig.add_subplot()
    known = ~np.isnan(mu)
    # Filled edges hide the hairline seams antialiasing leaves between neighbouring quads.
    style = {"edgecolors": "face", "linewidths": 0.4}
    ax.add_collection(PolyCollection(quads[~known], facecolors="0.85", **style))
    if known.any():
        norm = Normalize(vmin=min(0.5, mu[known].min()), vmax=max(1.3, mu[known].max()))
        ax.add_collection(
            PolyCollection(quads[known], array=mu[known], cmap="viridis", norm=norm, **style)
        )
        fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=ax, shrink=0.6, label="mu_max")
    for edge in (left, right):
        loop = np.vstack([edge, edge[:1]])
        ax.plot(loop[:, 0], loop[:, 1], color="black", lw=0.9)
    centre = np.vstack([xy, xy[:1]])
    ax.plot(centre[:, 0], centre[:, 1], color="tab:blue", lw=0.6, ls="--")
    ax.plot([left[0, 0], right[0, 0]], [left[0, 1], right[0, 1]], color="tab:red", lw=2.5)
    ax.annotate(
        "", xy=xy[min(8, len(xy) - 1)], xytext=xy[0],
        arrowprops={"arrowstyle": "->", "color": "tab:red", "lw": 1.5},
    )
    length = float(steps.sum())
    label = title or Path(path).stem
    ax.set_title(f"{label} (x{scale:g}): {length:.0f} m, {len(zones)} surface zone(s)")
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(alpha=0.3)
    out = Path(out_png)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out)
    return out
