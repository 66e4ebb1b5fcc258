"""The written analysis of a reproduction: which of the paper's conclusions hold here, from the
numbers of the tables (no number in it is typed by hand)."""

from __future__ import annotations

from . import paper


def _by(rows, solver):
    return {r["controller"]: r for r in rows if r["solver"] == solver}


def _fmt(v, digits=3):
    return "-" if v is None else f"{v:.{digits}f}"


def _ended(row: dict) -> str:
    """``crashed at 263 m``, ``spun at 262 m``, ``unfinished`` or ``completed`` of a table row."""
    return f"{row['outcome']} at {row['failure_m']:.0f} m" if row["failure_m"] is not None else row["outcome"]


def single_surface(rows: list[dict], solvers) -> list[str]:
    out = []
    for solver in solvers:
        t = _by(rows, solver)
        if "mpcc" not in t:
            continue
        base = t["mpcc"]
        lines = [f"**Single surface, {solver}.** MPCC "
                 + (base["outcome"] if base["outcome"] != "completed" else f"laps in {_fmt(base['lap_s'], 2)} s (mean offset {_fmt(base['offset_m'])} m)")
                 + "."]
        for c in ("a-mpcc", "diff-mpcc", "ad-mpcc"):
            r = t.get(c)
            if r is None:
                continue
            if r["outcome"] != "completed":
                lines.append(f"{c} {_ended(r)}.")
                continue
            want = paper.ratio(paper.TABLE_I, c, "lap_s")
            faster = r["lap_ratio"] is not None and r["lap_ratio"] < 1.0
            lines.append(f"{c}: lap / MPCC {_fmt(r['lap_ratio'])} (paper {_fmt(want)}), offset / MPCC "
                         f"{_fmt(r['offset_ratio'])} (paper {_fmt(paper.ratio(paper.TABLE_I, c, 'offset_m'))})"
                         + ("" if c == "a-mpcc" else f": {'faster' if faster else 'not faster'} than MPCC") + ".")
        learned = [t[c] for c in ("diff-mpcc", "ad-mpcc") if c in t]
        if learned:
            holds = all(r["outcome"] == "completed" and r["lap_ratio"] is not None and r["lap_ratio"] < 1.0 for r in learned)
            lines.append("The paper's conclusion that the learned weights lap faster than the fixed ones "
                         + ("**holds** here." if holds else "**does not hold** here."))
        out.append(" ".join(lines))
    return out


def multi_surface(rows: list[dict], solvers) -> list[str]:
    out = []
    for solver in solvers:
        t = _by(rows, solver)
        done = [c for c in paper.CONTROLLERS if c in t and t[c]["outcome"] == "completed"]
        failed = [f"{c} {_ended(t[c])}" for c in paper.CONTROLLERS if c in t and t[c]["outcome"] != "completed"]
        same = set(done) == {"ad-mpcc"}
        out.append(f"**Multi surface, {solver}.** Completed: {', '.join(done) or 'none'}; did not complete: "
                   f"{', '.join(failed) or 'none'}. The paper's outcome (only AD-MPCC completes) "
                   + ("**is reproduced**." if same else "**is not reproduced**."))
    return out


def robustness(rows: list[dict]) -> list[str]:
    if not rows:
        return []
    parts = [f"{r['controller']} ({r['solver']}) {r['completed']}/{r['variants']}" for r in rows]
    rows = [r for r in rows if r["controller"] != "oracle"]  # a reference, not a rival
    if not rows:
        return [f"**Robustness.** Completion over the seeded layouts: {'; '.join(parts)}."]
    best = max(rows, key=lambda r: r["completion_rate"])
    ad = [r for r in rows if r["controller"] == "ad-mpcc"]
    others = [r for r in rows if r["controller"] != "ad-mpcc"]
    verdict = ""
    if ad and others:
        lead = min(r["completion_rate"] for r in ad) >= max(r["completion_rate"] for r in others)
        verdict = (" AD-MPCC completes at least as many variants as every other controller with every solver, "
                   "so the paper's multi-surface conclusion **carries over** to other layouts."
                   if lead else " AD-MPCC does **not** complete the most variants with every solver, so the "
                   "paper's multi-surface conclusion does not carry over to other layouts as it stands.")
    return [f"**Robustness.** Completion over the seeded layouts: {'; '.join(parts)}. Most completions: "
            f"{best['controller']} ({best['solver']}).{verdict}"]


def against_tuned(single: list[dict], robust: list[dict], solvers) -> list[str]:
    """What the learned controllers gain over the tuned constants (``mpcc-tuned`` for Diff-MPCC,
    ``a-mpcc-tuned`` for AD-MPCC): lap time on one surface and completion over the layouts."""
    out = []
    for solver in solvers:
        t, r = _by(single, solver), {x["controller"]: x for x in robust if x["solver"] == solver}
        parts = []
        for learned, base in (("diff-mpcc", "mpcc-tuned"), ("ad-mpcc", "a-mpcc-tuned")):
            a, b = t.get(learned), t.get(base)
            if a is None or b is None:
                continue
            if a["outcome"] == b["outcome"] == "completed" and a["lap_s"] and b["lap_s"]:
                ratio = a["lap_s"] / b["lap_s"]
                parts.append(f"{learned} laps in {_fmt(ratio)} of {base}'s time ({_fmt(a['lap_s'], 2)} s against "
                             f"{_fmt(b['lap_s'], 2)} s): {'faster' if ratio < 1.0 else 'not faster'}")
            else:
                parts.append(f"{learned} {_ended(a)}, {base} {_ended(b)} on one surface")
            if learned in r and base in r:
                parts.append(f"over the layouts {learned} completes {r[learned]['completed']}/{r[learned]['variants']}, "
                             f"{base} {r[base]['completed']}/{r[base]['variants']}")
        if parts:
            out.append(f"**Against the tuned constants, {solver}.** " + "; ".join(parts) + ".")
    return out


def against_oracle(multi: list[dict], robust: list[dict], solvers) -> list[str]:
    """How near the adaptive controllers come to the ``oracle`` (the MPCC told the true surface):
    Table II's lap as a share of the oracle's, and completion over the layouts."""
    out = []
    for solver in solvers:
        t, r = _by(multi, solver), {x["controller"]: x for x in robust if x["solver"] == solver}
        o = t.get("oracle")
        if o is None:
            continue
        done = o["outcome"] == "completed" and o["lap_s"]
        parts = [f"{c} {_fmt(t[c]['lap_s'] / o['lap_s'])} of its lap time"
                 if done and t[c]["outcome"] == "completed" and t[c]["lap_s"] else f"{c} {_ended(t[c])}"
                 for c in ("a-mpcc", "a-mpcc-tuned", "ad-mpcc") if c in t]
        line = (f"**Against the oracle, {solver}.** On Table II's surface the oracle "
                + (f"laps in {_fmt(o['lap_s'], 2)} s" if done else _ended(o))
                + (f"; {', '.join(parts)}" if parts else "") + ".")
        if "oracle" in r:
            line += " Over the layouts: " + ", ".join(f"{c} {r[c]['completed']}/{r[c]['variants']}" for c in
                                                      ("oracle", "a-mpcc", "a-mpcc-tuned", "ad-mpcc") if c in r) + "."
        out.append(line)
    return out
