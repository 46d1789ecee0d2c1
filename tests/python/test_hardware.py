"""sylva.hardware from Python: DBC codec, CRC, candump logs read back by python-can and
can-utils' log2asc, the virtual bus with HeapCanMachine and the simulated controller,
and the ``sylva can`` CLI verb."""
import io
import os
import shutil
import subprocess
from contextlib import redirect_stdout

import pytest

import sylva.hardware as hw
from sylva.machine import CommandStatus, MachineCommand, MachineMode


def _crc8_sae_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def test_crc_matches_an_independent_implementation():
    assert hw.crc8_sae_j1850(b"123456789") == 0x4B
    for data in (b"", b"\x00" * 7, bytes(range(9)), b"\xff\x10\x20"):
        assert hw.crc8_sae_j1850(data) == _crc8_sae_j1850(data)


def test_heap_dbc_encode_decode_hand_computed():
    db = hw.load_heap_dbc()
    msg = db.message_by_name("DriveCommand")
    frame = db.encode("DriveCommand", {"WheelSpeed": 0.5, "CabinYawRate": -0.1, "Gripper": 2, "HoldLegs": 0, "ModeRequest": 1})
    frame = hw.seal_heap_frame(msg, frame, 3)
    assert frame.data == bytes([0xF4, 0x01, 0x18, 0xFC, 0x12, 0x00, 0x03, 0x98])
    assert frame.data[7] == _crc8_sae_j1850(bytes([0x01, 0x02]) + frame.data[:7])
    d = db.decode(frame)
    assert d.name == "DriveCommand"
    assert d["WheelSpeed"] == pytest.approx(0.5)
    assert d.labels["Gripper"] == "Close"
    assert hw.check_heap_frame(msg, frame)
    # Motorola-encoded IMU message round trip.
    imu = db.encode("ImuAttitude", {"ImuRoll": -0.5, "ImuPitch": 0.25})
    assert imu.data[:4] == bytes([0xEC, 0x78, 0x09, 0xC4])
    assert db.decode(imu).signals["ImuRoll"] == pytest.approx(-0.5)


def test_dbc_errors_name_the_line():
    with pytest.raises(ValueError, match=r"x\.dbc:2: unknown keyword 'WHAT'"):
        hw.DbcDatabase.parse('VERSION ""\nWHAT\n', "x.dbc")
    with pytest.raises(OSError):
        hw.DbcDatabase.load("/nonexistent/heap.dbc")
    with pytest.raises(ValueError):
        hw.load_heap_dbc().encode("DriveCommand", {"NoSuchSignal": 1})


def _sample_records():
    recs = []
    t = 1700000000.0
    frames = [hw.CanFrame(0x123, b"\xde\xad\xbe\xef"), hw.CanFrame(0x1ABCDEF0, b"\x01\x02", extended=True),
              hw.CanFrame(0x7A, bytes(range(12)), fd=True, bitrate_switch=True), hw.CanFrame(0x10, b"", remote=True),
              hw.CanFrame(0x7FF, bytes(8))]
    for i, f in enumerate(frames):
        f.timestamp_s = t + 0.01 * i
        recs.append(hw.CandumpRecord(f, "vcan0"))
    return recs


def test_log_is_read_back_by_python_can(tmp_path):
    import can  # python3-can, installed by scripts/install-deps.sh: a missing one must fail, not skip
    path = str(tmp_path / "sylva.log")
    recs = _sample_records()
    hw.write_candump_log(path, recs)
    msgs = list(can.CanutilsLogReader(path))
    assert len(msgs) == len(recs)
    for m, r in zip(msgs, recs):
        f = r.frame
        assert m.arbitration_id == f.id
        assert m.is_extended_id == f.extended
        assert m.is_fd == f.fd
        assert m.is_remote_frame == f.remote
        assert bytes(m.data) == (b"" if f.remote else f.data)
        assert m.timestamp == pytest.approx(f.timestamp_s, abs=1e-6)
        assert m.channel == "vcan0"
    back = hw.read_candump_log(path)
    assert all(a.frame == b.frame for a, b in zip(back, recs))


def test_log_is_read_back_by_log2asc(tmp_path):
    log2asc = shutil.which("log2asc")
    assert log2asc, "can-utils' log2asc is missing (Debian package can-utils)"
    path, asc = str(tmp_path / "sylva.log"), str(tmp_path / "sylva.asc")
    recs = _sample_records()
    hw.write_candump_log(path, recs)
    subprocess.run([log2asc, "-I", path, "-O", asc, "vcan0"], check=True)
    parsed = []
    for line in open(asc):
        tok = line.split()
        if len(tok) > 4 and tok[1] == "CANFD":  # ts CANFD ch Rx id brs esi dlc len data...
            n = int(tok[8])
            parsed.append((int(tok[4], 16), False, True, False, bytes(int(b, 16) for b in tok[9:9 + n])))
        elif len(tok) > 4 and tok[1] == "1" and tok[3] == "Rx":  # ts ch id Rx d|r dlc data...
            ident = tok[2]
            ext = ident.endswith("x")
            remote = tok[4] == "r"
            n = int(tok[5])
            data = b"" if remote else bytes(int(b, 16) for b in tok[6:6 + n])
            parsed.append((int(ident.rstrip("x"), 16), ext, False, remote, data))
    expected = [(r.frame.id, r.frame.extended, r.frame.fd, r.frame.remote, b"" if r.frame.remote else r.frame.data)
                for r in recs]
    assert parsed == expected


def test_virtual_bus_nodes_filters_and_faults():
    cfg = hw.VirtualCanBusConfig()
    cfg.manual_clock = True
    bus = hw.VirtualCanBus(cfg)
    a, b = bus.create_node("a"), bus.create_node("b")
    b.set_filters([hw.CanFilter.exact(0x200)])
    assert a.send(hw.CanFrame(0x100, b"\x01")) == hw.CanIoStatus.OK
    assert a.send(hw.CanFrame(0x200, b"\x02")) == hw.CanIoStatus.OK
    f = b.receive(0.0)
    assert f is not None and f.id == 0x200 and f.data == b"\x02"
    assert b.receive(0.0) is None
    a.inject_bus_state(hw.CanBusState.BUS_OFF)
    assert a.bus_state == hw.CanBusState.BUS_OFF
    assert a.send(hw.CanFrame(0x1)) == hw.CanIoStatus.BUS_OFF
    assert a.recover()
    with pytest.raises(ValueError):
        hw.CanFrame(0x800)  # 12-bit id without extended


def _session(tmp_path, cycles=60):
    cfg = hw.VirtualCanBusConfig()
    cfg.manual_clock = True
    bus = hw.VirtualCanBus(cfg)
    t = 100.0
    bus.set_time(t)
    db = hw.load_heap_dbc()
    ctrl = hw.HeapControllerNode(bus.create_node("ctrl"), db)
    machine = hw.HeapCanMachine(bus.create_node("vcan0"), db)
    path = str(tmp_path / "session.log")
    writer = hw.CandumpLogWriter(path, "vcan0")
    machine.set_recorder(writer)
    statuses = []
    for _ in range(cycles):
        bus.set_time(t)
        ctrl.step(t, 0.01)
        statuses.append(machine.command(MachineCommand(wheel_speed_mps=0.7, steering_rad=[0.1, 0.1, -0.1, -0.1])))
        machine.cycle()
        t += 0.01
    machine.set_recorder(None)
    writer.close()
    return machine, ctrl, path, statuses


def test_heap_machine_over_the_virtual_bus(tmp_path):
    machine, ctrl, path, statuses = _session(tmp_path)
    # Rejected in Manual, accepted once Autonomous.
    assert statuses[0] == CommandStatus.REJECTED and statuses[-1] == CommandStatus.ACCEPTED
    state = machine.state()
    assert state["valid"] and state["mode"] == int(MachineMode.AUTONOMOUS) and state["faults"] == 0
    assert state["forward_speed_mps"] == pytest.approx(ctrl.plant_state()["forward_speed_mps"], abs=2e-3)
    assert state["forward_speed_mps"] > 0.5
    diag = machine.diagnostics()
    assert diag["checksum_errors"] == 0 and diag["safe_stops"] == 0
    with pytest.raises(ValueError, match="unknown MachineCommand field 'wheel_speed'"):
        machine.command({"wheel_speed": 1.0})  # misspelt field
    machine.operator_stop(True)
    assert machine.command({"wheel_speed_mps": 0.1}) == CommandStatus.REJECTED
    records = hw.read_candump_log(path)
    assert len(records) > 1000
    import can  # python3-can, installed by scripts/install-deps.sh: a missing one must fail, not skip
    msgs = list(can.CanutilsLogReader(path))
    assert len(msgs) == len(records)
    db = hw.load_heap_dbc()
    names = {db.decode(r.frame).name for r in records}
    assert {"DriveCommand", "LegKinematicsLF", "MachineStatus", "ControllerHeartbeat", "SylvaHeartbeat"} <= names


def test_cli_can_decode_and_dump(tmp_path):
    from sylva.cli import main

    _, _, path, _ = _session(tmp_path, cycles=20)
    out_csv = str(tmp_path / "signals.csv")
    assert main(["can", "decode", path, "-o", out_csv, "--message", "DriveCommand"]) == 0
    rows = open(out_csv).read().splitlines()
    assert rows[0] == "time_s,interface,id,message,signal,value,unit,label"
    assert any(",DriveCommand,WheelSpeed,0.7," in r for r in rows)
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["can", "dump", path, "--dbc", hw.default_heap_dbc_path(), "--limit", "30"]) == 0
    lines = buf.getvalue().splitlines()
    assert len(lines) == 30 and all("crc ok" in l for l in lines)
    bad = tmp_path / "bad.log"
    bad.write_text("(1.0) vcan0 123#00\nnot a frame\n")
    assert main(["can", "dump", str(bad)]) == 1  # one-line error, exit 1
