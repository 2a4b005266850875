"""bat_opt: plan how a 2-DOF arm bats a flying 2D object to a target.

Reproduces and extends Gardner, Jia and Lin, "Batting Flying Objects to the Target in 2D".
"""

from bat_opt.errors import BatOptError
from bat_opt.model.arm import Arm
from bat_opt.plan import Plan, Prediction, ScanReport, SolverReport, Status
from bat_opt.problem import Problem, ProblemError, default_problem, load_problem, problem_from_dict
from bat_opt.planners import get_planner, make_options, planner_names
from bat_opt.verify import resimulate, verify_plan

__all__ = ["Arm", "Plan", "Prediction", "ScanReport", "SolverReport", "Status", "Problem", "BatOptError", "ProblemError", "default_problem", "load_problem",
           "problem_from_dict", "resimulate", "verify_plan", "solve", "get_planner", "planner_names"]

__version__ = "0.1.0"


def solve(problem: Problem, planner: str = "discretised", warm=None, **options) -> Plan:
    """Plan a hit with the named planner and its options (keyword arguments of its ``Options``;
    an unknown one is a :class:`bat_opt.planners.PlannerError`). Every planner returns a
    verified :class:`Plan`."""
    p = get_planner(planner)
    return p.solve(problem, make_options(p, **options), warm=warm)
