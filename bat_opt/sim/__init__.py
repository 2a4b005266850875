"""The simulated world and the closed loop (Sec. IV-V): the truth (``world``), the Kalman filter
(``estimation``) and Algorithm 1 while the object flies (``closed_loop``)."""

#: the closed loop's modes: execute the first plan (the paper), or re-plan on every later frame
MODES = ("plan-once", "replan")
