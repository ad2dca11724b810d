"""Gap state of the sensor backlash from the measurement, with eq. 4's model travel as fallback.

Method (per wheel, once per sample):

* An **episode** starts when the model's direction of travel (the sign of the eq. 1 model
  speed, ``speed_model``; the direction eq. 2 gives the measurement) reverses: the gap opens
  and the model travel ``travel`` (m, eq. 4's integral taken through the lag) restarts from 0.
  An episode that starts from a confirmed closed gap is *clean*: the whole backlash lies
  ahead. A reversal before closure (re-reversal), the start, or a gap found open while it was
  believed closed make an unclean episode: the place in the gap is not known.
* **Evidence window**: the last ``evidence_window`` s of measured sensor travel (y dt, m) and
  of model travel. In a clean episode pulses count only once the model has travelled
  ``min_travel_fraction`` of the backlash estimate (earlier ones are the tail of the old
  motion: the true wheel lags the model).
* **Closed by pulses**: the window holds at least ``confirm_travel`` m of sensor travel, the
  latest sample has pulses, and the window's sensor travel is not more than twice its model
  travel (pulses with no motion behind them are noise). Single stray pulses never reach the
  threshold.
* **Open by missing pulses**: while closed, a window with ``open_travel`` m of model travel
  and not one pulse means the gap is open after all (unclean episode).
* **Model fallback (eq. 4)**: when the window cannot tell (the model moves less than
  ``open_travel`` in it: creeping or standing, or the measurement is not valid) and the
  model has travelled the expected gap (the backlash estimate; after a re-reversal the travel
  back), the gap counts as closed, as eq. 4 would say. A wheel that stops inside the gap
  keeps its episode (no travel, no decision) until it moves again.
* **Backlash measurement**: at a closure by pulses in a clean episode, the model travel minus
  the sensor travel already counted in the window (the part after contact) is one
  measurement of the backlash (``backlash_estimate`` uses it).
* **Fault**: open after more than ``fault_factor`` backlash estimates of model travel: the
  pulses did not return. The fault is latched until pulses close the gap or ``reset``; that
  episode gives no backlash measurement.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrodrive_ros.parameters import GapAwareParams

# The window's sensor travel may exceed its model travel by this factor before the pulses
# count as noise (the model gain is known to within the gain-correction bounds).
PLAUSIBLE_SENSOR_RATIO = 2.0


@dataclass
class GapEvents:
    """What one sample decided, per wheel (bool arrays, ``measured`` in m, NaN where none)."""

    opened: np.ndarray  # a new episode started this sample (a reversal, or the gap found open)
    reversed: np.ndarray  # the model's direction of travel reversed this sample
    closed: np.ndarray  # the gap closed this sample (by pulses or the model fallback)
    measured: np.ndarray  # backlash measured at a clean closure by pulses, m


class GapState:
    """Gap state of ``n`` wheels; the backlash estimate (m) is passed to every ``update``."""

    def __init__(self, n: int, params: GapAwareParams, dt: float) -> None:
        self.n, self.params, self.dt = n, params, dt
        self.window = max(1, int(round(params.evidence_window / dt)))
        self.sensor_window = np.zeros((self.window, n))  # m of sensor travel per sample, newest first
        self.model_window = np.zeros((self.window, n))
        self.reset()

    def set_params(self, params: GapAwareParams) -> None:
        """New tuning from the next sample; a new evidence_window keeps the newest samples."""
        self.params = params
        window = max(1, int(round(params.evidence_window / self.dt)))
        if window != self.window:
            keep = min(window, self.window)
            for name in ("sensor_window", "model_window"):
                resized = np.zeros((window, self.n))
                resized[:keep] = getattr(self, name)[:keep]
                setattr(self, name, resized)
            self.window = window

    def reset(self, mask: np.ndarray | None = None) -> None:
        """Unknown: gap open, unclean episode, nothing travelled, no fault."""
        index = slice(None) if mask is None else mask
        if mask is None:
            self.open = np.ones(self.n, dtype=bool)
            self.clean = np.zeros(self.n, dtype=bool)
            self.confirmed = np.zeros(self.n, dtype=bool)  # closed by pulses (not by the fallback)
            self.faulted_episode = np.zeros(self.n, dtype=bool)
            self.fault = np.zeros(self.n, dtype=bool)
            self.travel = np.zeros(self.n)  # m of model travel since the episode began
            self.expected = np.full(self.n, np.nan)  # m still to travel at the episode's start (nan: estimate)
            self.direction = np.zeros(self.n)
            self.closed_samples = np.zeros(self.n, dtype=int)
        else:
            self.open[index], self.clean[index], self.confirmed[index] = True, False, False
            self.faulted_episode[index], self.fault[index] = False, False
            self.travel[index], self.expected[index], self.direction[index] = 0.0, np.nan, 0.0
            self.closed_samples[index] = 0
        self.sensor_window[:, index] = 0.0
        self.model_window[:, index] = 0.0

    @property
    def usable(self) -> np.ndarray:
        """Closed for at least one whole sample: the measured speed is the wheel's speed."""
        return ~self.open & (self.closed_samples >= 1)

    def _start_episode(self, mask: np.ndarray, clean: np.ndarray, expected: np.ndarray) -> None:
        self.open[mask] = True
        self.clean[mask] = clean[mask]
        self.confirmed[mask] = False
        self.faulted_episode[mask] = False
        self.expected[mask] = expected[mask]
        self.travel[mask] = 0.0
        self.sensor_window[:, mask] = 0.0
        self.model_window[:, mask] = 0.0

    def _way_back(self, backlash: np.ndarray) -> np.ndarray:
        """Travel to the other contact after a reversal (nan: the whole estimate). Reversing while
        open, from a known place in the gap (expected E, travelled x): backlash - max(E - x, 0),
        e.g. x after a clean start; from closed or an unknown place: the whole gap."""
        known = self.open & (self.clean | ~np.isnan(self.expected))
        expected = np.where(np.isnan(self.expected), backlash, self.expected)
        back = np.clip(backlash - np.maximum(expected - self.travel, 0.0), 0.0, backlash)
        return np.where(known, back, np.nan)

    def update(self, direction: np.ndarray, model_travel: np.ndarray, sensor_travel: np.ndarray,
               valid: np.ndarray, backlash: np.ndarray) -> GapEvents:
        """One sample: model ``direction`` (-1, 0, +1) and ``model_travel`` (m, unsigned) over the
        sample, the encoder's unsigned ``sensor_travel`` (m) over it, whether that measurement is
        ``valid``, and the current backlash estimate (m)."""
        p = self.params
        direction = np.sign(np.asarray(direction, dtype=float))
        sensor = np.where(valid, np.maximum(np.nan_to_num(np.asarray(sensor_travel, dtype=float)), 0.0), 0.0)
        reversal = (direction != 0.0) & (self.direction != 0.0) & (direction != self.direction)
        self.direction = np.where(direction != 0.0, direction, self.direction)
        self._start_episode(reversal, ~self.open, self._way_back(backlash))
        self.travel = self.travel + model_travel
        expected = np.where(np.isnan(self.expected), backlash, self.expected)
        counting = ~self.clean | (self.travel >= p.min_travel_fraction * backlash)
        self.sensor_window = np.roll(self.sensor_window, 1, axis=0)
        self.model_window = np.roll(self.model_window, 1, axis=0)
        self.sensor_window[0] = np.where(self.open & ~counting, 0.0, sensor)
        self.model_window[0] = model_travel
        seen, moved = self.sensor_window.sum(axis=0), self.model_window.sum(axis=0)
        informative = valid & (moved >= p.open_travel)
        pulses_back = (valid & (seen >= p.confirm_travel) & (self.sensor_window[0] > 0.0)
                       & (seen <= PLAUSIBLE_SENSOR_RATIO * moved))
        by_pulses = self.open & pulses_back
        by_model = self.open & ~pulses_back & ~informative & (self.travel >= expected)
        measured = np.where(by_pulses & self.clean & ~self.faulted_episode, self.travel - seen, np.nan)
        # Closed but a window of motion without one pulse: the gap is open after all.
        lost = ~self.open & informative & (seen <= 0.0)
        was_confirmed = self.confirmed.copy()
        closed = by_pulses | by_model
        self.open = self.open & ~closed
        self.confirmed = np.where(by_pulses, True, np.where(by_model, False, self.confirmed))
        self.fault &= ~by_pulses
        self.closed_samples = np.where(closed, 0, self.closed_samples + 1)
        # lost after a closure by pulses: a new (unclean) episode; after the fallback: the same one goes on
        new = lost & was_confirmed
        self._start_episode(new, np.zeros(self.n, dtype=bool), np.full(self.n, np.nan))
        self.open |= lost
        self.closed_samples = np.where(lost, 0, self.closed_samples)
        overdue = self.open & (self.travel > p.fault_factor * backlash)
        self.faulted_episode |= overdue
        self.fault |= overdue
        return GapEvents(opened=reversal | new, reversed=reversal, closed=closed, measured=measured)
