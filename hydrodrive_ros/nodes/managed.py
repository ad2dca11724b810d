"""What the managed (lifecycle) nodes share: the ``autostart`` parameter, bring-up, state names.

can_bridge and controller are ``rclpy.lifecycle.LifecycleNode``s. Started on their own they wait
in ``unconfigured`` until someone drives them (``ros2 lifecycle set /<node> configure``, then
``activate``), unless their ``autostart`` parameter is true: then ``bring_up`` configures and
activates them at start, as the launch files do through the lifecycle services. A failing
transition leaves the node where it was and the process running; the node logs one line why.
"""

from __future__ import annotations

from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from hydrodrive_ros.nodes.node_parameters import Spec

AUTOSTART = Spec("autostart", False, "configure and activate at start; false: wait unconfigured for "
                 "`ros2 lifecycle set`", read_only=True)
SUCCESS = TransitionCallbackReturn.SUCCESS
FAILURE = TransitionCallbackReturn.FAILURE
ERROR = TransitionCallbackReturn.ERROR


def state_of(node: LifecycleNode) -> str:
    """The node's lifecycle state label: unconfigured, inactive, active, finalized (or a transition)."""
    return node._state_machine.current_state[1]


def bring_up(node: LifecycleNode) -> bool:
    """configure, then activate (what ``autostart`` and the launch files do); True when active."""
    if state_of(node) == "unconfigured" and node.trigger_configure() != SUCCESS:
        return False
    if state_of(node) == "inactive" and node.trigger_activate() != SUCCESS:
        return False
    return state_of(node) == "active"


def shut_down(node: LifecycleNode) -> None:
    """The shutdown transition from whatever primary state the node is in (neutral first)."""
    if state_of(node) in ("unconfigured", "inactive", "active"):
        node.trigger_shutdown()
