"""Checks that two candump logs hold the same frames, read with python-can's
CanutilsLogReader (the reader Debian's python3-can ships). Time stamps and interface
names are ignored (canplayer re-times and re-routes the frames).

Usage: interop_check.py ORIGINAL.log REPLAYED.log
"""
import sys

import can


def frames(path):
    out = []
    for msg in can.CanutilsLogReader(path):
        if msg.is_error_frame:
            continue
        out.append((msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.is_fd,
                    msg.bitrate_switch, bytes(msg.data)))
    return out


def main(argv):
    a, b = frames(argv[1]), frames(argv[2])
    if not a:
        print("FAIL: no frames in", argv[1])
        return 1
    if a != b:
        n = min(len(a), len(b))
        first = next((i for i in range(n) if a[i] != b[i]), n)
        print("FAIL: {} frames in {}, {} in {}; first difference at frame {}".format(len(a), argv[1], len(b), argv[2], first))
        return 1
    print("interop OK: python-can reads the same {} frames from the sylva log and the canplayer/candump replay".format(len(a)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
