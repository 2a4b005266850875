"""bat_opt: plan how a 2-DOF arm bats a flying 2D object to a target.

Reproduces and extends Gardner, Jia and Lin, "Batting Flying Objects to the Target in 2D".
"""

from bat_opt.model.arm import Arm
from bat_opt.plan import Plan, Status
from bat_opt.problem import Problem, ProblemError, default_problem, load_problem, problem_from_dict
from bat_opt.verify import resimulate, verify_plan

__all__ = ["Arm", "Plan", "Status", "Problem", "ProblemError", "default_problem", "load_problem",
           "problem_from_dict", "resimulate", "verify_plan", "solve"]

__version__ = "0.1.0"


def solve(problem: Problem, planner: str = "discretised", **options) -> Plan:
    """Plan a hit with the named planner (every planner returns a verified :class:`Plan`)."""
    from bat_opt.planners import get_planner

    return get_planner(planner)(problem, **options)
