"""tests/can/run_in_vcan_vm.sh itself: a command with quotes, parentheses, $ and spaces
reaches the guest unchanged and its exit code comes back; a guest whose init breaks is a
failure (exit 1), not a skip; only a machine that cannot boot the guest skips (77, naming
what is missing). Each boot is about 30 s of a TCG guest."""
import glob
import os
import shutil
import subprocess

import pytest

SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "run_in_vcan_vm.sh")


def _missing():
    """What of the guest's prerequisites this machine lacks (empty: it can boot the guest,
    so a skip of the script is a failure of the test)."""
    missing = []
    if not shutil.which("qemu-system-x86_64"):
        missing.append("qemu-system-x86_64 (qemu-system-x86)")
    if not os.access("/bin/busybox", os.X_OK):
        missing.append("/bin/busybox (busybox-static)")
    if not any(os.path.exists("/lib/modules/{}/kernel/drivers/net/can/vcan.ko".format(k[len("/boot/vmlinuz-"):]))
               for k in glob.glob("/boot/vmlinuz-*")):
        missing.append("a /boot/vmlinuz-* with CAN modules (linux-image-amd64)")
    return missing


def _needs_guest():
    if _missing():
        pytest.skip("this machine cannot boot the guest: lacks " + ", ".join(_missing()))


def _is_static_elf(path):
    """A 64-bit little-endian ELF without a PT_INTERP program header (no dynamic loader)."""
    import struct

    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError:
        return False
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        return False
    phoff, = struct.unpack_from("<Q", data, 0x20)
    phentsize, phnum = struct.unpack_from("<HH", data, 0x36)
    return all(struct.unpack_from("<I", data, phoff + k * phentsize)[0] != 3 for k in range(phnum))


def run_vm(*command, env=None):
    return subprocess.run(["sh", SCRIPT, "--timeout", "150", "--"] + list(command), capture_output=True, text=True,
                          env=dict(os.environ, **(env or {})), timeout=200)


def test_a_command_with_quotes_and_parentheses_runs_and_returns_its_exit_code(tmp_path):
    _needs_guest()
    r = run_vm("sh", "-c", 'echo "quoted (parens) $1 it\'s $((2 * 3))"; exit 3', "arg0", "a \"b\" (c)")
    assert r.returncode == 3, r.stdout[-2000:] + r.stderr
    assert 'quoted (parens) a "b" (c) it\'s 6' in r.stdout


def test_a_guest_whose_init_breaks_is_a_failure_not_a_skip():
    # A static binary that is not busybox as the initramfs' /bin/busybox: the kernel boots,
    # runs /init through it, init exits and the kernel panics.
    ldconfig = "/sbin/ldconfig"
    if not _is_static_elf(ldconfig):
        pytest.skip("{} is not a static x86-64 binary here".format(ldconfig))
    _needs_guest()
    r = run_vm("true", env={"SYLVA_BUSYBOX": ldconfig})
    assert r.returncode == 1, r.stdout[-2000:] + r.stderr
    assert "FAIL: the guest booted but its init script did not run" in r.stderr


def test_a_machine_that_cannot_boot_the_guest_skips_naming_what_is_missing(tmp_path):
    r = run_vm("true", env={"SYLVA_QEMU": str(tmp_path / "no-qemu")})
    assert r.returncode == 77 and "SKIP:" in r.stderr and "no-qemu" in r.stderr, r.stderr
    r = run_vm("true", env={"SYLVA_BUSYBOX": str(tmp_path / "no-busybox")})
    assert r.returncode == 77 and "no-busybox" in r.stderr and "busybox-static" in r.stderr, r.stderr
