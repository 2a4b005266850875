"""The flight filter a problem's ``[estimator] method`` names: the registry of filters over the
time updates of :mod:`bat_opt.sim.estimation` and the moving-horizon estimator of
:mod:`bat_opt.sim.mhe` (which is a :class:`~bat_opt.sim.estimation.FlightEKF` itself, so it cannot
be registered where the filter is defined). Like them it never imports the world."""

from __future__ import annotations

from bat_opt.registry import Registry
from bat_opt.sim.estimation import EKFConfig, FlightEKF
from bat_opt.sim.mhe import FlightMHE

#: the filter each method runs (the names: bat_opt.problem.ESTIMATORS)
FILTERS: Registry = Registry("flight estimator")
FILTERS.register("ekf", FlightEKF)
FILTERS.register("ukf", FlightEKF)
FILTERS.register("mhe", FlightMHE)


def flight_filter(config: EKFConfig) -> FlightEKF:
    """The filter of ``config.method``: a :class:`~bat_opt.sim.estimation.FlightEKF` with its time
    update, or the moving-horizon estimator (window 20)."""
    return FILTERS.lookup(config.method)(config)
