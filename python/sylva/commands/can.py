"""``sylva can dump|decode|replay LOG``: candump logs of the HEAP CAN bus.

* ``dump LOG [--dbc heap.dbc]``: one line per frame (candump format), with the DBC message
  name, its decoded signals and a checksum verdict when a DBC is given.
* ``decode LOG [--dbc heap.dbc] [-o out.csv] [--message NAME]``: every signal of every known
  frame as CSV rows ``time_s,interface,id,message,signal,value,unit,label`` (the default DBC
  is sylva's heap.dbc); unknown ids and bad checksums are counted on stderr.
* ``replay LOG --interface vcan0 [--real-time] [--speed X] [--from IFACE]``: sends the frames
  on a SocketCAN interface (Linux with AF_CAN).
"""
import csv
import sys


def _hw():
    import sylva.hardware as hw

    return hw


def _load_dbc(path):
    hw = _hw()
    return hw.DbcDatabase.load(path) if path else hw.load_heap_dbc()


def _message(db, frame):
    if frame.error or frame.remote:
        return None
    return db.message(frame.id, frame.extended)


def _checksum_ok(hw, msg, frame):
    if msg.signal("Checksum") is None or msg.signal("Counter") is None:
        return None
    return hw.check_heap_frame(msg, frame)


def _cmd_dump(args):
    hw = _hw()
    records = hw.read_candump_log(args.log)
    db = _load_dbc(args.dbc) if args.dbc else None
    out = sys.stdout
    for i, rec in enumerate(records):
        if args.limit and i >= args.limit:
            break
        line = hw.format_candump_line(rec.frame, rec.interface)
        if db is not None:
            msg = _message(db, rec.frame)
            if msg is None:
                line += "  ; unknown"
            elif rec.frame.length < msg.length:
                line += "  ; {} (too short)".format(msg.name)
            else:
                d = db.decode(rec.frame)
                parts = []
                labels = d.labels
                for name, value in d.signals.items():
                    parts.append("{}={}".format(name, labels[name] if name in labels else "{:.6g}".format(value)))
                ok = _checksum_ok(hw, msg, rec.frame)
                line += "  ; {} {}{}".format(msg.name, " ".join(parts), "" if ok is None else (" crc ok" if ok else " CRC BAD"))
        out.write(line + "\n")
    return 0


def _cmd_decode(args):
    hw = _hw()
    records = hw.read_candump_log(args.log)
    db = _load_dbc(args.dbc)
    unknown = bad = rows = 0
    out = open(args.output, "w", newline="") if args.output else sys.stdout
    try:
        w = csv.writer(out)
        w.writerow(["time_s", "interface", "id", "message", "signal", "value", "unit", "label"])
        for rec in records:
            msg = _message(db, rec.frame)
            if msg is None or rec.frame.length < msg.length:
                unknown += 1
                continue
            if args.message and msg.name != args.message:
                continue
            if _checksum_ok(hw, msg, rec.frame) is False:
                bad += 1
                continue
            d = db.decode(rec.frame)
            units, labels = d.units, d.labels
            for name, value in d.signals.items():
                w.writerow(["{:.6f}".format(rec.frame.timestamp_s), rec.interface, "0x{:X}".format(rec.frame.id), msg.name,
                            name, "{:.10g}".format(value), units.get(name, ""), labels.get(name, "")])
                rows += 1
    finally:
        if args.output:
            out.close()
    print("sylva can decode: {} frames, {} signal values, {} unknown/short frames, {} bad checksums".format(
        len(records), rows, unknown, bad), file=sys.stderr)
    return 0


def _cmd_replay(args):
    hw = _hw()
    if args.speed <= 0:
        raise ValueError("--speed must be > 0")
    records = hw.read_candump_log(args.log)
    if not hw.SocketCanBus.available():
        raise OSError("this kernel has no SocketCAN (AF_CAN): cannot replay on '{}'".format(args.interface))
    bus = hw.SocketCanBus(args.interface)
    sent, failed = hw.replay_candump_log(records, bus, args.real_time, args.speed, args.source or "")
    print("sylva can replay: {} frames sent, {} failed on {}".format(sent, failed, args.interface), file=sys.stderr)
    return 0 if failed == 0 else 1


def register(subparsers):
    """Adds ``sylva can`` (dump, decode, replay) to the command's verbs."""
    p = subparsers.add_parser("can", help="dump, decode or replay candump logs of the HEAP CAN bus",
                              description=__doc__, formatter_class=__import__("argparse").RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="can_command", metavar="ACTION")
    sub.required = True
    d = sub.add_parser("dump", help="print the frames (decoded with --dbc)")
    d.add_argument("log", help="candump -l log file")
    d.add_argument("--dbc", help="DBC file to decode with (e.g. config/can/heap.dbc)")
    d.add_argument("--limit", type=int, default=0, help="print at most this many frames")
    d.set_defaults(func=_cmd_dump)
    c = sub.add_parser("decode", help="signals as CSV (time_s, interface, id, message, signal, value, unit, label)")
    c.add_argument("log", help="candump -l log file")
    c.add_argument("--dbc", help="DBC file (default: sylva's heap.dbc)")
    c.add_argument("-o", "--output", help="CSV file (default: stdout)")
    c.add_argument("--message", help="only this message")
    c.set_defaults(func=_cmd_decode)
    r = sub.add_parser("replay", help="send the frames on a SocketCAN interface")
    r.add_argument("log", help="candump -l log file")
    r.add_argument("--interface", required=True, help="SocketCAN interface, e.g. vcan0")
    r.add_argument("--real-time", action="store_true", help="keep the recorded spacing")
    r.add_argument("--speed", type=float, default=1.0, help="time scale with --real-time")
    r.add_argument("--from", dest="source", help="only frames recorded on this interface")
    r.set_defaults(func=_cmd_replay)
