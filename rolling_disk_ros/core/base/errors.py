"""Domain exceptions of the core; each subclasses ValueError so callers can catch broadly."""


class InvalidParameterError(ValueError):
    """
    A configuration value is out of its allowed range.

    The message always names the parameter, the value given and what is allowed.
    """

    def __init__(self, name: str, value: object, allowed: str) -> None:
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f'invalid {name}: {value!r} (allowed: {allowed})')


class PlanningError(ValueError):
    """A goal cannot be planned: off the surface, heading along the normal, non-finite."""


class InfeasiblePlanError(PlanningError):
    """No plan can stay within the robot's limits (feasibility.shortest_feasible_phase_time)."""


class StateDomainError(ValueError):
    """
    A state or input outside the physical domain the core integrates.

    Rates beyond :data:`~rolling_disk_ros.core.base.limits.MAX_RATE`, coordinates beyond
    :data:`~rolling_disk_ros.core.base.limits.MAX_COORDINATE`, non-finite numbers: raised before
    any arithmetic that would overflow or take forever, so the caller can fall back to a safe
    state.
    """


class IntegrationError(StateDomainError, PlanningError):
    """
    A motion cannot be integrated within the integrator's step limits (absurd rates or inputs).

    Also a StateDomainError (the simulator then stops the disk at rest, as for any state out of
    the domain) and a PlanningError (callers who plan and simulate report it the same way).
    """
