"""
Lifecycle (managed) node support the PyPI rclpy of Jazzy lacks.

rclpy's ``change_state`` service raises inside its callback when the transition asked for
does not start from the current state (``deactivate`` while inactive, say), and the exception
takes the whole node down (ros2/rclpy#1209, fixed after Jazzy's wheels by ros2/rclpy#1319).
A driver must not die of a wrong request: :func:`refuse_unavailable_transitions` makes the
service answer ``success: false`` with a log line instead, as rclcpp does.
"""

from lifecycle_msgs.srv import ChangeState
from rclpy.lifecycle import LifecycleNode


def refuse_unavailable_transitions(node: LifecycleNode) -> None:
    """Make ``node``'s ``change_state`` refuse transitions not available from its state."""
    service = node._service_change_state  # noqa: SLF001 - rclpy has no public hook
    machine = node._state_machine  # noqa: SLF001
    transition_state = service.callback

    def change_state(request: ChangeState.Request,
                     response: ChangeState.Response) -> ChangeState.Response:
        available = {t[0]: t[1] for t in machine.available_transitions}
        # rclpy looks a label up itself, and answers false for an unknown one.
        if not request.transition.label and request.transition.id not in available:
            node.get_logger().error(
                f'lifecycle transition {request.transition.id} refused: not available from '
                f'state {machine.current_state[1]!r} (available: '
                + ', '.join(f'{i} {label}' for i, label in sorted(available.items())) + ')')
            response.success = False
            return response
        return transition_state(request, response)

    service.callback = change_state
