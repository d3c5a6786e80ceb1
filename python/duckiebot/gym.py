"""A drop-in for duckietown-world's DB18 platform dynamics (MODEL.md §8.4),
the model gym-duckietown integrates each frame:

    # from duckietown_world.world_duckietown.pwm_dynamics import get_DB18_nominal, PWMCommands
    from duckiebot.gym import get_DB18_nominal, PWMCommands

    state = get_DB18_nominal(delay=0.15).initialize(c0=(q0, v0), t0=0)
    state = state.integrate(1 / 30, PWMCommands(motor_left=0.5, motor_right=0.6))
    q, v = state.TSE2_from_state()     # 3x3 SE(2) pose, 3x3 se(2) body twist

The same poses as duckietown-world's, step for step, including its
actuation delay's rounding (which command a half-step tie picks). One
difference: duckietown-world's ``integrate`` also changes the state it is
called on (its command buffer and clock); here states never change, so
integrating one state twice gives the same result twice.
"""

from __future__ import annotations

from dataclasses import dataclass

from ._duckiebot import DB18Dynamics, DB18State

__all__ = ["DB18Dynamics", "DB18State", "PWMCommands", "get_DB18_nominal"]


@dataclass(frozen=True)
class PWMCommands:
    """Duty cycles of the left and right motors, in [−1, 1] (beyond is
    clipped)."""

    motor_left: float
    motor_right: float


def get_DB18_nominal(delay: float = 0.15) -> DB18Dynamics:
    """duckietown-world's ``get_DB18_nominal``: u1 = 5, w1 = 4, α_u = 1.5,
    α_w = 15, the commands applied ``delay`` s late."""
    return DB18Dynamics(delay)
