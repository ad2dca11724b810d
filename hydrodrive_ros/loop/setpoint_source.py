"""Which setpoint source the controller follows: the per-wheel setpoint topics or /cmd_vel.

Rule (one source for all wheels, never mixed):

1. The per-wheel topics (/hydrodrive/setpoint, /hydrodrive/<wheel>/setpoint) win. They are the
   direct, lower-level command (a test tool, an operator, a safety supervisor commanding 0), so
   whoever uses them overrides the navigation stack.
2. /cmd_vel (its wheel speeds on /hydrodrive/cmd_vel_setpoint) is followed only after no per-wheel
   setpoint arrived for ``hold_s`` (the controller's setpoint_timeout): the per-wheel source has
   gone quiet and its setpoints have already timed out to a ramp to zero.
3. Messages of the other source are dropped and counted. When the source changes, every wheel's
   held target expires (``SetpointGuard.expire``): a wheel the new source does not command ramps
   to 0 at timeout_decel instead of keeping the old source's speed.

Every per-wheel message counts as activity, even a rejected (NaN) one: a broken direct source
still blocks /cmd_vel and its setpoints time out, so the vehicle stops instead of being handed
over to the other source. Times are seconds on the caller's clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

from hydrodrive_ros.loop.control_loop import OK, WARN, Status


class Source(Enum):
    NONE = "none"
    WHEELS = "per-wheel setpoints"
    CMD_VEL = "cmd_vel"


@dataclass(frozen=True)
class Admission:
    """Whether a message of a source is used, and whether it changed the active source."""

    accepted: bool
    switched: bool


class SetpointSource:
    """The arbiter; ``hold_s`` (s) is how long a source stays active after its last message."""

    def __init__(self, hold_s: float) -> None:
        self.hold_s = hold_s
        self.last = {Source.WHEELS: -math.inf, Source.CMD_VEL: -math.inf}
        self.current = Source.NONE
        self.dropped = {Source.WHEELS: 0, Source.CMD_VEL: 0}
        self.switches = 0

    def active(self, now: float) -> Source:
        """The source that wins at ``now``: fresh per-wheel setpoints, else fresh /cmd_vel, else none."""
        for source in (Source.WHEELS, Source.CMD_VEL):
            if now - self.last[source] <= self.hold_s:
                return source
        return Source.NONE

    def admit(self, source: Source, now: float) -> Admission:
        """A message of ``source`` (WHEELS or CMD_VEL) arrived at ``now``."""
        self.last[source] = max(self.last[source], now)
        winner = self.active(now)
        switched = winner is not self.current and winner is not Source.NONE
        if switched:
            self.switches += int(self.current is not Source.NONE)
            self.current = winner
        accepted = winner is source
        if not accepted:
            self.dropped[source] += 1
        return Admission(accepted, switched)

    def status(self, now: float, prefix: str = "") -> Status:
        """/diagnostics status 'setpoint source': the active source, WARN while the other one is dropped."""
        winner = self.active(now)
        other = {Source.WHEELS: Source.CMD_VEL, Source.CMD_VEL: Source.WHEELS}.get(winner)
        ages = {f"age {s.value}": f"{now - t:.3g}" for s, t in self.last.items()}
        values = {"active": winner.value, "switches": str(self.switches),
                  "dropped per-wheel": str(self.dropped[Source.WHEELS]),
                  "dropped cmd_vel": str(self.dropped[Source.CMD_VEL]), **ages}
        if other is not None and now - self.last[other] <= self.hold_s:
            return Status(f"{prefix}setpoint source", WARN,
                          f"{winner.value} (overriding {other.value})", values)
        return Status(f"{prefix}setpoint source", OK, winner.value, values)
