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

from ._panflow import ConfigError, PanflowError
from .config import Config, config_reference
from .frames import read_frames
from .results import Result, State, resume, run
from .simulation import Simulation
from .sweeps import sweep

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
