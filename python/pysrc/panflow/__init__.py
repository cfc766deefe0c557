"""panflow from Python: event-driven molecular dynamics of granular flow in a vibrating pan.

The same engine, configs and results as the ``panflow`` command, with numpy arrays::

    import panflow
    cfg = panflow.Config()                   # the embedded default: the paper's pan
    cfg["forcing.frequency_hz"] = 27
    r = panflow.run(cfg)
    r.summary["final_state_hash"], r.omega_r, r.state.positions.shape

Runs release the GIL; Ctrl-C (KeyboardInterrupt) stops a run within a second and leaves
its last checkpoint (``run.checkpoint_every``) to :func:`resume` from. Every array is a
copy, float64 (ids int64), rows in particle id order.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import tempfile
from typing import Any, Dict, Iterator, List, Optional, Sequence, Union

import numpy as np

from . import _panflow
from ._panflow import ConfigError, PanflowError

__all__ = [
    "Config",
    "ConfigError",
    "PanflowError",
    "Result",
    "Simulation",
    "State",
    "config_reference",
    "read_frames",
    "resume",
    "run",
    "sweep",
]

PathLike = Union[str, "os.PathLike[str]"]


def _literal(value: Any) -> str:
    """A Python value as the TOML the config's ``key=value`` overrides read."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        # TOML's words for the non-finite, so that the loader refuses them by name.
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    raise ConfigError(f"a config value must be a number, a bool, a string or a list, not {type(value).__name__}")


class Config:
    """A run's configuration, checked field by field as the command checks it.

    ``Config()`` is the embedded default (the paper's toroidal point);
    :meth:`from_file` reads a TOML file. Set any dotted field with ``cfg[key] = value``
    or :meth:`set`; an unknown field, a wrong type or a value out of range raises
    :class:`ConfigError` (a ``ValueError``) naming the field, and leaves the config as
    it was.
    """

    __slots__ = ("_toml",)

    def __init__(self) -> None:
        self._toml: str = _panflow.default_toml()

    @classmethod
    def from_file(cls, path: PathLike) -> "Config":
        """The config in a TOML file (FileNotFoundError if there is none)."""
        c = cls.__new__(cls)
        c._toml = _panflow.config_load(os.fspath(path))
        return c

    @classmethod
    def from_toml(cls, text: str) -> "Config":
        """A config from TOML text (fields left out take their defaults)."""
        c = cls.__new__(cls)
        c._toml = _panflow.config_check(text, [])
        return c

    def set(self, key: str, value: Any) -> "Config":
        """Set the dotted field ``key`` (e.g. ``"particles.n"``); returns the config."""
        self._toml = _panflow.config_check(self._toml, [f"{key}={_literal(value)}"])
        return self

    def update(self, fields: Dict[str, Any]) -> "Config":
        """Set several fields at once, checked together (fields that depend on each
        other, such as ``init.kind`` and ``init.file``); returns the config."""
        sets = [f"{k}={_literal(v)}" for k, v in fields.items()]
        self._toml = _panflow.config_check(self._toml, sets)
        return self

    def __setitem__(self, key: str, value: Any) -> None:
        self.set(key, value)

    def __getitem__(self, key: str) -> Any:
        """A field's value (KeyError for a name that is not a field)."""
        return json.loads(_panflow.config_get(self._toml, key))

    def to_toml(self) -> str:
        """Every field as TOML: what ``panflow run CONFIG`` reads back to the same run."""
        return self._toml

    def copy(self) -> "Config":
        """An independent copy."""
        c = Config.__new__(Config)
        c._toml = self._toml
        return c

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Config) and other._toml == self._toml

    def __repr__(self) -> str:
        return f"<panflow.Config scene={self['scene']!r} n={self['particles.n']}>"


def config_reference() -> List[Dict[str, Any]]:
    """Every config field: ``name``, ``unit``, ``default``, ``allowed`` and ``meaning``."""
    return [
        {"name": n, "unit": u, "default": json.loads(d) if d else None, "allowed": a, "meaning": m}
        for n, u, d, a, m in _panflow.config_reference()
    ]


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


def resume(dir: PathLike, threads: Optional[int] = None, progress: bool = True) -> Result:
    """Continue the killed or interrupted run in ``dir`` from its last checkpoint, as
    ``panflow run --resume``: it ends with the uninterrupted run's hash."""
    folder = os.fspath(dir)
    return _finish(_panflow.resume(folder, threads, progress), folder, True)


def _cell(v: str) -> Any:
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

    Returns the rows of ``phase.csv``: a pandas DataFrame when pandas is installed, a
    list of dicts otherwise. ``out`` None runs in a temporary folder, removed. Ctrl-C is
    seen when the sweep returns; a rerun into the same ``out`` skips finished runs.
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
    try:
        import pandas
    except ImportError:
        return rows
    return pandas.DataFrame(rows)


class Simulation:
    """A run stepped from Python: ``sim.run_until(t)``, ``sim.advance(dt)``, the arrays
    at the clock, the pan's instantaneous ω, checkpoints.

    It runs the config's whole protocol (pour, equilibration, averaging) and pauses at
    the times asked for; stopping the engine at a time changes no event, so stepping in
    pieces ends (:meth:`finish`) with the same ``final_state_hash`` as :func:`run`. Its
    files go to ``out`` (a temporary folder, removed at :meth:`close`, when None).
    Ctrl-C during a step stops the run for good (its checkpoints stay) and raises
    KeyboardInterrupt. Use it as a context manager, or call :meth:`close`.
    """

    def __init__(
        self,
        cfg: Optional[Config] = None,
        out: Optional[PathLike] = None,
        threads: Optional[int] = None,
        progress: bool = False,
    ) -> None:
        cfg = cfg if cfg is not None else Config()
        self._temp = out is None
        self.out: str = os.fspath(out) if out is not None else tempfile.mkdtemp(prefix="panflow-sim-")
        self._radius: float = 0.5 * cfg["particles.diameter"]
        try:
            self._s = _panflow.Stepper(cfg.to_toml(), self.out, threads, progress)
        except BaseException:
            self._cleanup()
            raise

    @classmethod
    def resume(cls, path: PathLike, threads: Optional[int] = None, progress: bool = False) -> "Simulation":
        """Go on from the checkpoint in the run folder ``path`` (written by
        :meth:`checkpoint`, ``run.checkpoint_every`` or a killed run)."""
        sim = cls.__new__(cls)
        sim._temp = False
        sim.out = os.fspath(path)
        sim._s = _panflow.Stepper.resume(sim.out, threads, progress)
        with open(os.path.join(sim.out, "config.toml")) as fh:
            sim._radius = 0.5 * Config.from_toml(fh.read())["particles.diameter"]
        return sim

    def _cleanup(self) -> None:
        if self._temp:
            shutil.rmtree(self.out, ignore_errors=True)

    def run_until(self, t: float) -> "Simulation":
        """Run on to simulated time ``t`` (s; τ in the box), or to the protocol's end if
        that comes first; a time already passed does nothing."""
        self._s.run_until(float(t))
        return self

    def advance(self, dt: float) -> "Simulation":
        """Run on by ``dt``."""
        return self.run_until(self.time + float(dt))

    def _paused(self) -> Any:
        p = self._s.paused()
        if p is None:
            raise PanflowError("the simulation has ended: its result is finish()'s")
        return p

    @property
    def finished(self) -> bool:
        """Whether the protocol has ended (then :meth:`finish` returns the result)."""
        return self._s.summary() is not None

    @property
    def time(self) -> float:
        """The simulated time the run stands at."""
        s = self._s.summary()
        return json.loads(s)["sim_time"] if s is not None else self._paused()[0]

    @property
    def events(self) -> int:
        """Events so far."""
        s = self._s.summary()
        return json.loads(s)["events"] if s is not None else self._paused()[1]

    @property
    def collisions(self) -> int:
        """Collisions so far (pair and wall)."""
        s = self._s.summary()
        return json.loads(s)["collisions"] if s is not None else self._paused()[2]

    def state(self) -> State:
        """Every particle brought to the clock (copies, id order)."""
        t, pos, vel, spin = self._s.states()
        return _state((t, self._radius, pos, vel, spin))

    def positions(self) -> np.ndarray:
        """(N, 3) float64 at the clock."""
        return self._s.states()[1]

    def velocities(self) -> np.ndarray:
        """(N, 3) float64 at the clock."""
        return self._s.states()[2]

    def spins(self) -> np.ndarray:
        """(N, 3) float64 at the clock."""
        return self._s.states()[3]

    def omega(self) -> Dict[str, float]:
        """The pan's ω_t and ω_r (Eqs. 9, 10) of the state at the clock, rad/s: one
        sample, not the run's block mean (that is :meth:`finish`'s summary)."""
        v = json.loads(self._s.now())
        if not isinstance(v, dict):
            raise PanflowError("omega() is the pan's; this scene has none")
        return {"omega_t": v["omega_t"], "omega_r": v["omega_r"]}

    def checkpoint(self, path: Optional[PathLike] = None) -> str:
        """Write a checkpoint now; with ``path``, also copy the run folder there, for
        :meth:`resume`. Returns the folder that holds it. (The run goes on from the
        checkpoint's rebuilt engine: from here its bits are the resumed run's.)"""
        self._s.checkpoint()
        if path is None:
            return self.out
        dest = os.fspath(path)
        shutil.copytree(self.out, dest, dirs_exist_ok=True)
        return dest

    def finish(self) -> Result:
        """Run to the protocol's end and return what :func:`run` returns."""
        summary = self._s.finish()
        res = _finish(summary, self.out, True)
        if self._temp:
            res = Result(res.summary, res.state, None)
            self._cleanup()
        return res

    def close(self) -> None:
        """Stop the run where it stands (no summary; its checkpoints stay in ``out``)."""
        self._s.close()
        self._cleanup()

    def __enter__(self) -> "Simulation":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "finished" if self.finished else f"t = {self.time:.6g}"
        return f"<panflow.Simulation {state}>"


def read_frames(path: PathLike) -> Iterator[State]:
    """The frames of an extended XYZ file (``trajectory.xyz``, ``final_state.xyz``), in
    order, each a :class:`State` at its time, read at full precision (the bits the writer
    wrote)."""
    for arrays in _panflow.read_xyz(os.fspath(path)):
        yield _state(arrays)
