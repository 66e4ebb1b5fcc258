"""Argument types of the ``admpcc`` command line, one per kind of value.

Each parses one argument's text and checks it before any work starts: numbers against the rules
the settings files use (:mod:`admpcc.settings`: one rule for a flag and a TOML key), output
paths against the file system. A bad value raises :class:`argparse.ArgumentTypeError`, so that
argparse prints ``admpcc race: error: argument --laps: must be a positive integer, got 0`` and
exits with status 2.
"""

from __future__ import annotations

import argparse
import os
import urllib.parse
from pathlib import Path
from typing import Callable

from . import settings as check
from .settings import SettingsError


def _typed(parse: Callable[[str], object], kind: str, rule: Callable) -> Callable[[str], object]:
    """``parse`` the text (``kind`` says what it must be), then check it with the settings' ``rule``."""

    def convert(text: str):
        try:
            value = parse(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be {kind}, got {text!r}") from None
        try:
            return rule(value)
        except SettingsError as e:
            raise argparse.ArgumentTypeError(e.message) from None

    return convert


count = _typed(int, "a positive integer", check.integer(1))
"""An integer >= 1: laps, trees, iterations, workers, a horizon."""
natural = _typed(int, "an integer >= 0", check.integer(0))
"""An integer >= 0: a seed (NumPy's generators take no negative one), a number of variants."""
positive = _typed(float, "a number", check.positive)
"""A finite number > 0: a scale, a half width."""
non_negative = _typed(float, "a number", check.non_negative)
"""A finite number >= 0: a progress, a time limit (0: none)."""
friction = _typed(float, "a number", check.friction)
"""A peak friction in (0, 2] (:data:`admpcc.settings.friction`)."""
share = _typed(float, "a number", check.share)
"""A number in (0, 1]: a learning rate."""


def names(text: str) -> str:
    """One argument of a list of track names (space- or comma-separated) that names one at least."""
    if not any(part.strip() for part in text.split(",")):
        raise argparse.ArgumentTypeError(f"names no track: {text!r}")
    return text


def url(text: str) -> str:
    """A base URL that :func:`urllib.request.urlopen` can read."""
    if urllib.parse.urlsplit(text).scheme not in ("http", "https", "file"):
        raise argparse.ArgumentTypeError(f"must be an http://, https:// or file:// URL, got {text!r}")
    return text


def _writable_place(path: Path) -> None:
    """Raises unless ``path`` could be created: its nearest existing ancestor is a folder this
    process may write in (a file there would make every folder below it impossible)."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is under {parent}, which is a file")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write in {parent}")


def output_file(text: str) -> str:
    """A file to write: not a folder, and creatable (or replaceable) where it is."""
    path = Path(text).expanduser()
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a folder, not a file")
    if path.exists() and not os.access(path, os.W_OK):
        raise argparse.ArgumentTypeError(f"cannot write {path}")
    _writable_place(path)
    return text


def output_folder(text: str) -> str:
    """A folder to write into: an existing folder, or one that can be created."""
    path = Path(text).expanduser()
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{path} is a file, not a folder")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise argparse.ArgumentTypeError(f"cannot write in {path}")
        return text
    _writable_place(path)
    return text
