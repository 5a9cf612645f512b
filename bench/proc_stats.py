# SPDX-License-Identifier: GPL-3.0-or-later
"""What the benchmark scripts read of a running process (/proc), and their percentile."""
import glob
import os
import socket


def cpu_seconds(pid):
    """User + system CPU of the whole process (every thread), /proc/PID/stat."""
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def hwm_mb(pid):
    """The process's peak RSS (VmHWM) since it started or since reset_hwm."""
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return 0.0


def reset_hwm(pid):
    """Resets VmHWM to the current RSS (writes 5 to /proc/PID/clear_refs); False if not allowed."""
    try:
        with open(f"/proc/{pid}/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def switches(pid):
    """Voluntary and involuntary context switches of every thread."""
    v = iv = 0
    for status in glob.glob(f"/proc/{pid}/task/*/status"):
        try:
            for line in open(status):
                if line.startswith("voluntary_ctxt_switches:"):
                    v += int(line.split()[1])
                elif line.startswith("nonvoluntary_ctxt_switches:"):
                    iv += int(line.split()[1])
        except OSError:
            pass  # a thread that ended meanwhile
    return v, iv


def pct(values, p):
    """The p-th percentile (nearest rank), NaN for no values."""
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(round(p / 100 * (len(v) - 1))))]


def free_port():
    """A TCP port free on loopback now (the daemon or broker given it binds it next)."""
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port
