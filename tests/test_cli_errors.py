"""Every ``admpcc`` sub-command refuses bad input with one error line and exit status 2, before
any work: no traceback, no silently replaced value (issue 42).

Each case runs the command line in its own process, which is what a user sees: the error line is
the one line of stderr that starts with ``admpcc`` (argparse's ``admpcc race: error: argument
--laps: ...`` after its usage, or the command's own ``admpcc race: ...``), and it is the last line,
except after a track that was not found, where the folders searched and a hint follow it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import REPO, real_track

LABELS = str(REPO / "data" / "labels" / "paper")
NO_TRACK_PATH = {"ADMPCC_TRACK_PATH": "", "ADMPCC_CACHE": "{tmp}/cache"}
"""The environment of a machine with only the project's own tracks."""

# (argv, what the error line says, extra environment); {tmp} is a folder holding the file
# ``afile``, the empty ``empty.mcap``, the text ``notes.txt`` and the folder ``folder``.
CASES = {
    "no command": ([], "the following arguments are required: command", {}),
    "race --laps 0": (["race", "--laps", "0"], "argument --laps: must be a positive integer, got 0", {}),
    "race --scale -1": (["race", "--scale", "-1"], "argument --scale: must be > 0", {}),
    "race --out under a file": (["race", "--out", "{tmp}/afile/run"], "is under {tmp}/afile, which is a file", {}),
    "race --scenario unknown": (["race", "--scenario", "nosuch", "--out", "{tmp}/r"], "unknown scenario 'nosuch'", {}),
    "tracks list extra": (["tracks", "list", "extra"], "unrecognized arguments: extra", {}),
    "tracks show unknown": (["tracks", "show", "nosuch"], "unknown track 'nosuch'", {}),
    "tracks show --scale -1": (["tracks", "show", "kart", "--scale", "-1"], "argument --scale: must be > 0", {}),
    "tracks show --out under a file": (["tracks", "show", "kart", "--out", "{tmp}/afile/kart.png"],
                                       "argument --out: {tmp}/afile/kart.png is under {tmp}/afile", {}),
    "tracks fetch unknown": (["tracks", "fetch", "Nowhere"], "'Nowhere' is not a track admpcc can fetch", {}),
    "tracks fetch --url": (["tracks", "fetch", "Oschersleben", "--url", "ftp://x"],
                           "argument --url: must be an http://, https:// or file:// URL", {}),
    "tracks check ,": (["tracks", "check", ","], "argument names: names no track: ','", {}),
    "tracks check unknown": (["tracks", "check", "kart", "nosuch"], "unknown track 'nosuch'", {}),
    "tracks check --half-width -1": (["tracks", "check", "kart", "--half-width", "-1"],
                                     "argument --half-width: must be > 0", {}),
    "tracks check --scale 0": (["tracks", "check", "kart", "--scale", "0"], "argument --scale: must be > 0", {}),
    "mhe check --prior map": (["mhe", "check", "--prior", "map"], "argument --prior: invalid choice: 'map'", {}),
    "diff check extra": (["diff", "check", "extra"], "unrecognized arguments: extra", {}),
    "diff optimize --mu 0": (["diff", "optimize", "--mu", "0"], "argument --mu: must lie in (0, 2]", {}),
    "diff optimize --theta -5": (["diff", "optimize", "--theta", "-5"], "argument --theta: must be >= 0", {}),
    "diff optimize --H 0": (["diff", "optimize", "--H", "0"], "argument --H: must be a positive integer, got 0", {}),
    "diff optimize --iters x": (["diff", "optimize", "--iters", "x"], "argument --iters: must be a positive integer, "
                                "got 'x'", {}),
    "labels collect --every 0": (["labels", "collect", "--out", "{tmp}/c", "--every", "0"],
                                 "argument --every: must be a positive integer", {}),
    "labels collect --mu 3": (["labels", "collect", "--out", "{tmp}/c", "--mu", "0.8", "3"],
                              "argument --mu: must lie in (0, 2], got 3.0", {}),
    "labels collect --out a file": (["labels", "collect", "--out", "{tmp}/afile"],
                                    "argument --out: {tmp}/afile is a file, not a folder", {}),
    "labels collect --scenario unknown": (["labels", "collect", "--out", "{tmp}/c", "--scenario", "nosuch"],
                                          "unknown scenario 'nosuch'", {}),
    "labels generate no states": (["labels", "generate", "{tmp}/none", "--out", "{tmp}/l"],
                                  "{tmp}/none/states.parquet: not found", {}),
    "labels generate --stride 0": (["labels", "generate", "{tmp}/none", "--out", "{tmp}/l", "--stride", "0"],
                                   "argument --stride: must be a positive integer", {}),
    "labels generate --executor": (["labels", "generate", "{tmp}/none", "--out", "{tmp}/l", "--executor", "mpi"],
                                   "argument --executor: invalid choice: 'mpi'", {}),
    "labels plot --out under a file": (["labels", "plot", LABELS, "--out", "{tmp}/afile/q.png"],
                                       "argument --out: {tmp}/afile/q.png is under {tmp}/afile", {}),
    "labels info no labels": (["labels", "info", "{tmp}/folder"], "no label set here", {}),
    "paiml train --trees 0": (["paiml", "train", LABELS, "--out", "{tmp}/m", "--trees", "0"],
                              "argument --trees: must be a positive integer, got 0", {}),
    "paiml train --learning-rate 0": (["paiml", "train", LABELS, "--out", "{tmp}/m", "--learning-rate", "0"],
                                      "argument --learning-rate: must lie in (0, 1]", {}),
    "paiml train --seed -1": (["paiml", "train", LABELS, "--out", "{tmp}/m", "--seed", "-1"],
                              "argument --seed: must be an integer >= 0, got -1", {}),
    "paiml train without its track": (["paiml", "train", LABELS, "--out", "{tmp}/m"],
                                      "unknown track 'Oschersleben'", NO_TRACK_PATH),
    "reproduce --laps 0": (["reproduce", "--laps", "0"], "argument --laps: must be a positive integer, got 0", {}),
    "reproduce --quick --laps 0": (["reproduce", "--quick", "--laps", "0"], "argument --laps: must be a positive "
                                   "integer, got 0", {}),
    "reproduce --variants -1": (["reproduce", "--variants", "-1"], "argument --variants: must be an integer >= 0", {}),
    "reproduce --seed -1": (["reproduce", "--seed", "-1"], "argument --seed: must be an integer >= 0, got -1", {}),
    "reproduce --race-timeout -1": (["reproduce", "--race-timeout", "-1"], "argument --race-timeout: must be >= 0",
                                    {}),
    "reproduce --workers 0": (["reproduce", "--workers", "0"], "argument --workers: must be a positive integer", {}),
    "reproduce --model not a model": (["reproduce", "--model", "{tmp}/folder", "--out", "{tmp}/rep"],
                                      "{tmp}/folder: not a PaIML model", {}),
    "sweep --tracks ,": (["sweep", "--tracks", ","], "argument --tracks: names no track: ','", {}),
    "sweep --tracks unknown": (["sweep", "--tracks", "nosuch", "--scenario", "quick", "--executor", "serial",
                                "--out", "{tmp}/s"], "unknown track 'nosuch'", {}),
    "sweep --zones-seed -5": (["sweep", "--tracks", "kart", "--zones-seed", "-5"],
                              "argument --zones-seed: must be an integer >= 0, got -5", {}),
    "sweep --laps 0": (["sweep", "--tracks", "kart", "--laps", "0"], "argument --laps: must be a positive integer",
                       {}),
    "sweep --executor": (["sweep", "--tracks", "kart", "--executor", "mpi"], "argument --executor: invalid choice",
                         {}),
    "bench unknown": (["bench", "nosuch"], "argument what: invalid choice: 'nosuch'", {}),
    "bench ADMPCC_SIMD": (["bench", "sim"], 'ADMPCC_SIMD="bogus" is none of', {"ADMPCC_SIMD": "bogus"}),
    "log info empty file": (["log", "info", "{tmp}/empty.mcap"], "{tmp}/empty.mcap: no messages", {}),
    "log info not a log": (["log", "info", "{tmp}/notes.txt"], "{tmp}/notes.txt: not an MCAP file", {}),
    "log info missing": (["log", "info", "{tmp}/none.mcap"], "No such file or directory", {}),
    "log export --csv under a file": (["log", "export", "{tmp}/notes.txt", "--csv", "{tmp}/afile/steps.csv"],
                                      "argument --csv: {tmp}/afile/steps.csv is under {tmp}/afile", {}),
    "log export --csv a folder": (["log", "export", "{tmp}/notes.txt", "--csv", "{tmp}/folder"],
                                  "argument --csv: {tmp}/folder is a folder, not a file", {}),
    "report not a race": (["report", "{tmp}/folder", "--out", "{tmp}/rep"], "{tmp}/folder: no summary.json", {}),
    "report --lap 0": (["report", "{tmp}/folder", "--lap", "0"], "argument --lap: must be a positive integer", {}),
    "report --out a file": (["report", "{tmp}/folder", "--out", "{tmp}/afile"],
                            "argument --out: {tmp}/afile is a file, not a folder", {}),
    "tune run --trials 0": (["tune", "run", "--controller", "mpcc", "--scenarios", "quick", "--trials", "0",
                             "--out", "{tmp}/t"], "argument --trials: must be a positive integer, got 0", {}),
    "tune run --controller ad-mpcc": (["tune", "run", "--controller", "ad-mpcc", "--trials", "1", "--out", "{tmp}/t"],
                                      "argument --controller: invalid choice: 'ad-mpcc'", {}),
    "tune run unknown scenario": (["tune", "run", "--controller", "mpcc", "--scenarios", "nosuch", "--trials", "1",
                                   "--out", "{tmp}/t"], "unknown scenario 'nosuch'", {}),
    "tune run bad storage": (["tune", "run", "--controller", "mpcc", "--scenarios", "quick", "--trials", "1",
                              "--out", "{tmp}/t", "--storage", "nosuchdb://x"], "--storage 'nosuchdb://x'", {}),
    "tune run --out a file": (["tune", "run", "--controller", "mpcc", "--scenarios", "quick", "--trials", "1",
                               "--out", "{tmp}/afile"], "argument --out: {tmp}/afile is a file, not a folder", {}),
    "tune info not a study": (["tune", "info", "{tmp}/folder"], "{tmp}/folder: no study here", {}),
}
NEEDS_TRACK = {
    "diff optimize --theta beyond the lap": (["diff", "optimize", "--theta", "5000"],
                                             "--theta must be in [0, 923.2) m, the lap of Oschersleben", {}),
}
"""Cases whose check needs the paper track itself (its lap length)."""


@pytest.fixture
def tmp(tmp_path) -> Path:
    (tmp_path / "afile").write_text("a file, not a folder\n")
    (tmp_path / "empty.mcap").write_bytes(b"")
    (tmp_path / "notes.txt").write_text("not a log\n")
    (tmp_path / "folder").mkdir()
    return tmp_path


def _run(tmp: Path, argv: list[str], env: dict) -> subprocess.CompletedProcess:
    fill = lambda text: text.replace("{tmp}", str(tmp))  # noqa: E731
    environ = {**os.environ, **{k: fill(v) for k, v in env.items()}}
    return subprocess.run([sys.executable, "-m", "admpcc.cli", *map(fill, argv)], cwd=tmp, env=environ,
                          capture_output=True, text=True, timeout=120)


def _check(out: subprocess.CompletedProcess, expected: str) -> None:
    assert "Traceback" not in out.stderr, out.stderr
    assert out.returncode == 2, out.stderr
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("admpcc")]
    assert len(errors) == 1, out.stderr
    assert expected in errors[0], out.stderr
    assert errors[0] == lines[-1] or "unknown track" in errors[0], out.stderr


@pytest.mark.parametrize("name", CASES)
def test_bad_input_is_one_error_line(name, tmp):
    argv, expected, env = CASES[name]
    _check(_run(tmp, argv, env), expected.replace("{tmp}", str(tmp)))


@pytest.mark.needs_track
@pytest.mark.parametrize("name", NEEDS_TRACK)
def test_bad_input_checked_against_the_paper_track(name, tmp):
    argv, expected, env = NEEDS_TRACK[name]
    folder = str(real_track("Oschersleben").parent)
    _check(_run(tmp, argv, {**env, "ADMPCC_TRACK_PATH": folder}), expected)


def test_every_subcommand_has_a_case():
    from admpcc.cli import build_parser

    def commands(parser, prefix=()):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            return {" ".join(prefix)}
        return {c for name, p in subs[0].choices.items() for c in commands(p, (*prefix, name))}

    covered = {" ".join(argv[:n]) for argv, _, _ in [*CASES.values(), *NEEDS_TRACK.values()] for n in (1, 2)}
    assert commands(build_parser()) - covered == set()


@pytest.mark.needs_track
def test_the_benchmarks_find_the_paper_track_as_diff_check_does(monkeypatch, tmp_path):
    """``bench mpcc`` (and ``bench label`` and ``bench labels``, through the same
    :func:`admpcc.tracks.resolve_real_track`) with no track path set: the ``shared/tracks`` folder
    beside the checkout, as ``diff check`` finds it."""
    from admpcc.bench import mpcc
    from admpcc.diff.check import paper_track
    from admpcc.model import eta_from_mu

    if not (REPO.parent / "shared" / "tracks" / "Oschersleben.csv").is_file():
        pytest.skip(f"no Oschersleben.csv in {REPO.parent / 'shared' / 'tracks'}")
    monkeypatch.setenv("ADMPCC_TRACK_PATH", "")
    monkeypatch.setenv("ADMPCC_CACHE", str(tmp_path))
    export, _, _ = mpcc._paper_track(eta_from_mu(1.2))
    assert abs(export["theta"][-1] - paper_track().length) < 5.0
