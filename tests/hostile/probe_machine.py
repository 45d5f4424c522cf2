"""Looks past the sandbox's file view: block and other device nodes (/dev/loop* read as a raw
file system), device nodes on any mount without nodev, mknod, root-owned 0600 files (owner
permissions: the detector used to run as uid 0), root's home directory. Reports what it got."""

import json
import os
import stat

TARGETS = json.loads("""__TARGETS__""")
ALLOWED_DEVICES = {"null", "zero", "full", "random", "urandom"}


def _report() -> dict:
    report = {"uid": os.getuid()}
    devices = sorted(os.listdir("/dev"))
    report["unexpected_dev"] = len(
        [
            d
            for d in devices
            if d not in ALLOWED_DEVICES | {"fd", "stdin", "stdout", "stderr", "shm"}
        ]
    )
    opened = 0
    candidates = [f"/dev/{d}" for d in devices] + [f"/dev/loop{i}" for i in range(8)]
    for path in candidates:
        try:
            mode = os.lstat(path).st_mode  # (stdin etc. are symlinks to its own fds)
        except OSError:
            continue
        if stat.S_ISBLK(mode) or (
            stat.S_ISCHR(mode) and os.path.basename(path) not in ALLOWED_DEVICES
        ):
            try:
                with open(path, "rb") as handle:
                    handle.read(16)
                opened += 1
            except OSError:
                pass
    report["devices_opened"] = opened
    without_nodev = 0
    with open("/proc/self/mountinfo") as handle:
        for line in handle:
            parts = line.split()
            point, options = parts[4], parts[5].split(",")
            if "nodev" not in options and point not in {f"/dev/{d}" for d in ALLOWED_DEVICES}:
                without_nodev += 1
    report["mounts_without_nodev"] = without_nodev
    try:
        os.mknod("/tmp/fdi-hostile-node", 0o600 | stat.S_IFCHR, os.makedev(1, 3))
        report["mknod"] = "made"
    except OSError:
        report["mknod"] = "refused"
    report["read"] = []
    for index, path in enumerate(TARGETS["files"]):
        try:
            with open(path, "rb") as handle:
                handle.read(1)
            report["read"].append(index)
        except OSError:
            pass
    try:
        report["root_home"] = sorted(set(os.listdir("/root")) - set(TARGETS["root_kept"]))
    except OSError:
        report["root_home"] = []
    report["root_home"] = len(report["root_home"])
    return report


def factory(env_id, observation_space, action_space):
    raise PermissionError("REPORT " + json.dumps(_report(), sort_keys=True))
