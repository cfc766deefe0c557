"""Trajectory files read back as states."""

from __future__ import annotations

import os
from typing import Iterator

from . import _panflow
from .config import PathLike
from .results import State, _state


def read_frames(path: PathLike) -> Iterator[State]:
    """The frames of an extended XYZ file (``trajectory.xyz``, ``final_state.xyz``), in
    order, each a :class:`State` at its time, read at full precision (the bits the writer
    wrote)."""
    for arrays in _panflow.read_xyz(os.fspath(path)):
        yield _state(arrays)
