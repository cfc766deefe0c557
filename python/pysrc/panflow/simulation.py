"""A run stepped from Python."""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from typing import Any, Dict, Optional

import numpy as np

from . import _panflow
from ._panflow import PanflowError
from .config import Config, PathLike
from .results import Result, State, _finish, _state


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
        self._summary: Optional[Dict[str, Any]] = None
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
        sim._summary = None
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

    def _ended(self) -> Optional[Dict[str, Any]]:
        """The summary once the protocol has ended, parsed once (it no longer changes)."""
        if self._summary is None:
            s = self._s.summary()
            if s is not None:
                self._summary = json.loads(s)
        return self._summary

    def _clock(self, key: str, paused: int) -> Any:
        s = self._ended()
        return s[key] if s is not None else self._paused()[paused]

    @property
    def finished(self) -> bool:
        """Whether the protocol has ended (then :meth:`finish` returns the result)."""
        return self._ended() is not None

    @property
    def time(self) -> float:
        """The simulated time the run stands at."""
        return self._clock("sim_time", 0)

    @property
    def events(self) -> int:
        """Events so far."""
        return self._clock("events", 1)

    @property
    def collisions(self) -> int:
        """Collisions so far (pair and wall)."""
        return self._clock("collisions", 2)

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
