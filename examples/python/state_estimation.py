"""State estimation with fault injection: the MuJoCo machine drives while its localization
drops out and later jumps; the estimator (EKF on odometry + fixes, IMU roll/pitch, joints)
dead-reckons through the dropout, rejects the jump and stops the machine safely when the
localization cannot be trusted any more.

    PYTHONPATH=build/python /usr/bin/python3 examples/python/state_estimation.py [--png out.png]
"""
import argparse
import math

import numpy as np

from sylva import mission, sim
from sylva.machine import MachineCommand


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--png", help="plot the true, reported and estimated x over time")
    args = ap.parse_args(argv)

    simm = sim.SimulatedMachine()  # flat ground, no world: fast
    simm.inject_fault(sim.SimFault("localization_dropout", start_s=1.0, duration_s=1.5, label="GNSS-denied gap"))
    simm.inject_fault(sim.SimFault("localization_jump", start_s=4.0, jump=np.array([2.0, 0.0, 0.0]),
                                   label="scan matcher locks onto the wrong trees"))
    machine = mission.EstimatingMachine(simm)
    rows, stopped_at = [], None
    drive = MachineCommand(wheel_speed_mps=1.0)
    for cycle in range(800):
        simm.command(drive)
        machine_ok = machine.advance()
        st, est = simm.state(), machine.estimate
        rows.append([st["time_s"], simm.true_pose().translation[0], st["pose"].x, est["pose"].x,
                     est["position_sigma_m"]])
        if not machine_ok and stopped_at is None:
            stopped_at = st["time_s"]
            print("t = {:.2f} s: localization {} -> safe stop".format(stopped_at, est["localization"]))
    rows = np.array(rows)
    gap = rows[(rows[:, 0] > 1.0) & (rows[:, 0] < 2.5)]
    print("dropout: max |estimate - truth| {:.3f} m (reported pose frozen, error up to {:.2f} m)".format(
        np.abs(gap[:, 3] - gap[:, 1]).max(), np.abs(gap[:, 2] - gap[:, 1]).max()))
    after = rows[rows[:, 0] > 4.0]
    print("jump: max |estimate - truth| {:.3f} m (reported pose off by 2 m)".format(np.abs(after[:, 3] - after[:, 1]).max()))
    print("fault events:", [(round(e.time_s, 2), e.kind.name, e.active) for e in simm.fault_events()])
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(8, 4))
        ax.plot(rows[:, 0], rows[:, 1], label="true x")
        ax.plot(rows[:, 0], rows[:, 2], "--", label="reported (localization) x")
        ax.plot(rows[:, 0], rows[:, 3], label="estimated x")
        if stopped_at:
            ax.axvline(stopped_at, color="r", ls=":", label="safe stop")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("x [m]")
        ax.legend()
        fig.savefig(args.png, dpi=100)
    if stopped_at is None or not math.isfinite(stopped_at):
        raise SystemExit("the machine did not stop on the persistent jump")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
