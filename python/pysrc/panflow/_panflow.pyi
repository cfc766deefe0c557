"""Types of the native half of panflow (``panflow._panflow``); see ``panflow`` for the API."""

from typing import List, Optional, Tuple

import numpy as np
import numpy.typing as npt

class ConfigError(ValueError):
    """A config was refused; the message names the dotted field."""

class PanflowError(RuntimeError):
    """A run failed; the message says why."""

_Arrays = Tuple[float, float, npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]

def default_toml() -> str:
    """The embedded default config, every field written out."""

def config_load(path: str) -> str:
    """The config in ``path``, checked, every field written out."""

def config_check(text: str, sets: List[str]) -> str:
    """``text`` with ``key=value`` overrides applied and checked."""

def config_get(text: str, key: str) -> str:
    """One field's value as JSON."""

def config_reference() -> List[Tuple[str, str, str, str, str]]:
    """Every field: (name, unit, default as JSON, allowed values, meaning)."""

def run(config: str, out: str, threads: Optional[int] = None, progress: bool = True) -> str:
    """Run ``config`` into ``out``; the summary.json text."""

def resume(path: str, threads: Optional[int] = None, progress: bool = True) -> str:
    """Continue the run in the folder ``path`` from its checkpoint; the summary.json text."""

def sweep(config: str, frequencies: List[float], alphas: List[float], out: str) -> str:
    """Run a grid into ``out``; the path of its phase.csv."""

def read_xyz(path: str) -> List[_Arrays]:
    """Every frame: (time, radius, positions, velocities, spins)."""

def final_state(dir: str) -> _Arrays:
    """The final state of the run in ``dir``."""

def ids(n: int) -> npt.NDArray[np.int64]:
    """0 … n−1 as int64."""

class Stepper:
    """A run held by the caller at the times it asks for (``panflow.Simulation``)."""

    def __init__(self, config: str, out: str, threads: Optional[int] = None, progress: bool = False) -> None: ...
    @staticmethod
    def resume(path: str, threads: Optional[int] = None, progress: bool = False) -> "Stepper":
        """Continue the run in the folder ``path`` from its checkpoint, held."""
    def run_until(self, t: float) -> None:
        """Run on to ``t`` (or the protocol's end)."""
    def finish(self) -> str:
        """Run to the end; the summary.json text."""
    def paused(self) -> Optional[Tuple[float, int, int]]:
        """(time, events, collisions) where the run is held."""
    def summary(self) -> Optional[str]:
        """The finished run's summary.json text."""
    def states(self) -> Tuple[float, npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(time, positions, velocities, spins) at the clock."""
    def now(self) -> str:
        """Instantaneous observables as JSON."""
    def checkpoint(self) -> None:
        """Write a checkpoint into the run's folder now."""
    def close(self) -> None:
        """End the run where it stands."""
