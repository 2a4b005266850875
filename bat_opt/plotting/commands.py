"""The exported WAM commands: positions, velocities, accelerations and torques against time."""

from __future__ import annotations


from matplotlib.figure import Figure

from bat_opt.plan import Plan


def plot_commands(problem, plan: Plan, cmd) -> Figure:
    """The exported commands per joint against time: positions, velocities, accelerations and
    torques of WAM joints 2 and 4 (planar theta1, theta2), with the limits and the hit marked."""
    fig = Figure(figsize=(11, 9), layout="constrained")
    axes = fig.subplots(4, 2, sharex=True)
    arm = problem.arm
    rows = [("position [rad]", cmd.q, None), ("velocity [rad/s]", cmd.dq, arm.omega),
            ("acceleration [rad/s$^2$]", cmd.ddq, arm.phi), ("torque [N m]", cmd.torque, arm.torque)]
    ranges = (arm.theta1_range, problem.theta2_limits)
    for j in range(2):
        for i, (label, data, limit) in enumerate(rows):
            ax = axes[i, j]
            ax.plot(cmd.t, data[:, j], color="C0", lw=1.4, gid=f"{label.split()[0]}_{j + 1}")
            if limit is not None:
                for sgn in (-1, 1):
                    ax.axhline(sgn * limit[j], color="C3", ls="--", lw=0.9, gid=f"limit_{label.split()[0]}_{j + 1}")
            else:
                for v in ranges[j]:
                    ax.axhline(v, color="C3", ls="--", lw=0.9, gid=f"limit_position_{j + 1}")
            ax.axvline(cmd.t_hit, color="k", ls=":", lw=1.0, gid="hit")
            ax.axvspan(cmd.swing_start - cmd.t0, cmd.t_hit, color="C2", alpha=0.08)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(label)
        axes[0, j].set_title(f"planar theta{j + 1} (WAM joint {2 if j == 0 else 4})")
        axes[-1, j].set_xlabel("t [s] (file time)")
    fig.suptitle(f"{problem.name}: {cmd.generator} swing (green) to the hit at t = {cmd.t_hit:.3f} s (dotted), "
                 f"follow-through to rest\npeak bat-tip speed {cmd.peak_tip_speed:.2f} m/s "
                 f"(WAM safety default 1.0 m/s); checks {'passed' if cmd.ok else 'FAILED: ' + ', '.join(cmd.failed())}",
                 fontsize=10)
    return fig
