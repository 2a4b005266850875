"""From a plan's hit state to joint commands for the WAM (Sec. III-D; Sec. V's arm).

``base`` holds what every swing generator shares (limits, segments, results, the registry);
``ruckig_swing``, ``paper_swing`` and ``toppra_swing`` are the generators, each registering
itself; ``commands`` samples swing, hit and follow-through and checks them; ``wam`` maps the
planar joints to the WAM's; ``export`` writes the files.
"""

from bat_opt.trajectory import paper_swing, ruckig_swing, toppra_swing  # noqa: F401  (they register)
from bat_opt.trajectory.base import GENERATORS, Limits, Segment, SwingResult
from bat_opt.trajectory.commands import Commands, CommandStatus, build_commands

__all__ = ["GENERATORS", "Limits", "Segment", "SwingResult", "Commands", "CommandStatus", "build_commands"]
