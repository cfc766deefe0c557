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

def resume(dir: str, threads: Optional[int] = None, progress: bool = True) -> str:
    """Continue the run in ``dir`` from its checkpoint; the summary.json text."""

def sweep(config: str, frequencies: List[float], alphas: List[float], out: str) -> str:
    """Run a grid into ``out``; the path of its phase.csv."""

def read_xyz(path: str) -> List[_Arrays]:
    """Every frame: (time, radius, positions, velocities, spins)."""

def final_state(dir: str) -> _Arrays:
    """The final state of the run in ``dir``."""

def ids(n: int) -> npt.NDArray[np.int64]:
    """0 … n−1 as int64."""
