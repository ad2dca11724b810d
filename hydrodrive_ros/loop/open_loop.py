"""Open-loop experiment playback: the controller's ``open_loop`` mode (identification runs).

An experiment file is CSV with a header row naming at least the columns ``t`` (s, increasing
by exactly the controller sample time), ``u`` (pump command in [-1, 1]) and ``engine_rpm``
(the engine speed the run was designed for, rpm; the controller does not command the engine,
it reports the requested and the measured speed). Extra columns are ignored. ``./run
experiment --out FILE`` writes such a file.

Playback commands row k's ``u`` on the selected wheels (the others neutral) k sample times
after the start. Guards: while the inputs of a selected wheel are not healthy (stale encoder,
no valid engine speed) all selected wheels are neutral and the playback clock stops (the run
resumes where it was when the data returns); a measured speed beyond ``max_speed`` on any wheel
sets every wheel neutral and aborts the experiment for good.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from enum import Enum
from pathlib import Path

import numpy as np

from hydrodrive_ros.parameters import ParameterError

COLUMNS = ("t", "u", "engine_rpm")
PERIOD_TOLERANCE = 0.01  # relative deviation of a time step from the sample time still accepted


@dataclass(frozen=True)
class Experiment:
    """A parsed experiment: times t (s), commands u, engine speeds engine_rpm, one row per sample."""

    t: np.ndarray
    u: np.ndarray
    engine_rpm: np.ndarray
    source: str = "<experiment>"

    def __len__(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Playing time, s (rows times sample time)."""
        return float(self.t[-1] - self.t[0])


def _number(text: str, where: str, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"{where}: {column}: {text.strip()!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(f"{where}: {column}: {text.strip()!r} is not a finite number")
    return value


def parse_experiment(text: str, sample_time: float, source: str = "<experiment>") -> Experiment:
    """Parse experiment CSV ``text``; errors name ``source``, line and column (1-based)."""
    rows = [(n, row) for n, row in enumerate(csv.reader(text.splitlines()), start=1) if any(f.strip() for f in row)]
    if not rows:
        raise ParameterError(f"{source}:1: empty file, expected a header with columns {','.join(COLUMNS)}")
    header_line, header = rows[0]
    names = [h.strip() for h in header]
    missing = [c for c in COLUMNS if c not in names]
    if missing:
        raise ParameterError(f"{source}:{header_line}: missing column {missing[0]!r} (header: {','.join(names)})")
    index = {c: names.index(c) for c in COLUMNS}
    if len(rows) < 2:
        raise ParameterError(f"{source}:{header_line}: no data rows after the header")
    values = {c: [] for c in COLUMNS}
    for line, row in rows[1:]:
        if len(row) != len(names):
            raise ParameterError(f"{source}:{line}: expected {len(names)} fields like the header, got {len(row)}")
        for c in COLUMNS:
            where = f"{source}:{line}:{index[c] + 1}"
            value = _number(row[index[c]], where, c)
            _check_value(c, value, values[c], where, sample_time)
            values[c].append(value)
    return Experiment(np.array(values["t"]), np.array(values["u"]), np.array(values["engine_rpm"]), source)


def _check_value(column: str, value: float, previous: list[float], where: str, sample_time: float) -> None:
    if column == "u" and not -1.0 <= value <= 1.0:
        raise ParameterError(f"{where}: u: {value:g} is outside [-1, 1]")
    if column == "engine_rpm" and not value > 0.0:
        raise ParameterError(f"{where}: engine_rpm: {value:g} must be positive")
    if column == "t" and previous:
        step = value - previous[-1]
        if step <= 0.0:
            raise ParameterError(f"{where}: t: {value:g} does not increase (previous row {previous[-1]:g})")
        if abs(step - sample_time) > PERIOD_TOLERANCE * sample_time:
            raise ParameterError(f"{where}: t: step of {step:g} s, expected the sample time {sample_time:g} s")


def load_experiment(path: str | Path, sample_time: float) -> Experiment:
    """Read and validate an experiment file (see module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ParameterError(f"{path}: experiment file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: cannot read experiment file: {exc}") from None
    return parse_experiment(text, sample_time, str(path))


class PlayState(Enum):
    WAITING = "waiting"  # not started: inputs of a selected wheel not healthy yet
    RUNNING = "running"
    PAUSED = "paused"  # started, inputs of a selected wheel not healthy
    FINISHED = "finished"
    ABORTED = "aborted"  # a wheel went beyond max_speed


@dataclass
class PlayStep:
    """One tick of playback: command per wheel, state, row played (-1 = none) and why (if not running)."""

    u: np.ndarray
    state: PlayState
    row: int
    reason: str = ""


class OpenLoopPlayer:
    """Plays ``experiment`` on the wheels where ``selected`` is true; others stay neutral."""

    def __init__(self, experiment: Experiment, selected: np.ndarray, sample_time: float) -> None:
        self.experiment = experiment
        self.selected = np.asarray(selected, dtype=bool)
        self.sample_time = sample_time
        self.state = PlayState.WAITING
        self.elapsed = 0.0  # s of experiment played
        self.last_now: float | None = None
        self.reason = ""

    def _neutral(self, row: int = -1) -> PlayStep:
        return PlayStep(np.zeros(len(self.selected)), self.state, row, self.reason)

    def step(self, now: float, speed: np.ndarray, healthy: np.ndarray, max_speed: float) -> PlayStep:
        """Command at tick ``now`` (s) from measured unsigned speeds (m/s, nan = stale) and health."""
        dt = 0.0 if self.last_now is None else min(max(now - self.last_now, 0.0), 1.5 * self.sample_time)
        self.last_now = now
        if self.state in (PlayState.FINISHED, PlayState.ABORTED):
            return self._neutral()
        fast = np.nan_to_num(np.asarray(speed, dtype=float), nan=0.0) > max_speed
        if fast.any():
            self.state = PlayState.ABORTED
            self.reason = f"wheel index {int(np.argmax(fast))} faster than max_speed {max_speed:g} m/s"
            return self._neutral()
        if not np.all(np.asarray(healthy)[self.selected]):
            if self.state is PlayState.RUNNING:
                self.state = PlayState.PAUSED
            self.reason = "inputs of a selected wheel not healthy"
            return self._neutral()
        if self.state is PlayState.RUNNING:
            self.elapsed += dt
        self.state, self.reason = PlayState.RUNNING, ""
        row = int(round(self.elapsed / self.sample_time))
        if row >= len(self.experiment):
            self.state = PlayState.FINISHED
            return self._neutral()
        u = np.where(self.selected, self.experiment.u[row], 0.0)
        return PlayStep(u, self.state, row)

    @property
    def progress(self) -> float:
        """Fraction of the rows played, 0..1."""
        if self.state is PlayState.FINISHED:
            return 1.0
        return min(self.elapsed / self.sample_time / len(self.experiment), 1.0)
