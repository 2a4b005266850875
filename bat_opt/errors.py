"""The one base of every error bat_opt raises at its user, so that ``except BatOptError`` catches
them all and nothing else.

Every error class of the library derives from :class:`BatOptError` *and* keeps the builtin base
it had before (``class ProblemError(BatOptError, ValueError)``), so code that catches
``ValueError``, ``ImportError`` or ``RuntimeError`` still catches it. Each message is one line
that names the key or argument, the value and what is allowed; the command line prints it as
``bat-opt: error: MESSAGE`` and exits 2.

The errors, by layer: ``model.shapes.ShapeError``, ``problem.ProblemError``,
``planners.PlannerError``, ``sim.estimation.EstimationError``, ``analysis.sweep.SweepError``,
``extras.MissingExtra`` (an ImportError), ``parallel.SchedulerError`` (a RuntimeError),
``cli.common.UsageError``, and
:class:`InvalidArgument` here for a bad value given to a function or constructor of a layer that
has no error of its own.

Not errors, and so not here: ``parallel.Interrupted`` is a KeyboardInterrupt (Ctrl-C), which
``except Exception`` must not swallow. Checks of the code itself rather than of its input (a
shape, planner or swing generator registered twice or without what the protocol asks, an
internal solver name that its options already validated) raise builtin errors: they are bugs to
fix, not conditions to handle.

This module is the bottom layer: it imports nothing of bat_opt, and every layer may import it.
"""

from __future__ import annotations

__all__ = ["BatOptError", "InvalidArgument"]


class BatOptError(Exception):
    """The base of every error bat_opt raises at its user (an invalid problem, option, argument or
    command line, a missing optional package, an unreachable scheduler). Its message is one line
    naming what is wrong, the value and what is allowed."""


class InvalidArgument(BatOptError, ValueError):
    """A value given to a library function or constructor is outside what it accepts (an unknown
    model, format or mode name, a negative noise, a state that is not 6 finite numbers); the
    message names the argument, the value and what is allowed."""
