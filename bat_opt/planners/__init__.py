"""Planners: the :class:`Planner` protocol, the registry, and the paper's discretised planner.

``get_planner(name)`` returns a registered planner; ``planner_names()`` lists every name,
including installed plugins (the NLP formulations), without importing them.
"""

from bat_opt.planners.base import (Planner, PlannerError, get_planner, make_options, planner_names,
                                   register)
from bat_opt.planners import discretised  # noqa: F401  (registers "discretised", "discretised-min-energy")

__all__ = ["Planner", "PlannerError", "get_planner", "make_options", "planner_names", "register"]
