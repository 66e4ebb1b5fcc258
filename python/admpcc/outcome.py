"""How a race ended, read from its summary: the one place that tables, plots and reports ask.

A race (:mod:`admpcc.race`) ends ``completed`` (its laps done), ``crashed`` (off the track),
``spun`` (turned against the track or driving the wrong way, :mod:`admpcc.spin`) or
``unfinished`` (stopped by the safety net: too slow); ``failure_m`` is the progress where a
crash happened or a spin began.
"""

from __future__ import annotations

OUTCOMES = ("completed", "crashed", "spun", "unfinished")
"""How a race can end."""


def outcome(summary: dict) -> str:
    """How the race of ``summary`` ended (:data:`OUTCOMES`); a summary stored before
    races told spins apart says only crashed or not."""
    if "outcome" in summary:
        return summary["outcome"]
    if summary["crashed"]:
        return "crashed"
    return "completed" if summary["completed_laps"] >= summary["laps_requested"] else "unfinished"


def failure_m(summary: dict) -> float | None:
    """Where the race of ``summary`` went wrong: the crash, or where the spin began (m)."""
    return summary.get("failure_m", summary.get("crash_progress_m"))


def ending(summary: dict) -> str:
    """``completed``, ``crashed at 263 m``, ``spun at 262 m`` or ``unfinished``."""
    how = outcome(summary)
    return f"{how} at {failure_m(summary):.0f} m" if how in ("crashed", "spun") else how
