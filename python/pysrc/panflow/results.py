"""One run and its result: the summary, the final state as arrays, the folder."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import tempfile
from typing import Any, Dict, Optional

import numpy as np

from . import _panflow
from .config import Config, PathLike


@dataclasses.dataclass(frozen=True)
class State:
    """Every particle at one time (a run's end, a trajectory frame, a stepped run's
    clock), rows in id order. Arrays are copies."""

    time: float
    #: (N, 3) float64, m (the pan) or σ (the box).
    positions: np.ndarray
    #: (N, 3) float64.
    velocities: np.ndarray
    #: (N, 3) float64, rad/s (zero for smooth spheres).
    spins: np.ndarray
    #: (N,) float64.
    radii: np.ndarray
    #: (N,) int64, 0 … N−1.
    ids: np.ndarray


def _state(arrays: Any) -> State:
    time, radius, pos, vel, spin = arrays
    n = pos.shape[0]
    return State(time, pos, vel, spin, np.full(n, radius, dtype=np.float64), _panflow.ids(n))


@dataclasses.dataclass(frozen=True)
class Result:
    """What a run returns: its ``summary.json`` as a dict and its final state."""

    summary: Dict[str, Any]
    state: State
    #: The run's folder, or None where it ran in a temporary one (removed).
    out: Optional[str]

    @property
    def final_state_hash(self) -> str:
        """FNV-1a of the exact bits of the final state: the CLI's, for the same config."""
        return self.summary["final_state_hash"]

    def _omega(self, name: str, part: str) -> Optional[float]:
        v = self.summary.get(name)
        return v[part] if isinstance(v, dict) else None

    @property
    def omega_t(self) -> Optional[float]:
        """ω_t (Eq. 9), rad/s, the mean over blocks (the pan; None elsewhere)."""
        return self._omega("omega_t", "mean")

    @property
    def omega_t_err(self) -> Optional[float]:
        """ω_t's standard error over blocks."""
        return self._omega("omega_t", "stderr")

    @property
    def omega_r(self) -> Optional[float]:
        """ω_r (Eq. 10), rad/s (the pan; None elsewhere)."""
        return self._omega("omega_r", "mean")

    @property
    def omega_r_err(self) -> Optional[float]:
        """ω_r's standard error over blocks."""
        return self._omega("omega_r", "stderr")


def _finish(summary_json: str, out: str, keep: bool) -> Result:
    summary = json.loads(summary_json)
    state = _state(_panflow.final_state(out))
    if not keep:
        shutil.rmtree(out, ignore_errors=True)
    return Result(summary, state, out if keep else None)


def run(
    cfg: Optional[Config] = None,
    out: Optional[PathLike] = None,
    threads: Optional[int] = None,
    progress: bool = True,
) -> Result:
    """Run one state point, as ``panflow run``: the same files in ``out`` (a temporary
    folder, removed, when None) and the same ``final_state_hash``.

    ``threads`` replaces ``engine.threads`` (the results do not depend on it).
    ``progress`` draws the progress line on stderr when it is a terminal. The GIL is
    released; Ctrl-C raises KeyboardInterrupt within a second, and a run with
    ``run.checkpoint_every`` set can then go on with :func:`resume`.
    """
    cfg = cfg if cfg is not None else Config()
    keep = out is not None
    folder = os.fspath(out) if keep else tempfile.mkdtemp(prefix="panflow-py-")
    try:
        summary = _panflow.run(cfg.to_toml(), folder, threads, progress)
    except BaseException:
        if not keep:
            shutil.rmtree(folder, ignore_errors=True)
        raise
    return _finish(summary, folder, keep)


def resume(path: PathLike, threads: Optional[int] = None, progress: bool = True) -> Result:
    """Continue the killed or interrupted run in the folder ``path`` from its last
    checkpoint, as ``panflow run --resume``: it ends with the uninterrupted run's hash."""
    folder = os.fspath(path)
    return _finish(_panflow.resume(folder, threads, progress), folder, True)
