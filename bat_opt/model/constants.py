"""Every named tolerance and physical constant of bat_opt, in one place (SI units).

Nothing else in the package writes a bare tolerance; tests import these names too.
"""

#: Gravitational acceleration [m/s^2], the library's default. The paper's Figs. 5-6 were computed
#: with 9.8, which their problem file sets (docs/model.md, sec. 1).
GRAVITY = 9.81

#: A re-simulated plan must bring the object's centre this close to the target [m].
TARGET_TOL = 1e-3

#: Largest violation of any swing or range constraint a plan may show and still be "ok"
#: (rad, rad/s, s, dimensionless as the constraint is written) -- see bat_opt.verify.
CONSTRAINT_TOL = 1e-6

#: Largest gap between the bat line and the object's boundary at the hit [m].
CONTACT_TOL = 1e-6

#: Polygon convexity: the cross product of consecutive edges must exceed this [m^2].
CONVEXITY_TOL = 1e-12

#: Roots of the task quadratic (12) with |leading coefficient| below this (relative to the
#: coefficients' scale) are solved as linear equations.
DEGENERATE_LEAD = 1e-12

#: Distance of a re-simulated contact point from the planned one that still counts as the
#: same contact [m].
SAME_CONTACT_TOL = 1e-6
