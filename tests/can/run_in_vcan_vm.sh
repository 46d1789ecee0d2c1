#!/bin/sh
# Runs a command inside a Debian kernel booted under qemu that has a real Linux CAN
# stack (can, can-raw, vcan), with two virtual CAN interfaces vcan0 and vcan1 up.
# The host's root file system is shared read-only over 9p and the command runs
# chrooted into it, so host binaries (the test executable, its shared libraries,
# can-utils) work unchanged; scratch files go to a fresh tmpfs on /run/sylva-tmp (TMPDIR).
#
# Usage: run_in_vcan_vm.sh [--timeout S] [--workdir DIR] -- COMMAND [ARGS...]
# Exit code: the command's exit code inside the guest; 77 (CTest SKIP_RETURN_CODE)
# only when qemu, busybox, the kernel or its CAN/9p modules are missing or qemu cannot
# start; 124 when the guest did not finish within the timeout.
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

# The command, quoted for the guest shell.
cmd=""
for a in "$@"; do
  q=$(printf "%s" "$a" | sed "s/'/'\\\\''/g")
  cmd="$cmd '$q'"
done
[ -n "$workdir" ] || workdir="$(pwd)"

cat > "$root/init" <<INIT
#!/bin/busybox sh
/bin/busybox mount -t proc proc /proc
/bin/busybox mount -t sysfs sys /sys
/bin/busybox mount -t devtmpfs dev /dev
for m in $(for m in $MODULES; do printf "%s " "${m##*/}"; done); do
  /bin/busybox insmod /mods/\$m || echo "SYLVA_VM: insmod \$m failed"
done
if ! /bin/busybox mount -t 9p -o trans=virtio,version=9p2000.L,ro,cache=loose hostroot /host; then
  echo "SYLVA_VM: 9p mount failed"; echo "SYLVA_VM_EXIT=77"; /bin/busybox poweroff -f
fi
/bin/busybox mount -t proc proc /host/proc
/bin/busybox mount -t sysfs sys /host/sys
/bin/busybox mount -t devtmpfs dev /host/dev
# Scratch space on /run, not over /tmp: the source and build trees may live under /tmp
# (CI clones there) and a tmpfs on /tmp would hide them.
/bin/busybox mount -t tmpfs run /host/run
/bin/busybox mkdir -p /host/run/sylva-tmp
/bin/busybox chroot /host /bin/sh -c 'ip link add dev vcan0 type vcan && ip link set up vcan0 && ip link add dev vcan1 type vcan && ip link set up vcan1' \
  || { echo "SYLVA_VM: vcan setup failed"; echo "SYLVA_VM_EXIT=77"; /bin/busybox poweroff -f; }
echo "SYLVA_VM: vcan0 vcan1 up, running:$cmd"
/bin/busybox chroot /host /usr/bin/env -i PATH=/usr/local/bin:/usr/bin:/bin:/usr/sbin:/sbin HOME=/run/sylva-tmp TMPDIR=/run/sylva-tmp TEST_TMPDIR=/run/sylva-tmp \
  /bin/sh -c "cd '$workdir' 2>/dev/null || cd /run/sylva-tmp; exec $cmd" 2>&1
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
if [ -n "$rc" ]; then
  exit "$rc"
fi
if [ "$qrc" -eq 124 ] || [ "$qrc" -eq 137 ]; then
  echo "FAIL: the guest did not finish within ${timeout_s} s" >&2
  exit 124
fi
if ! grep -q "SYLVA_VM:" "$log"; then
  skip "qemu could not start or boot the kernel (exit $qrc)"
fi
echo "FAIL: the guest finished without reporting an exit code (qemu exit $qrc)" >&2
exit 1
