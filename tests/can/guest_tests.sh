#!/bin/sh
# Runs inside the qemu guest (see run_in_vcan_vm.sh) with vcan0 and vcan1 up:
#  1. the SocketCAN and HeapCanMachine tests (test_hardware_vcan) on vcan0;
#  2. interoperability: the candump log that sylva recorded of a HEAP session is replayed by
#     can-utils' canplayer onto vcan1 while candump records vcan1, and python-can reads both
#     logs: the frames must be the same;
#  3. the Python machine interface: one script drives the simulated machine and HeapCanMachine
#     on vcan0 (same_script_check.py), when the build has the Python package (./python, the
#     guest starts in the build directory).
# Usage: guest_tests.sh TEST_HARDWARE_VCAN_BINARY SOURCE_DIR PYTHON
set -u
bin="$1"; src="$2"; py="${3:-/usr/bin/python3}"
rc=0
export SYLVA_REQUIRE_VCAN=1 SYLVA_KEEP_LOG="${TMPDIR:-/tmp}"/sylva_session.log
"$bin" --gtest_filter='SocketCan*:HeapCanMachineVcan*' --gtest_brief=1 || rc=1
if [ ! -s "${TMPDIR:-/tmp}"/sylva_session.log ]; then
  echo "FAIL: the HEAP session log was not written"; exit 1
fi
if command -v canplayer >/dev/null 2>&1 && command -v candump >/dev/null 2>&1; then
  candump -L vcan1 > "${TMPDIR:-/tmp}"/replayed.log &
  dump=$!
  sleep 0.3
  # With the recorded timing (back to back, candump's socket buffer overflows under TCG);
  # vcan1=vcan0 maps the recorded interface.
  canplayer -I "${TMPDIR:-/tmp}"/sylva_session.log vcan1=vcan0 || { echo "FAIL: canplayer"; rc=1; }
  sleep 0.5
  kill $dump 2>/dev/null
  wait $dump 2>/dev/null
  "$py" "$src/tests/can/interop_check.py" "${TMPDIR:-/tmp}"/sylva_session.log "${TMPDIR:-/tmp}"/replayed.log || rc=1
else
  echo "FAIL: can-utils (canplayer, candump) missing in the guest"; rc=1
fi
if [ -f python/sylva/__init__.py ]; then
  PYTHONPATH="$(pwd)/python" MPLBACKEND=Agg "$py" "$src/tests/can/same_script_check.py" "$src" || rc=1
else
  echo "note: no Python package in $(pwd)/python (bindings not built): the Python machine script is not run"
fi
exit $rc
