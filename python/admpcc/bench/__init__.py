"""Benchmarks (``admpcc bench NAME [--json]``), shipped with the package.

Each module has ``run() -> dict`` and ``format_table(result) -> str``: :mod:`.sim` (Rust batch
rollouts against a vectorised NumPy plant, side by side), :mod:`.mpcc` (per-step solve time
over a closed-loop lap of the paper track), :mod:`.mhe` (MHE update time per step) and
:mod:`.label` (seconds per Diff-MPCC label), :mod:`.labels` (labels per second, serial
against a local Dask cluster), :mod:`.paiml` (one prediction of the three weights), :mod:`.env`
(steps per second and creation time of the Gymnasium environments), :mod:`.load` (the control
step's time and late steps with several races at once).
"""

NAMES = ("sim", "mpcc", "mhe", "label", "labels", "paiml", "env", "load")
