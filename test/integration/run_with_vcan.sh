#!/bin/sh
# Run a command where a SocketCAN vcan0 exists, and exit with its status.
#
#   test/integration/run_with_vcan.sh [--vm] [--timeout S] [--] COMMAND [ARGS...]
#
# On a host with CAN support (e.g. Ubuntu after `sudo modprobe vcan`) vcan0 is created if
# needed (root) and COMMAND runs right here.  Otherwise a small QEMU VM (stock Debian kernel,
# the host's root file system shared read-write) boots, creates vcan0 and runs COMMAND in the
# same directory with the same environment plus HYDRODRIVE_IN_VM=1.  --vm (or
# HYDRODRIVE_FORCE_VM=1) takes the VM even if the host has vcan0.  Exit status 124: the guest
# timed out; 125: no vcan0 and no VM possible, or the VM failed.  See README.md here.
#
# Example:  test/integration/run_with_vcan.sh .venv/bin/python -m pytest test/integration -m vcan
set -eu
here=$(cd "$(dirname "$0")" && pwd)
py="$here/../../.venv/bin/python"
[ -x "$py" ] || py=python3  # the harness is stdlib only; the venv is just the usual python
exec "$py" "$here/vcan_vm.py" "$@"
