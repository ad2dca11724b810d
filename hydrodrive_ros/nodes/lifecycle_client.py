"""Driving a managed node through its lifecycle services, as ``ros2 lifecycle get/set`` does.

``LifecycleClient(node, "controller")`` calls ``/controller/change_state`` and
``/controller/get_state`` from ``node`` (which must be spun by some executor: ``wait`` is called
while the futures complete). The demo and the test harnesses use it so that the nodes are
brought up exactly the way a user (or the launch files) would bring them up.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

TRANSITIONS = {"configure": Transition.TRANSITION_CONFIGURE, "activate": Transition.TRANSITION_ACTIVATE,
               "deactivate": Transition.TRANSITION_DEACTIVATE, "cleanup": Transition.TRANSITION_CLEANUP}
SHUTDOWN = {"unconfigured": Transition.TRANSITION_UNCONFIGURED_SHUTDOWN,
            "inactive": Transition.TRANSITION_INACTIVE_SHUTDOWN, "active": Transition.TRANSITION_ACTIVE_SHUTDOWN}


GET_RESEND_S = 2.0  # s between repeated get_state requests while none is answered


class LifecycleError(RuntimeError):
    """A transition failed or a lifecycle service did not answer."""


def _sleep(seconds: float) -> None:
    time.sleep(seconds)


class LifecycleClient:
    """``get`` / ``set`` of one managed node's state; ``spin_once(timeout_s)`` lets the futures complete."""

    def __init__(self, node: Node, target: str, spin_once: Callable[[float], None] = _sleep) -> None:
        self.target = target.lstrip("/")
        self._spin_once = spin_once
        self._change = node.create_client(ChangeState, f"/{self.target}/change_state")
        self._get = node.create_client(GetState, f"/{self.target}/get_state")

    def _wait(self, future, timeout_s: float, what: str):
        end = time.monotonic() + timeout_s
        while not future.done():
            if time.monotonic() > end:
                raise LifecycleError(f"/{self.target}: no answer to {what} within {timeout_s:g} s")
            self._spin_once(0.02)
        return future.result()

    def wait_for_services(self, timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while not (self._change.service_is_ready() and self._get.service_is_ready()):
            if time.monotonic() > end:
                raise LifecycleError(f"/{self.target}: lifecycle services not available within {timeout_s:g} s")
            self._spin_once(0.05)

    def get(self, timeout_s: float = 5.0, resend_s: float = GET_RESEND_S) -> str:
        """The current state label (unconfigured, inactive, active, finalized).

        get_state is asked again every ``resend_s`` until one answer arrives: right after discovery
        the server may see the request before it has matched this client's response reader, and
        the middleware then drops the response ("failed to send response (timeout)" in the node's
        log; seen in the emulated VM). Asking twice is harmless for a query; change_state is never
        repeated, and once get_state has been answered the response path is matched.
        """
        self.wait_for_services(timeout_s)
        end = time.monotonic() + timeout_s
        pending = []
        while True:
            pending.append(self._get.call_async(GetState.Request()))
            try:
                answer = self._wait_any(pending, min(resend_s, max(end - time.monotonic(), 0.0)))
            except TimeoutError:
                if time.monotonic() >= end:
                    raise LifecycleError(f"/{self.target}: no answer to get_state within {timeout_s:g} s") from None
                continue
            return answer.current_state.label

    def _wait_any(self, futures: list, timeout_s: float):
        end = time.monotonic() + timeout_s
        while True:
            for future in futures:
                if future.done():
                    return future.result()
            if time.monotonic() > end:
                raise TimeoutError
            self._spin_once(0.02)

    def set(self, transition: str, timeout_s: float = 5.0) -> None:
        """Trigger ``transition`` (configure, activate, deactivate, cleanup, shutdown); LifecycleError if refused."""
        self.wait_for_services(timeout_s)
        if transition == "shutdown":
            transition_id = SHUTDOWN[self.get(timeout_s)]
        else:
            transition_id = TRANSITIONS[transition]
        request = ChangeState.Request(transition=Transition(id=transition_id))
        if not self._wait(self._change.call_async(request), timeout_s, transition).success:
            raise LifecycleError(f"/{self.target}: transition {transition} failed (see the node's log)")

    def bring_up(self, timeout_s: float = 10.0) -> None:
        """configure, then activate (from unconfigured or inactive), like the launch files' autostart."""
        state = self.get(timeout_s)
        if state == "unconfigured":
            self.set("configure", timeout_s)
            state = "inactive"
        if state == "inactive":
            self.set("activate", timeout_s)
