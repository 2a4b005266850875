"""The simulated world and the closed loop (Sec. IV-V): the truth (``world``), the Kalman filter
(``estimation``) and Algorithm 1 while the object flies (``closed_loop``)."""

#: the closed loop's modes: execute the first plan (the paper), or re-plan on every later frame
MODES = ("plan-once", "replan")
#: the simulated truths of simulate --truth (bat_opt.sim.truth): the loop's own models, or with the
#: error sources of the problem's [sim] table
TRUTHS = ("ideal", "realistic")
