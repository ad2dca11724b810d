"""Run a command where a SocketCAN ``vcan0`` exists: on the host, or in a small QEMU VM.

Integration tests start plant_sim, can_bridge and controller as separate processes talking
over a real SocketCAN ``vcan0``.  A developer's machine usually has it (``sudo modprobe vcan``);
hosts whose kernel has no CAN support at all (some CI sandboxes) get a throw-away VM instead:

* a stock Debian kernel (``linux-image-*-amd64``, fetched with ``apt-get download`` and unpacked,
  never installed) plus a busybox initramfs that loads the virtio/9p/CAN modules,
  creates ``vcan0`` and mounts the host's whole root file system read-write over virtio-9p;
* the command then runs in a chroot of that shared root, so the same venv, the same paths and
  the same working tree are used; its output, exit status and any report files come back
  through the shared file system;
* ``-net none``: the guest has only loopback, so it can never send traffic anywhere.

Stdlib only: ``conftest.py`` and ``run_with_vcan.sh`` import/run it before anything else.

API::

    host_vcan_available(channel="vcan0") -> bool
    vm_possible() -> tuple[bool, str]
    run_in_vm(argv, cwd, env=None, timeout_s=..., on_output=None) -> tuple[int, str]
    in_vm() -> bool
    timeout_scale() -> float

Command line (what ``run_with_vcan.sh`` calls)::

    python vcan_vm.py [--vm] [--timeout S] -- COMMAND [ARGS...]
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import lzma
import os
import re
import shlex
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
CACHE_DIR = Path(os.environ.get("HYDRODRIVE_VM_CACHE", REPO_ROOT / ".cache" / "vcan-vm"))
# s for one guest run (boot included): all vcan tests of a CI run take about 25 min in the guest
DEFAULT_TIMEOUT_S = float(os.environ.get("HYDRODRIVE_VM_TIMEOUT", "2700"))
TIMEOUT_RC = 124  # like timeout(1)
VM_FAILED_RC = 125  # the guest never reported an exit status (boot failure, crash)

# Load order matters: each module only depends on ones before it (insmod does no resolving).
GUEST_MODULES = (
    "virtio_ring", "virtio", "virtio_pci_legacy_dev", "virtio_pci_modern_dev", "virtio_pci",
    "netfs", "fscache", "9pnet", "9pnet_virtio", "9p",
    "can", "can-raw", "can-dev", "vcan",
)
APT_PACKAGES = ("qemu-system-x86", "busybox-static")
NINE_P_TAG = "hostroot"
JOBS_TAG = "jobs"
# Python under TCG runs 5-10x slower than on the host; tests scale their deadlines by this.
VM_TIMEOUT_SCALE = 8.0

# PID 1 of the guest.  It stays in the initramfs (chroot, not switch_root) so that it can still
# power the VM off with busybox once the command is done, whatever the command did.
INIT_SCRIPT = r"""#!/bin/busybox sh
/bin/busybox --install -s /bin
export PATH=/bin
mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev
say() { echo "vcan-vm-init: $*"; }
die() { say "FATAL: $*"; sync; poweroff -f; }
for m in $(cat /modules.order); do insmod "/modules/$m" || die "insmod $m failed"; done
hostname vcan-vm
ip link set lo up || die "lo up failed"
ip link add dev vcan0 type vcan || die "cannot create vcan0"
ip link set up vcan0 || die "cannot set vcan0 up"
job=
for word in $(cat /proc/cmdline); do
    case "$word" in vcanvm_job=*) job="${word#vcanvm_job=}" ;; esac
done
[ -n "$job" ] || die "no vcanvm_job= on the kernel command line"
# The shared root is read-cached in the guest (cache=loose: imports over 9p are several times
# faster); the job directory is not, so the host sees output and status as they are written.
opts=trans=virtio,version=9p2000.L,msize=512000
mount -t 9p -o $opts,cache=loose @TAG@ /newroot || die "9p mount of the host root failed"
mount -t 9p -o $opts,cache=none @JOBTAG@ "/newroot${job%/*}" || die "9p mount of the jobs failed"
mkdir -p /dev/shm /dev/pts
mount -t tmpfs -o mode=1777,size=1g tmpfs /dev/shm || die "tmpfs /dev/shm failed"
mount -t devpts devpts /dev/pts
mkdir -p /dev/shm/tmp && chmod 1777 /dev/shm/tmp
for fs in proc sys dev; do mount --move "/$fs" "/newroot/$fs" || die "moving /$fs failed"; done
say "booted, running $job/run.sh"
chroot /newroot /bin/sh "$job/run.sh"
say "job finished (status $?)"
sync
poweroff -f
""".replace("@TAG@", NINE_P_TAG).replace("@JOBTAG@", JOBS_TAG)


class VmError(RuntimeError):
    """The VM cannot be prepared (missing packages, kernel not obtainable, ...)."""


@dataclass(frozen=True)
class VmAssets:
    qemu: Path
    kernel: Path
    initramfs: Path


def progress(msg: str) -> None:
    """Progress lines go to stderr so that stdout stays the command's own."""
    print(f"vcan-vm: {msg}", file=sys.stderr, flush=True)


def in_vm() -> bool:
    """True inside the guest (run_in_vm sets HYDRODRIVE_IN_VM=1 for the command)."""
    return os.environ.get("HYDRODRIVE_IN_VM") == "1"


def timeout_scale() -> float:
    """Factor for test deadlines: the emulated guest CPU is several times slower."""
    return VM_TIMEOUT_SCALE if in_vm() else 1.0


# --------------------------------------------------------------------------------------------
# Host vcan


def _af_can_supported() -> bool:
    try:
        socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW).close()
    except (AttributeError, OSError):
        return False
    return True


def _ip(*args: str) -> bool:
    ip = shutil.which("ip") or "/usr/sbin/ip"
    try:
        res = subprocess.run([ip, *args], capture_output=True, timeout=10, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0


def host_vcan_available(channel: str = "vcan0") -> bool:
    """True if `channel` exists and is up on this host, creating it if need be (needs root).

    Creating works wherever the kernel has the vcan module (``ip link add`` loads it).
    """
    if not _af_can_supported():
        return False
    sysfs = Path("/sys/class/net") / channel
    if not sysfs.exists() and not _ip("link", "add", "dev", channel, "type", "vcan"):
        return False
    flags = int((sysfs / "flags").read_text(), 16)
    return bool(flags & 0x1) or _ip("link", "set", "up", channel)


# --------------------------------------------------------------------------------------------
# VM assets: Debian packages, kernel, initramfs (all cached under CACHE_DIR)


def _run(cmd: Sequence[str], cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    try:
        return subprocess.run(list(cmd), cwd=cwd, env=env, capture_output=True, text=True,
                              check=False)
    except OSError as exc:  # e.g. no dpkg/apt on this host: a "no", not a crash
        return subprocess.CompletedProcess(list(cmd), 127, "", str(exc))


def _apt_update() -> None:
    progress("apt-get update ...")
    res = _run(["apt-get", "update"])
    if res.returncode != 0:
        raise VmError(f"apt-get update failed:\n{res.stderr.strip()}")


def _apt_retry(cmd: Sequence[str]) -> subprocess.CompletedProcess[str]:
    """Run an apt command; on failure refresh the package lists once and retry.

    Stale lists name versions the mirror no longer has; a fresh host may have no lists at all.
    """
    res = _run(cmd)
    if res.returncode != 0:
        _apt_update()
        res = _run(cmd)
    return res


def _busybox_static() -> Path | None:
    res = _run(["dpkg-query", "-L", "busybox-static"])
    paths = [Path(p) for p in res.stdout.split() if p.endswith("/busybox")]
    return next((p for p in paths if p.is_file()), None) if res.returncode == 0 else None


def _ensure_packages() -> tuple[Path, Path]:
    """qemu-system-x86_64 and a static busybox; apt-get installs them when root."""
    qemu, busybox = shutil.which("qemu-system-x86_64"), _busybox_static()
    if qemu and busybox:
        return Path(qemu), busybox
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        raise VmError("needs Debian packages " + " ".join(APT_PACKAGES)
                      + " (run as root, or: sudo apt-get install --no-install-recommends "
                      + " ".join(APT_PACKAGES) + ")")
    progress("installing " + " ".join(APT_PACKAGES) + " with apt-get ...")
    res = _apt_retry(["apt-get", "install", "-y", "--no-install-recommends",
                      "-o", "DPkg::Lock::Timeout=300", *APT_PACKAGES])  # wait for other apt runs
    qemu, busybox = shutil.which("qemu-system-x86_64"), _busybox_static()
    if res.returncode != 0 or not qemu or not busybox:
        raise VmError(f"apt-get install {' '.join(APT_PACKAGES)} failed:\n{res.stderr.strip()}")
    return Path(qemu), busybox


def _kernel_package() -> str:
    """The versioned image package that the linux-image-amd64 meta-package currently names."""
    for attempt in range(2):
        res = _run(["apt-cache", "depends", "linux-image-amd64"])
        found = re.findall(r"Depends:\s*(linux-image-\S+-amd64)", res.stdout)
        if found:
            return found[0]
        if attempt == 0:
            _apt_update()
    raise VmError("apt-cache knows no linux-image-amd64 (not a Debian host?)")


def _find_module(tree: Path, name: str) -> Path | None:
    for suffix in (".ko", ".ko.xz", ".ko.zst"):
        hits = sorted(tree.rglob(name + suffix))
        if hits:
            return hits[0]
    return None


def _has_pvh_note(elf: bytes) -> bool:
    """True if this x86-64 ELF has the Xen PVH entry note that qemu needs to boot it directly."""
    phoff, phentsize, phnum = struct.unpack_from("<Q", elf, 32)[0], *struct.unpack_from(
        "<HH", elf, 54)
    for i in range(phnum):
        p_type, _, p_offset, _, _, p_filesz = struct.unpack_from("<IIQQQQ", elf,
                                                                 phoff + i * phentsize)
        pos, end = p_offset, p_offset + p_filesz
        while p_type == 4 and pos + 12 <= end:  # PT_NOTE: walk its notes
            namesz, descsz, n_type = struct.unpack_from("<III", elf, pos)
            name = elf[pos + 12:pos + 12 + namesz].rstrip(b"\0")
            if name == b"Xen" and n_type == 18:  # XEN_ELFNOTE_PHYS32_ENTRY
                return True
            pos += 12 + (namesz + 3) // 4 * 4 + (descsz + 3) // 4 * 4
    return False


def _uncompressed_pvh_kernel(bzimage: bytes) -> bytes | None:
    """The vmlinux inside an xz- or gzip-compressed bzImage, if it can be booted via PVH.

    Under TCG the kernel's own decompressor takes ~3 s of every boot; qemu can start an
    uncompressed kernel with a PVH note directly, so we decompress it once, here.
    """
    for magic, make in ((b"\xfd7zXZ\x00", lambda: lzma.LZMADecompressor(lzma.FORMAT_XZ)),
                        (b"\x1f\x8b\x08\x00", lambda: zlib.decompressobj(31))):
        start = bzimage.find(magic)
        if start < 0:
            continue
        try:
            elf = make().decompress(bzimage[start:])
        except (lzma.LZMAError, zlib.error):
            continue
        if elf[:5] == b"\x7fELF\x02" and _has_pvh_note(elf):
            return elf
    return None


def _extract_kernel(deb: Path, dest: Path) -> None:
    """Keep only the kernel image(s) and the modules the guest needs (the tree is ~400 MB)."""
    progress(f"unpacking {deb.name} ...")
    with tempfile.TemporaryDirectory(dir=CACHE_DIR) as tmp:
        res = _run(["dpkg-deb", "-x", str(deb), tmp])
        if res.returncode != 0:
            raise VmError(f"dpkg-deb -x {deb} failed:\n{res.stderr.strip()}")
        root = Path(tmp)
        vmlinuz = sorted((root / "boot").glob("vmlinuz-*"))
        if not vmlinuz:
            raise VmError(f"{deb.name} has no /boot/vmlinuz-*")
        staging = Path(tmp) / "out"
        (staging / "modules").mkdir(parents=True)
        shutil.copy2(vmlinuz[0], staging / "vmlinuz")
        vmlinux = _uncompressed_pvh_kernel(vmlinuz[0].read_bytes())
        if vmlinux is not None:
            (staging / "vmlinux").write_bytes(vmlinux)
        for name in GUEST_MODULES:
            src = _find_module(root / "lib" / "modules", name) or _find_module(
                root / "usr" / "lib" / "modules", name)
            if src is None:
                progress(f"module {name} not in {deb.name}: assuming it is built in")
                continue
            # insmod cannot read compressed modules: decompress here, on the host.
            data = src.read_bytes()
            if src.name.endswith(".xz"):
                data = lzma.decompress(data)
            elif src.name.endswith(".zst"):
                raise VmError(f"{src.name}: zstd-compressed modules are not supported")
            (staging / "modules" / f"{name}.ko").write_bytes(data)
        try:
            staging.rename(dest)  # atomic: a half-extracted kernel is never used
        except OSError:
            if not (dest / "vmlinuz").exists():  # else a concurrent run was just faster
                raise


def _ensure_kernel() -> Path:
    """Directory with vmlinuz + modules/; a cached one is used without asking apt anything."""
    cached = sorted(CACHE_DIR.glob("kernel-*/vmlinuz"))
    if cached:
        return cached[-1].parent
    pkg = _kernel_package()
    debs = CACHE_DIR / "debs"
    debs.mkdir(parents=True, exist_ok=True)
    deb = next(iter(sorted(debs.glob(f"{pkg}_*.deb"))), None)
    if deb is None:
        progress(f"downloading kernel package {pkg} (apt-get download) ...")
        res = _run(["apt-get", "download", pkg], cwd=debs)
        if res.returncode != 0:  # stale lists: refresh, the meta-package may name a newer one
            _apt_update()
            pkg = _kernel_package()
            res = _run(["apt-get", "download", pkg], cwd=debs)
        deb = next(iter(sorted(debs.glob(f"{pkg}_*.deb"))), None)
        if res.returncode != 0 or deb is None:
            raise VmError(f"apt-get download {pkg} failed:\n{res.stderr.strip()}")
    dest = CACHE_DIR / ("kernel-" + pkg.removeprefix("linux-image-"))
    _extract_kernel(deb, dest)
    return dest


def _cpio_entry(name: str, mode: int, data: bytes = b"", rdev: tuple[int, int] = (0, 0),
                ino: int = 0) -> bytes:
    """One record of a 'newc' cpio archive, the format the kernel unpacks as initramfs."""
    fields = (ino, mode, 0, 0, 1, 0, len(data), 0, 0, rdev[0], rdev[1], len(name) + 1, 0)
    head = b"070701" + b"".join(b"%08x" % f for f in fields) + name.encode() + b"\0"
    pad = lambda n: b"\0" * (-n % 4)  # noqa: E731 - records are 4-byte aligned
    return head + pad(len(head)) + data + pad(len(data))


def _build_initramfs(busybox: Path, kernel_dir: Path) -> bytes:
    modules = [kernel_dir / "modules" / f"{m}.ko" for m in GUEST_MODULES]
    modules = [m for m in modules if m.exists()]
    entries: list[tuple[str, int, bytes, tuple[int, int]]] = [
        (d, 0o40755, b"", (0, 0))
        for d in ("bin", "dev", "proc", "sys", "newroot", "modules")
    ]
    # The kernel opens /dev/console for init's stdio before init can mount devtmpfs.
    entries.append(("dev/console", 0o20600, b"", (5, 1)))
    entries.append(("bin/busybox", 0o100755, busybox.read_bytes(), (0, 0)))
    entries.append(("init", 0o100755, INIT_SCRIPT.encode(), (0, 0)))
    order = "".join(f"{m.name}\n" for m in modules)
    entries.append(("modules.order", 0o100644, order.encode(), (0, 0)))
    entries += [(f"modules/{m.name}", 0o100644, m.read_bytes(), (0, 0)) for m in modules]
    out = [_cpio_entry(n, mode, data, rdev, ino) for ino, (n, mode, data, rdev)
           in enumerate(entries, start=1)]
    return b"".join(out) + _cpio_entry("TRAILER!!!", 0)


def _ensure_initramfs(busybox: Path, kernel_dir: Path) -> Path:
    """Built in memory each time (milliseconds); rewritten only when its content changed."""
    data = gzip.compress(_build_initramfs(busybox, kernel_dir), compresslevel=1, mtime=0)
    path = kernel_dir / "initramfs.cpio.gz"
    if not path.exists() or hashlib.sha256(path.read_bytes()).digest() != hashlib.sha256(
            data).digest():
        progress(f"building initramfs {path}")
        tmp = path.with_suffix(f".tmp{os.getpid()}")
        tmp.write_bytes(data)
        tmp.replace(path)
    return path


def prepare_vm() -> VmAssets:
    """Install/download/build whatever is missing; raises VmError with the reason."""
    if sys.platform != "linux" or os.uname().machine != "x86_64":
        raise VmError("the vcan VM needs an x86_64 Linux host")
    CACHE_DIR.mkdir(parents=True, exist_ok=True)
    qemu, busybox = _ensure_packages()
    kernel_dir = _ensure_kernel()
    kernel = kernel_dir / "vmlinux"
    if not kernel.exists():  # no PVH-bootable kernel inside: let the bzImage decompress itself
        kernel = kernel_dir / "vmlinuz"
    return VmAssets(qemu, kernel, _ensure_initramfs(busybox, kernel_dir))


def vm_possible() -> tuple[bool, str]:
    """(True, "") if a vcan VM can run here, after preparing it; else (False, why not).

    HYDRODRIVE_NO_VM=1 says no without looking (for machines that should never boot one).
    """
    if os.environ.get("HYDRODRIVE_NO_VM") == "1":
        return False, "HYDRODRIVE_NO_VM=1"
    try:
        prepare_vm()
    except VmError as exc:
        return False, str(exc)
    return True, ""


# --------------------------------------------------------------------------------------------
# Running a command in the guest


def _job_script(job: Path, argv: Sequence[str], cwd: Path, env: Mapping[str, str]) -> str:
    """The guest side of one job, run by /bin/sh of the shared host root."""
    q = shlex.quote
    env_args = " ".join(q(f"{k}={v}") for k, v in env.items())
    return (
        "#!/bin/sh\n# generated by vcan_vm.py; runs inside the guest\n"
        "PATH=/usr/sbin:/usr/bin:/sbin:/bin; export PATH\n"
        f": > {q(str(job / 'started'))}\n"
        f"cd {q(str(cwd))} || {{ echo 126 > {q(str(job / 'rc'))}; exit; }}\n"
        f"env -i {env_args} {' '.join(q(a) for a in argv)}"
        f" < /dev/null > {q(str(job / 'output.log'))} 2>&1\n"
        f"echo $? > {q(str(job / 'rc.tmp'))} && mv {q(str(job / 'rc.tmp'))} {q(str(job / 'rc'))}\n"
    )


def _guest_env(env: Mapping[str, str] | None) -> dict[str, str]:
    out = dict(os.environ if env is None else env)
    out.update({
        "HYDRODRIVE_IN_VM": "1",
        "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
        # Guest-local scratch space: fast, and no sockets/locks on the 9p share.
        "TMPDIR": "/dev/shm/tmp",
    })
    out.setdefault("ROS_DOMAIN_ID", "0")
    return out


def _qemu_cmd(assets: VmAssets, job: Path) -> list[str]:
    return [
        str(assets.qemu), "-accel", "tcg,thread=multi", "-cpu", "max", "-m", "2048", "-smp", "2",
        "-nographic", "-no-reboot", "-net", "none",
        "-kernel", str(assets.kernel), "-initrd", str(assets.initramfs),
        "-append", f"console=ttyS0 quiet loglevel=3 panic=-1 vcanvm_job={job}",
        "-fsdev", "local,id=r,path=/,security_model=none,multidevs=remap",
        "-device", f"virtio-9p-pci,fsdev=r,mount_tag={NINE_P_TAG}",
        "-fsdev", f"local,id=j,path={job.parent},security_model=none",
        "-device", f"virtio-9p-pci,fsdev=j,mount_tag={JOBS_TAG}",
    ]


class _Tail:
    """Follows a file that the guest appends to, handing on complete lines."""

    def __init__(self, path: Path, on_line: Callable[[str], None] | None) -> None:
        self.path, self.on_line, self.pos, self.buf, self.text = path, on_line, 0, "", []

    def poll(self, final: bool = False) -> None:
        try:
            with self.path.open("rb") as f:
                f.seek(self.pos)
                chunk = f.read()
        except FileNotFoundError:
            return
        self.pos += len(chunk)
        self.buf += chunk.decode("utf-8", "replace")
        *lines, self.buf = self.buf.split("\n")
        if final and self.buf:
            lines, self.buf = [*lines, self.buf], ""
        for line in lines:
            self.text.append(line + "\n")
            if self.on_line:
                self.on_line(line)


def _console_tail(job: Path, n: int = 40) -> str:
    try:
        lines = (job / "console.log").read_text(errors="replace").splitlines()
    except FileNotFoundError:
        return "(no console output)"
    ansi = re.compile(r"\x1b(\[[0-9;?]*[A-Za-z]|c)")  # SeaBIOS clears the screen
    return "\n".join(ansi.sub("", line).rstrip("\r") for line in lines[-n:])


def _prune_jobs(jobs: Path, max_age_s: float = 86400.0) -> None:
    """Failed jobs are kept for a post-mortem, but not forever."""
    for job in jobs.glob("job-*"):
        if time.time() - job.stat().st_mtime > max_age_s:
            shutil.rmtree(job, ignore_errors=True)


def run_in_vm(argv: Sequence[str], cwd: str | Path, env: Mapping[str, str] | None = None,
              timeout_s: float = DEFAULT_TIMEOUT_S,
              on_output: Callable[[str], None] | None = None) -> tuple[int, str]:
    """Boot the VM, run `argv` in `cwd` with `env` (default: this process's) plus
    HYDRODRIVE_IN_VM=1, and return (exit status, combined stdout+stderr).

    `on_output` gets each output line as the guest writes it.  If the guest is not done after
    `timeout_s` (boot included), it is killed and TIMEOUT_RC is returned; if it ends without
    an exit status, VM_FAILED_RC.  Both add an explanation and the console tail to the output.
    Raises VmError if the VM cannot be prepared.
    """
    assets = prepare_vm()
    jobs = CACHE_DIR / "jobs"
    jobs.mkdir(parents=True, exist_ok=True)
    _prune_jobs(jobs)
    job = Path(tempfile.mkdtemp(prefix="job-", dir=jobs))
    if re.search(r"\s", str(job)):
        raise VmError(f"{job}: the path must not contain white space (kernel command line)")
    (job / "run.sh").write_text(_job_script(job, argv, Path(cwd).resolve(), _guest_env(env)))
    rc, text = _boot_and_wait(assets, job, timeout_s, on_output)
    if rc in (TIMEOUT_RC, VM_FAILED_RC):
        return rc, text  # keep the job directory for a post-mortem
    shutil.rmtree(job, ignore_errors=True)
    return rc, text


def _boot_and_wait(assets: VmAssets, job: Path, timeout_s: float,
                   on_output: Callable[[str], None] | None) -> tuple[int, str]:
    progress(f"booting QEMU VM (TCG, job {job.name}, timeout {timeout_s:.0f} s) ...")
    t0 = time.monotonic()
    tail, booted = _Tail(job / "output.log", on_output), False
    with (job / "console.log").open("wb") as console:
        proc = subprocess.Popen(_qemu_cmd(assets, job), stdin=subprocess.DEVNULL,
                                stdout=console, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            while proc.poll() is None and time.monotonic() - t0 < timeout_s:
                time.sleep(0.1)
                if not booted and (job / "started").exists():
                    booted = True
                    progress(f"guest up after {time.monotonic() - t0:.1f} s")
                tail.poll()
        finally:
            timed_out = proc.poll() is None
            if timed_out:
                proc.kill()
            proc.wait()
    tail.poll(final=True)
    text, elapsed = "".join(tail.text), time.monotonic() - t0
    if timed_out:
        msg = (f"vcan-vm: TIMEOUT: guest killed after {timeout_s:.0f} s "
               f"(job dir {job}); last console lines:\n{_console_tail(job)}")
        progress(msg.removeprefix("vcan-vm: "))
        return TIMEOUT_RC, text + "\n" + msg + "\n"
    try:
        rc = int((job / "rc").read_text().strip())
    except (FileNotFoundError, ValueError):
        msg = (f"vcan-vm: FAILED: the VM stopped after {elapsed:.1f} s without an exit status "
               f"(qemu status {proc.returncode}, job dir {job}); last console lines:\n"
               f"{_console_tail(job)}")
        progress(msg.removeprefix("vcan-vm: "))
        return VM_FAILED_RC, text + "\n" + msg + "\n"
    progress(f"guest finished with status {rc} after {elapsed:.1f} s")
    return rc, text


# --------------------------------------------------------------------------------------------
# Command line


def main(args: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description="Run COMMAND with a vcan0: on this host if possible, else in a QEMU VM.")
    parser.add_argument("--vm", action="store_true", default=os.environ.get(
        "HYDRODRIVE_FORCE_VM") == "1", help="use the VM even if this host has vcan0")
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT_S,
                        help="seconds before the guest is killed (default %(default)s)")
    parser.add_argument("command", nargs=argparse.REMAINDER)
    opts = parser.parse_args(args)
    command = opts.command[1:] if opts.command[:1] == ["--"] else opts.command
    if not command:
        parser.error("no COMMAND given")
    if not opts.vm and (in_vm() or host_vcan_available()):
        return subprocess.call(command)
    ok, why = vm_possible()
    if not ok:
        progress(f"no vcan0 on this host and no VM possible: {why}")
        return VM_FAILED_RC
    rc, _ = run_in_vm(command, os.getcwd(), timeout_s=opts.timeout,
                      on_output=lambda line: print(line, flush=True))
    return rc


if __name__ == "__main__":
    sys.exit(main())
