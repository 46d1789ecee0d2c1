#!/bin/sh
# Runs a command inside a Debian kernel booted under qemu that has a real Linux CAN
# stack (can, can-raw, vcan), with two virtual CAN interfaces vcan0 and vcan1 up.
# The host's root file system is shared read-only over 9p and the command runs
# chrooted into it, so host binaries (the test executable, its shared libraries,
# can-utils) work unchanged; scratch files go to a fresh tmpfs on /run/sylva-tmp (TMPDIR).
#
# Usage: run_in_vcan_vm.sh [--timeout S] [--workdir DIR] -- COMMAND [ARGS...]
# The command and its arguments reach the guest unchanged (quotes, parentheses, $, spaces).
# Exit code: the command's exit code inside the guest; 77 (CTest SKIP_RETURN_CODE, with a
# SKIP: line naming what is missing) only when this machine cannot boot the guest: qemu,
# busybox, the kernel or its CAN/9p modules missing, qemu not starting, or the guest
# without 9p or vcan; 124 when the guest did not finish within the timeout; 1 when the
# guest booted but its init broke or finished without the command's exit code.
# It installs nothing: needs qemu-system-x86, busybox-static and linux-image-amd64.
set -u

timeout_s=120
workdir=""
while [ $# -gt 0 ]; do
  case "$1" in
    --timeout) timeout_s="$2"; shift 2 ;;
    --workdir) workdir="$2"; shift 2 ;;
    --) shift; break ;;
    *) break ;;
  esac
done
if [ $# -eq 0 ]; then
  echo "usage: $0 [--timeout S] [--workdir DIR] -- COMMAND [ARGS...]" >&2
  exit 2
fi

skip() { echo "SKIP: $*" >&2; exit 77; }

QEMU="${SYLVA_QEMU:-$(command -v qemu-system-x86_64 || true)}"
[ -n "$QEMU" ] || skip "qemu-system-x86_64 not found (Debian package qemu-system-x86)"
[ -x "$QEMU" ] || skip "$QEMU is not an executable file (Debian package qemu-system-x86)"
BUSYBOX="${SYLVA_BUSYBOX:-/bin/busybox}"
[ -x "$BUSYBOX" ] || skip "$BUSYBOX not found (Debian package busybox-static)"
# busybox must be static: the initramfs has no libc.
if command -v file >/dev/null 2>&1 && file -L "$BUSYBOX" | grep -q "dynamically linked"; then
  skip "$BUSYBOX is dynamically linked (install busybox-static)"
fi

# A kernel that ships the CAN modules: the newest /boot/vmlinuz-* with a module tree.
KERNEL="${SYLVA_VM_KERNEL:-}"
KVER=""
if [ -z "$KERNEL" ]; then
  for k in $(ls -1 /boot/vmlinuz-* 2>/dev/null | sort -rV); do
    v="${k#/boot/vmlinuz-}"
    if [ -f "/lib/modules/$v/kernel/drivers/net/can/vcan.ko" ]; then KERNEL="$k"; KVER="$v"; break; fi
  done
else
  KVER="${KERNEL##*/vmlinuz-}"
fi
[ -n "$KERNEL" ] && [ -r "$KERNEL" ] || skip "no readable /boot/vmlinuz-* with CAN modules (Debian package linux-image-amd64)"
MODDIR="/lib/modules/$KVER/kernel"
# Load order matters: each module after its dependencies (from modules.dep of 6.1).
MODULES="drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko net/can/can.ko net/can/can-raw.ko
drivers/virtio/virtio_ring.ko drivers/virtio/virtio.ko drivers/virtio/virtio_pci_legacy_dev.ko
drivers/virtio/virtio_pci_modern_dev.ko drivers/virtio/virtio_pci.ko net/9p/9pnet.ko
net/9p/9pnet_virtio.ko fs/netfs/netfs.ko fs/fscache/fscache.ko fs/9p/9p.ko"
for m in $MODULES; do
  [ -f "$MODDIR/$m" ] || skip "kernel module $MODDIR/$m missing (compressed or not shipped by $KERNEL)"
done

tmp="$(mktemp -d "${TMPDIR:-/tmp}/sylva-vcan-vm.XXXXXX")" || exit 1
trap 'rm -rf "$tmp"' EXIT INT TERM
root="$tmp/root"
mkdir -p "$root/bin" "$root/mods" "$root/proc" "$root/sys" "$root/dev" "$root/host"
cp "$BUSYBOX" "$root/bin/busybox"
for m in $MODULES; do cp "$MODDIR/$m" "$root/mods/"; done

# The command goes to the guest as a script file of its own, each argument single-quoted
# (a ' inside one becomes '\''), so quotes, parentheses, $ and spaces in it reach the
# command unchanged; the init script never contains the command's text.
quote() { printf "'%s'" "$(printf "%s" "$1" | sed "s/'/'\\\\''/g")"; }
[ -n "$workdir" ] || workdir="$(pwd)"
{
  printf "cd %s 2>/dev/null || cd /run/sylva-tmp\n" "$(quote "$workdir")"
  printf "exec"
  for a in "$@"; do printf " %s" "$(quote "$a")"; done
  printf "\n"
} > "$root/command.sh"

# Every line the guest's init prints starts with SYLVA_VM (the host tells from them how far
# the guest got); the first one shows that the kernel booted and ran this script.
cat > "$root/init" <<INIT
#!/bin/busybox sh
echo "SYLVA_VM: init started"
/bin/busybox mount -t proc proc /proc
/bin/busybox mount -t sysfs sys /sys
/bin/busybox mount -t devtmpfs dev /dev
for m in $(for m in $MODULES; do printf "%s " "${m##*/}"; done); do
  /bin/busybox insmod /mods/\$m || echo "SYLVA_VM: insmod \$m failed"
done
if ! /bin/busybox mount -t 9p -o trans=virtio,version=9p2000.L,ro,cache=loose hostroot /host; then
  echo "SYLVA_VM: cannot boot here: the 9p mount of the host's root failed"; echo "SYLVA_VM_EXIT=77"; /bin/busybox poweroff -f
fi
/bin/busybox mount -t proc proc /host/proc
/bin/busybox mount -t sysfs sys /host/sys
/bin/busybox mount -t devtmpfs dev /host/dev
# Scratch space on /run, not over /tmp: the source and build trees may live under /tmp
# (CI clones there) and a tmpfs on /tmp would hide them.
/bin/busybox mount -t tmpfs run /host/run
/bin/busybox mkdir -p /host/run/sylva-tmp
/bin/busybox cp /command.sh /host/run/sylva-tmp/sylva-command.sh
/bin/busybox chroot /host /bin/sh -c 'ip link add dev vcan0 type vcan && ip link set up vcan0 && ip link add dev vcan1 type vcan && ip link set up vcan1' \
  || { echo "SYLVA_VM: cannot boot here: the vcan setup failed"; echo "SYLVA_VM_EXIT=77"; /bin/busybox poweroff -f; }
echo "SYLVA_VM: vcan0 vcan1 up, running the command"
/bin/busybox chroot /host /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin HOME=/run/sylva-tmp TMPDIR=/run/sylva-tmp TEST_TMPDIR=/run/sylva-tmp \
  /bin/sh /run/sylva-tmp/sylva-command.sh 2>&1
echo "SYLVA_VM_EXIT=\$?"
/bin/busybox poweroff -f
INIT
chmod +x "$root/init"
(cd "$root" && find . | cpio -o -H newc --quiet | gzip -1) > "$tmp/initramfs.gz" || skip "cannot build the initramfs (cpio/gzip missing)"

log="$tmp/console.log"
# -accel tcg: no KVM on this machine; the guest's serial console carries its output.
timeout --kill-after=5 "$timeout_s" "$QEMU" -accel tcg -m 512M -smp 1 -nographic -no-reboot \
  -kernel "$KERNEL" -initrd "$tmp/initramfs.gz" \
  -append "console=ttyS0 quiet loglevel=3 panic=-1 rdinit=/init" \
  -virtfs "local,path=/,mount_tag=hostroot,security_model=none,readonly=on,multidevs=remap" \
  -nic none -monitor none -serial stdio -display none </dev/null >"$log" 2>&1
qrc=$?
tr -d '\r' < "$log" | grep -v '^SYLVA_VM_EXIT=' 
rc=$(tr -d '\r' < "$log" | sed -n 's/^SYLVA_VM_EXIT=\([0-9]*\).*/\1/p' | tail -n 1)
why=$(tr -d '\r' < "$log" | sed -n 's/^SYLVA_VM: cannot boot here: //p' | tail -n 1)
if [ "$rc" = 77 ] && [ -n "$why" ]; then
  skip "the guest lacks what the tests need: $why"
fi
if [ -n "$rc" ]; then
  exit "$rc"
fi
if [ "$qrc" -eq 124 ] || [ "$qrc" -eq 137 ]; then
  echo "FAIL: the guest did not finish within ${timeout_s} s" >&2
  exit 124
fi
if ! grep -q "SYLVA_VM:" "$log"; then
  # qemu ran the guest to its end (a panic reboots, -no-reboot then exits 0) but the init
  # script never printed: the guest booted and its init broke. That is a failure, not a skip.
  if [ "$qrc" -eq 0 ] || tr -d '\r' < "$log" | grep -q "Kernel panic"; then
    echo "FAIL: the guest booted but its init script did not run (qemu exit $qrc); the console above says why" >&2
    exit 1
  fi
  skip "qemu could not start or boot $KERNEL (exit $qrc): $(tr -d '\r' < "$log" | tail -n 3 | tr '\n' ' ')"
fi
echo "FAIL: the guest ran but finished without reporting an exit code (qemu exit $qrc): the init script or the command broke" >&2
exit 1
