"""Sweeps over state points (f, α), as ``panflow sweep``."""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from typing import Any, Dict, List, Optional, Sequence

from . import _panflow
from .config import Config, PathLike


def _cell(v: str) -> List[Dict[str, Any]]:
    try:
        return float(v)
    except ValueError:
        return v


def sweep(
    frequencies: Sequence[float],
    alphas: Sequence[float],
    base: Optional[Config] = None,
    out: Optional[PathLike] = None,
    replicas: Optional[int] = None,
) -> Any:
    """Run the grid ``frequencies`` × ``alphas`` (Hz, degrees) over ``base``, as
    ``panflow sweep``: each point with its own seed, all cores, resumable in ``out``.
    ``replicas`` K (default: the config's ``sweep.replicas``, 1) runs K independent runs
    per point; each point's row then gives the mean over them, the standard error from
    their spread beside the mean block error, and the fractions that agree on the state
    and the tangential direction (``runs.csv`` in ``out`` has each run's row).

    Returns the rows of ``phase.csv`` as a list of dicts, one per point in (f, α) order,
    numbers as floats and labels as strings, whatever else is installed (for pandas:
    ``pandas.DataFrame(rows)``). ``out`` None runs in a temporary folder, removed. Ctrl-C
    is seen when the sweep returns; a rerun into the same ``out`` skips finished runs.
    """
    base = Config.from_toml(base.to_toml()) if base is not None else Config()
    if replicas is not None:
        base.set("sweep.replicas", int(replicas))
    keep = out is not None
    folder = os.fspath(out) if keep else tempfile.mkdtemp(prefix="panflow-py-sweep-")
    try:
        path = _panflow.sweep(base.to_toml(), [float(f) for f in frequencies], [float(a) for a in alphas], folder)
        with open(path, newline="") as fh:
            rows = [{k: _cell(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    finally:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
    return rows
