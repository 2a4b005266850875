"""The simulated world and the closed loop (Sec. IV-V): the truth (``world``), the Kalman filter
(``estimation``) and Algorithm 1 while the object flies (``closed_loop``)."""

from dataclasses import dataclass

from bat_opt.registry import Registry


@dataclass(frozen=True)
class LoopMode:
    """How the closed loop uses the frames after its first plan."""

    name: str
    replans: bool       #: re-plan on every later frame (re-targeting the swing), or keep the first plan
    summary: str = ""   #: one line for the docs


#: the closed loop's modes, in registration order (``LoopSettings.mode``, ``--mode``)
MODES: Registry = Registry("closed-loop mode")
MODES.register("plan-once", LoopMode("plan-once", False, "execute the first plan (the paper)"))
MODES.register("replan", LoopMode("replan", True, "re-plan on every later frame, re-targeting the swing"))
