"""The planar joints on the 4-DOF Barrett WAM (docs/model.md, secs. 2 and 10).

WAM joint 2 = joint2_sign * theta1 + joint2_offset, WAM joint 4 = joint4_sign * theta2 +
joint4_offset; joints 1 and 3 are held. The mirrored Theta_2 branch is joint 3 turned by pi
with joint 4's sign flipped. The numbers are a problem's ``[wam]`` table
(:class:`bat_opt.problem.Wam`).
"""

from __future__ import annotations

import numpy as np

#: the exported joints, in order
JOINT_NAMES = ["wam_j1", "wam_j2", "wam_j3", "wam_j4"]


def _joint4_sign(wam, branch: str) -> float:
    return wam.joint4_sign * (1.0 if branch == "standard" else -1.0)


def held_joint3(wam, branch: str) -> float:
    """Where WAM joint 3 is held for the Theta_2 branch [rad]."""
    return wam.joint3 if branch == "standard" else wam.mirrored_joint3


def to_wam(wam, theta1, theta2, branch: str = "standard"):
    """Planar angles theta1, theta2 [rad] -> WAM joints 1..4, shape (..., 4) [rad]."""
    th1, th2 = np.asarray(theta1, dtype=float), np.asarray(theta2, dtype=float)
    return np.stack([np.full_like(th1, wam.joint1), wam.joint2_sign * th1 + wam.joint2_offset,
                     np.full_like(th1, held_joint3(wam, branch)), _joint4_sign(wam, branch) * th2 + wam.joint4_offset],
                    axis=-1)


def rates_to_wam(wam, theta1_dot, theta2_dot, branch: str = "standard"):
    """Planar rates [rad/s] (or accelerations [rad/s^2]) -> WAM joints 1..4 in the same unit (held
    joints: 0; no offsets), shape (..., 4)."""
    d1, d2 = np.asarray(theta1_dot, dtype=float), np.asarray(theta2_dot, dtype=float)
    z = np.zeros_like(d1)
    return np.stack([z, wam.joint2_sign * d1, z, _joint4_sign(wam, branch) * d2], axis=-1)


def joint_map(wam, branch: str) -> dict:
    """The mapping for the Theta_2 ``branch`` as data (for the exported file's metadata): held
    joints 1 and 3 [rad], and sign and offset [rad] of joints 2 and 4."""
    return {"joint1": wam.joint1, "joint3": held_joint3(wam, branch),
            "joint2": {"sign": wam.joint2_sign, "offset": wam.joint2_offset, "of": "theta1"},
            "joint4": {"sign": _joint4_sign(wam, branch), "offset": wam.joint4_offset, "of": "theta2"},
            "branch": branch}
