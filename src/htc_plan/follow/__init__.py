"""The live follower (htc-plan follow): a setpoint each control cycle toward the G commanded now,
with a verified controlled stop always held (follower.py)."""

from .follower import Follower, Setpoint
from .settings import FollowSettings

__all__ = ["Follower", "FollowSettings", "Setpoint"]
