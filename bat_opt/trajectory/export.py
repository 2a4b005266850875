"""Write and read the exported WAM trajectories (CSV, ROS-style JSON, NPZ; ROS 2 bags are
written and read by bat_opt.trajectory.rosbag).

Rows are control cycles at the WAM's rate, t from 0 at the first row, the four WAM joints
(planar theta1, theta2 mapped to joints 2 and 4 by bat_opt.trajectory.wam, joints 1 and 3 held):
rest at the initial pose until the swing starts, the swing, the hit (the row at ``hit_time``
holds the pre-impact hit state), the follow-through to rest. Every format carries the
feed-forward torques (:func:`wam_torques`), as the bag's JointStates do:

- CSV: a ``#`` line of metadata (JSON, :func:`meta`), the header :data:`HEADER`, then one row a
  cycle: ``t`` [s], ``q1..q4`` [rad], ``dq1..dq4`` [rad/s], ``ddq1..ddq4`` [rad/s^2],
  ``tau1..tau4`` [N m] (WAM joints 1-4);
- JSON (ROS ``trajectory_msgs/JointTrajectory``-shaped): ``joint_names``, ``points`` (each with
  ``positions`` [rad], ``velocities`` [rad/s], ``accelerations`` [rad/s^2], ``effort`` [N m] and
  ``time_from_start`` {sec, nanosec}), ``meta``;
- NPZ: arrays ``t`` [s], ``q``, ``dq``, ``ddq`` (N, 4), ``effort`` (N, 4) [N m] on the WAM
  joints, ``torque`` (N, 2) [N m] the planar joints' torques, and ``meta`` (JSON).
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np

from bat_opt.errors import InvalidArgument
from bat_opt.plan import json_value
from bat_opt.trajectory.commands import Commands
from bat_opt.trajectory.wam import JOINT_NAMES, joint_map, rates_to_wam, to_wam

#: every export format, the one list ``bat-opt export --format`` offers
FORMATS = ("csv", "json", "npz", "rosbag2")
#: the formats written as a directory (a ROS 2 bag, bat_opt.trajectory.rosbag), not by :func:`render`
DIRECTORY_FORMATS = ("rosbag2",)
#: the CSV's columns: t [s], q [rad], dq [rad/s], ddq [rad/s^2], tau (feed-forward torque) [N m]
HEADER = ["t"] + [f"{c}{i}" for c in ("q", "dq", "ddq", "tau") for i in range(1, 5)]


def wam_arrays(problem, cmd: Commands):
    """The commands on the four WAM joints: (q [rad], dq [rad/s], ddq [rad/s^2]), each (N, 4),
    mapped by the problem's ``[wam]`` table and Theta_2 branch."""
    w = problem.wam
    q = to_wam(w, cmd.q[:, 0], cmd.q[:, 1], problem.branch)
    dq = rates_to_wam(w, cmd.dq[:, 0], cmd.dq[:, 1], problem.branch)
    ddq = rates_to_wam(w, cmd.ddq[:, 0], cmd.ddq[:, 1], problem.branch)
    return q, dq, ddq


def wam_torques(problem, cmd: Commands):
    """The feed-forward torques on the four WAM joints, (N, 4) [N m]: the planar inverse-dynamics
    torques of joints 1 and 2 (``cmd.torque``) on WAM joints 2 and 4 with the joint map's signs
    (a torque maps as a rate does: the power tau * qdot is the same in both coordinates), 0 on
    the held joints 1 and 3."""
    return rates_to_wam(problem.wam, cmd.torque[:, 0], cmd.torque[:, 1], problem.branch)


def time_from_start(t: float) -> tuple[int, int]:
    """A file time [s] as the (sec, nanosec) of a ROS Duration, as the JSON export writes it."""
    sec = int(math.floor(t + 1e-12))
    return sec, int(round((t - sec) * 1e9))


def meta(problem, plan, cmd: Commands) -> dict:
    """The exported file's metadata as a JSON-ready dict: hit time and row, swing start and
    follow-through end (file time [s]), rate [Hz], ``send_lead_cycles`` (send each row this many
    control cycles before its time: the controller's identified command latency), generator, limits, joint map, the plan,
    post-impact rates [rad/s], peak torques [N m], peak speeds [m/s], checks and notes."""
    w, arm = problem.wam, problem.arm
    return json_value({
        "hit_time": cmd.t_hit,
        "hit_index": cmd.hit_index,
        "t0_planning_time": cmd.t0,
        "swing_start": cmd.swing_start - cmd.t0,
        "follow_through_end": cmd.brake_end - cmd.t0,
        "rate": cmd.rate,
        "send_lead_cycles": cmd.lead_cycles,
        "generator": cmd.generator,
        "jerk_limited": cmd.swing.segment.jerk_limited,
        "swing_time_optimal_s": cmd.swing.time_optimal,
        "swing_budget_s": cmd.swing.budget,
        "joint_names": JOINT_NAMES,
        "joint_map": joint_map(w, problem.branch),
        "limits": {"velocity": list(arm.omega), "acceleration": list(arm.phi), "jerk": list(arm.jerk),
                   "torque": list(arm.torque), "joints": ["wam_j2", "wam_j4"],
                   "wam_ranges": [list(r) for r in w.ranges]},
        "plan": {"problem": problem.name, "planner": plan.planner, "t_hit_planning_time": plan.t_hit,
                 "theta": list(plan.theta), "theta_dot": list(plan.theta_dot), "energy": plan.energy,
                 "target_error": plan.target_error, "selection": plan.selection,
                 "model": {"impact": plan.impact_model, "energy": plan.energy_model, "friction": plan.friction}},
        "velocity_after_impact": list(cmd.velocity_after),
        "peak_torque": [float(np.max(np.abs(cmd.torque[:, k]))) for k in range(2)],
        "peak_bat_tip_speed": cmd.peak_tip_speed,
        "peak_elbow_speed": cmd.peak_elbow_speed,
        "checks": {k: {"value": v, "limit": lim, "ok": ok} for k, (v, lim, ok) in cmd.checks.items()},
        "ok": cmd.ok,
        "notes": list(cmd.notes),
    })


def render(problem, plan, cmd: Commands, fmt: str):
    """The file's content in format ``fmt`` (one of :data:`FORMATS` but not of
    :data:`DIRECTORY_FORMATS`): str for csv and json, bytes for npz."""
    q, dq, ddq = wam_arrays(problem, cmd)
    effort = wam_torques(problem, cmd)
    m = meta(problem, plan, cmd)
    if fmt == "csv":
        buf = io.StringIO()
        buf.write("# " + json.dumps(m, separators=(",", ":")) + "\n")
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(HEADER)
        for k in range(len(cmd.t)):
            w.writerow([f"{cmd.t[k]:.6f}"] + [f"{v:.9g}" for v in (*q[k], *dq[k], *ddq[k], *effort[k])])
        return buf.getvalue()
    if fmt == "json":
        points = [{"positions": q[k].tolist(), "velocities": dq[k].tolist(), "accelerations": ddq[k].tolist(),
                   "effort": effort[k].tolist(),
                   "time_from_start": dict(zip(("sec", "nanosec"), time_from_start(cmd.t[k])))}
                  for k in range(len(cmd.t))]
        return json.dumps({"joint_names": JOINT_NAMES, "points": points, "meta": m}, indent=1)
    if fmt == "npz":
        buf = io.BytesIO()
        np.savez(buf, t=cmd.t, q=q, dq=dq, ddq=ddq, effort=effort, torque=cmd.torque, meta=json.dumps(m))
        return buf.getvalue()
    if fmt in DIRECTORY_FORMATS:
        raise InvalidArgument(f"format {fmt!r} is a directory: write it with bat_opt.trajectory.rosbag.write_bag")
    raise InvalidArgument(f"format {fmt!r}: expected one of {', '.join(FORMATS)}")


def read(path) -> dict:
    """Read an exported file back (format from the suffix): {"t" [s], "q" [rad], "dq" [rad/s],
    "ddq" [rad/s^2], "effort" [N m] (N, 4), "meta"} and, for npz, "torque" (N, 2) [N m]."""
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt == "csv":
        lines = path.read_text().splitlines()
        m = json.loads(lines[0][2:])
        data = np.loadtxt(path, delimiter=",", skiprows=2, ndmin=2)
        return {"t": data[:, 0], "q": data[:, 1:5], "dq": data[:, 5:9], "ddq": data[:, 9:13],
                "effort": data[:, 13:17], "meta": m}
    if fmt == "json":
        d = json.loads(path.read_text())
        t = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in d["points"]])
        arr = lambda key: np.array([p[key] for p in d["points"]])
        return {"t": t, "q": arr("positions"), "dq": arr("velocities"), "ddq": arr("accelerations"),
                "effort": arr("effort"), "meta": d["meta"]}
    if fmt == "npz":
        z = np.load(path)
        return {"t": z["t"], "q": z["q"], "dq": z["dq"], "ddq": z["ddq"], "effort": z["effort"], "torque": z["torque"],
                "meta": json.loads(str(z["meta"]))}
    raise InvalidArgument(f"{path}: unknown format {fmt!r}")
