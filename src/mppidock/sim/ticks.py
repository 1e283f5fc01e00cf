"""What one tick of the docking loop (:mod:`mppidock.sim.loop`) records and returns: the
growing log table, the :class:`Tick` its observers receive, the :class:`TickResult` of
:meth:`~mppidock.sim.loop.DockingLoop.step`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from mppidock.sim.metrics import DockErrors

if TYPE_CHECKING:
    from mppidock.control.mppi import MPPIStep
    from mppidock.perception import DockEstimate
    from mppidock.sensors.lidar import Scan
    from mppidock.sim.simulator import Observation


class LogTable:
    """The 10 Hz log as float64 rows in fixed-size blocks: 8 bytes per value (a list of
    Python floats costs ~4 x that), no copy while it grows, memory linear in the rows.

    ``append(row)`` stores a row exactly as ``np.array(rows, dtype=float)`` would;
    :meth:`table` returns the ``(n, width)`` array of every row so far (read-only).
    """

    BLOCK_ROWS = 1024  # 1024 rows = 102.4 s at 10 Hz

    def __init__(self, width: int) -> None:
        self.width = int(width)
        self._blocks: list[np.ndarray] = []
        self._n = 0  # rows in the last block
        self._rows = 0

    def __len__(self) -> int:
        return self._rows

    def append(self, row) -> None:
        if not self._blocks or self._n == len(self._blocks[-1]):
            self._blocks.append(np.empty((self.BLOCK_ROWS, self.width)))
            self._n = 0
        self._blocks[-1][self._n] = row  # a row's values converted as np.asarray(row, float)
        self._n += 1
        self._rows += 1

    def table(self) -> np.ndarray:
        """Every row so far, ``(n, width)``, read-only: the blocks are joined into one that
        replaces them (no second copy of a long log; later rows go into new blocks)."""
        if not self._blocks:
            return np.zeros((0, self.width))
        if len(self._blocks) > 1 or self._n < len(self._blocks[-1]):
            parts = self._blocks[:-1] + [self._blocks[-1][: self._n]]
            joined = np.concatenate(parts)
            joined.flags.writeable = False
            self._blocks, self._n = [joined], len(joined)
        self._blocks[-1].flags.writeable = False  # full: later rows open a new block
        return self._blocks[-1]


@dataclass(frozen=True)
class Tick:
    """What the loop saw and decided at one control instant (one row of the log).

    Attributes
    ----------
    index : int
        Tick number: plant steps taken before it.
    t : float
        Time of the logged state [s].
    state : ndarray, shape (6,)
        True state ``[x, y, psi, u, v, r]``.
    thrust : ndarray, shape (4,)
        Commanded thrust [N] (the plant saturates it).
    estimate : DockEstimate
        The perceived dock at this tick.
    mppi : MPPIStep or None
        The controller's ``last`` when it decided (without a dock estimate it holds zero
        thrust and keeps the previous solve); ``None`` for a caller's thrust.
    errors : DockErrors
        The state's errors against the true dock (what the monitor judges).
    scan : Scan or None
        The latest LiDAR scan perceived (this tick's or an earlier one).
    """

    index: int
    t: float
    state: np.ndarray
    thrust: np.ndarray
    estimate: DockEstimate
    mppi: MPPIStep | None
    errors: DockErrors
    scan: Scan | None


@dataclass(frozen=True)
class TickResult:
    """What :meth:`~mppidock.sim.loop.DockingLoop.step` returns.

    Attributes
    ----------
    tick : Tick or None
        The logged tick; ``None`` when the tick failed before its row was logged.
    observation : Observation or None
        The simulator's observation after acting (the next tick's input); ``None`` when
        the episode ended at this tick without acting (docked, timeout, error).
    done : bool
        The episode is over.
    outcome : str or None
        ``docked``, ``collided``, ``timeout``, ``aborted`` (fault handling stopped the
        approach: docs/faults.md) or ``error`` once done (``interrupted`` after
        :meth:`~mppidock.sim.loop.DockingLoop.interrupt`), else ``None``.
    """

    tick: Tick | None
    observation: Observation | None
    done: bool
    outcome: str | None


Observer = Callable[[Tick], None]
