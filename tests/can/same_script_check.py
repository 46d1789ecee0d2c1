"""Inside the vcan guest (guest_tests.sh): one Python script, written against
sylva.machine.Machine only (close_gripper_while_driving of tests/python/test_machine_interface.py),
drives the MuJoCo machine and the HEAP CAN machine on the kernel's vcan0, the simulated
controller on its own socket and thread at the other end. Both must drive at the commanded
speed and close the gripper. Usage: same_script_check.py SOURCE_DIR (PYTHONPATH: the build's
Python package)."""
import os
import sys


def main(source_dir):
    sys.path.insert(0, os.path.join(source_dir, "tests", "python"))
    from test_machine_interface import close_gripper_while_driving

    import sylva.hardware as hw
    from sylva import sim
    from sylva.machine import CommandStatus

    dbc = hw.load_heap_dbc()
    controller = hw.HeapControllerNode(hw.SocketCanBus("vcan0"), dbc)
    controller.start(0.01)
    can = hw.HeapCanMachine(hw.SocketCanBus("vcan0"), dbc)
    try:
        statuses, can_state = close_gripper_while_driving(can, 2.0)
    finally:
        controller.stop()
    _, sim_state = close_gripper_while_driving(sim.SimulatedMachine(), 2.0)
    failures = []
    if statuses[-1] != CommandStatus.ACCEPTED:
        failures.append("the CAN machine's last command was {} (mode {})".format(statuses[-1], can_state["mode"]))
    for name, st in (("CAN machine on vcan0", can_state), ("simulated machine", sim_state)):
        if abs(st["forward_speed_mps"] - 0.5) > 0.1:
            failures.append("{}: speed {:.3f} m/s, commanded 0.5".format(name, st["forward_speed_mps"]))
        if st["arm"]["gripper_opening"] > 0.9:
            failures.append("{}: gripper opening {:.3f} after 2 s of CLOSE".format(name, st["arm"]["gripper_opening"]))
    diag = can.diagnostics()
    print("same script: CAN machine on vcan0 speed {:.3f} m/s, gripper {:.3f}, {} commands sent, {} frames received; "
          "simulated machine speed {:.3f} m/s, gripper {:.3f}".format(
              can_state["forward_speed_mps"], can_state["arm"]["gripper_opening"], diag["commands_sent"],
              diag["frames_received"], sim_state["forward_speed_mps"], sim_state["arm"]["gripper_opening"]))
    for f in failures:
        print("FAIL: " + f)
    return 1 if failures else 0


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: same_script_check.py SOURCE_DIR")
    sys.exit(main(sys.argv[1]))
