"""Direction estimate for the unsigned encoder speed: eq. 2 of the paper.

eq. 2:  y_sign(z) = sgn(H(z) z^-1 U(z))

The command is filtered through the identified model H(z) of eq. 1 with one sample of
delay and its sign is given to the unsigned measurement.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hydrodrive_ros.parameters import WheelParams
from hydrodrive_ros.plant.drive import FirstOrderLag


class SignEstimator:
    """eq. 2 for ``len(wheels)`` wheels, stepped once per sample time."""

    def __init__(self, wheels: Sequence[WheelParams]) -> None:
        self.model = FirstOrderLag([w.K for w in wheels], [w.a for w in wheels], len(wheels))
        self.sign = np.zeros(len(wheels))

    def reset(self, mask: np.ndarray | None = None) -> None:
        if mask is None:
            self.model.reset()
            self.sign[:] = 0.0
        else:
            self.model.state[mask] = 0.0
            self.sign[mask] = 0.0

    def update(self, u_previous: np.ndarray) -> np.ndarray:
        """Sign for sample k from the command u[k-1] sent one sample earlier (the z^-1)."""
        self.sign = np.sign(self.model.step(np.asarray(u_previous, dtype=float)))
        return self.sign
