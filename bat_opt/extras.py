"""The optional parts of the install: which extra brings which package, and one error that says
which extra to install when a command needs a package that is not there.

The base install (``pip install bat_opt``) is the planner itself: casadi, numpy, scipy, toppra,
ruckig, matplotlib and tqdm. The rest is behind extras, so that ``solve``, ``compare``, ``poses``
and ``export`` to CSV/JSON/NPZ do not pull a physics engine, a cluster and ROS 2 support:

========== ================== ==========================================================
extra      package            what needs it
========== ================== ==========================================================
``sim``    mujoco             the realistic truth's arm (``[sim] arm = "mujoco"``)
``cluster`` dask[distributed] ``--workers N > 1`` and ``--scheduler tcp://...``
``ros``    rosbags            ``export --format rosbag2``
``all``    all of the above
``test``   all + pytest, hypothesis
========== ================== ==========================================================
"""

from __future__ import annotations

import importlib
import importlib.util
from types import ModuleType

from bat_opt.errors import BatOptError

#: the import name of each optional package -> (the extra that installs it, its PyPI name)
EXTRAS: dict[str, tuple[str, str]] = {
    "mujoco": ("sim", "mujoco"),
    "dask": ("cluster", "dask[distributed]"),
    "distributed": ("cluster", "dask[distributed]"),
    "rosbags": ("ros", "rosbags"),
}


class MissingExtra(BatOptError, ImportError):
    """An optional package a command needs is not installed; the message names the package, what
    needs it and the extra that installs it."""

    def __init__(self, module: str, purpose: str):
        extra, package = EXTRAS[module.split(".")[0]]
        super().__init__(f"{purpose} needs the optional package {package}, which is not installed: "
                         f"pip install 'bat_opt[{extra}]' (or 'bat_opt[all]')")
        self.module, self.purpose, self.extra = module, purpose, extra


def available(module: str) -> bool:
    """Whether the optional package ``module`` can be imported (without importing it)."""
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):
        return False


def require(module: str, purpose: str) -> ModuleType:
    """Import the optional package ``module`` (e.g. "mujoco", "dask.distributed"); if it is missing,
    a :class:`MissingExtra` naming ``purpose`` and the extra to install."""
    top = module.split(".")[0]
    if top not in EXTRAS:
        raise ValueError(f"{module!r} is not an optional package of bat_opt (known: {', '.join(EXTRAS)})")
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name is not None and e.name.split(".")[0] != top:
            raise      # the package is there but one of its own dependencies is not: not ours to rename
        raise MissingExtra(module, purpose) from None
