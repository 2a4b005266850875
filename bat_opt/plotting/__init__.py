"""Figures of the paper, drawn with matplotlib's object-oriented API.

* :func:`plot_batting` -- the batting configuration of Fig. 6(b) (the ellipse) and Fig. 7 (the
  polygon): the arm and bat at the hit, the object at impact, its incoming (blue) and outgoing
  (green) trajectories and the target d.
* :func:`plot_poses` -- Fig. 5(a): the feasible arm poses (theta1, theta2) over a range of hit
  times, for both Theta_2 branches, with the object outlines and their contact points (the
  curve segments of Sec. III-B/C) drawn beside.
* :func:`plot_region` -- Fig. 6(a): the region of feasible states (theta1, theta1_dot) at one hit
  time, bounded by the constraint curves of (26), (31) and Omega (Sec. III-D), with the curve
  eta_c of unconstrained minimum energy (Sec. III-E) and the plans' states.
* :func:`plot_simulation` -- the closed loop: target errors per mode, and one throw's flight in
  and out with the arm.
* :func:`animate_plan`, :func:`animate_throw` (:mod:`bat_opt.plotting.animation`) -- a plan's or
  a closed-loop throw's swing, hit and follow-through in motion.

Every function builds a :class:`matplotlib.figure.Figure` directly, so no GUI backend (and no
``pyplot`` state) is involved; it returns the figure (the animations: a ``FuncAnimation`` of one)
and never shows it. Save it with ``fig.savefig(path)`` (``anim.save(path, writer=...)``).
"""


from bat_opt.plotting.animation import animate_plan, animate_throw
from bat_opt.plotting.batting import plot_batting
from bat_opt.plotting.commands import plot_commands
from bat_opt.plotting.poses import plot_poses
from bat_opt.plotting.region import plot_region
from bat_opt.plotting.simulation import plot_simulation

__all__ = ["animate_plan", "animate_throw", "plot_batting", "plot_commands", "plot_poses", "plot_region",
           "plot_simulation"]
