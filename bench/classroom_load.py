#!/usr/bin/env python3
"""Load figures for nxtloopd: N emulated robots at RATE Hz in one daemon, the API polled
every 100 ms, for SECONDS seconds. Prints CPU use (share of one core), late cycles (from
/metrics), and resident memory at the start and the end.

Usage: bench/classroom_load.py BUILD_DIR [--robots 8 32 64] [--rate 20] [--seconds 60]
"""
import argparse
import json
import os
import re
import subprocess
import tempfile
import time
import urllib.request


def cpu_seconds(pid):
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_mb(pid):
    for line in open(f"/proc/{pid}/status"):
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return 0.0


def metric_sum(text, name):
    return sum(float(m.group(1)) for m in re.finditer(rf"^{name}{{[^}}]*}} (\S+)$", text, re.M))


def run(build, robots, rate, seconds, poll_ms):
    with tempfile.TemporaryDirectory() as tmp:
        cfg = os.path.join(tmp, "load.toml")
        with open(cfg, "w") as f:
            f.write(f'[server]\nlisten = "127.0.0.1:0"\nlog_dir = "{tmp}/runs"\n')
            for i in range(robots):
                f.write(f'[[robot]]\nname = "r{i}"\nexperiment = "orientation"\ntarget_deg = {(37 * i) % 360}\n'
                        f"rate_hz = {rate}\nseed = {i + 1}\n")
        d = subprocess.Popen([os.path.join(build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "warn"],
                             stdout=subprocess.PIPE, text=True)
        try:
            port = int(d.stdout.readline().split(":")[2].split("/")[0])
            base = f"http://127.0.0.1:{port}"
            time.sleep(2)  # connect and start
            t0, c0, m0 = time.time(), cpu_seconds(d.pid), rss_mb(d.pid)
            polls = 0
            next_report = t0 + 60
            while time.time() - t0 < seconds:
                if poll_ms > 0:
                    json.load(urllib.request.urlopen(base + "/api/robots"))
                    polls += 1
                if time.time() >= next_report:
                    print(f"  {time.time() - t0:5.0f} s: RSS {rss_mb(d.pid):.1f} MB", flush=True)
                    next_report += 60
                time.sleep(poll_ms / 1000 if poll_ms > 0 else 0.5)
            elapsed, cpu, m1 = time.time() - t0, cpu_seconds(d.pid) - c0, rss_mb(d.pid)
            metrics = urllib.request.urlopen(base + "/metrics").read().decode()
            cycles = metric_sum(metrics, "nxtloop_cycles_total")
            late = metric_sum(metrics, "nxtloop_late_cycles_total")
            print(f"robots {robots:3d} at {rate} Hz, {elapsed:.0f} s, {polls} polls: CPU {100 * cpu / elapsed:.1f} % of a core, "
                  f"late cycles {late:.0f} of {cycles:.0f} ({100 * late / max(cycles, 1):.2f} %), "
                  f"RSS {m0:.1f} MB -> {m1:.1f} MB")
        finally:
            d.terminate()
            d.wait(10)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--robots", type=int, nargs="+", default=[8, 32, 64])
    ap.add_argument("--rate", type=float, default=20)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--poll-ms", type=float, default=100, help="GET /api/robots every this many ms (0: never)")
    a = ap.parse_args()
    for n in a.robots:
        run(a.build, n, a.rate, a.seconds, a.poll_ms)


if __name__ == "__main__":
    main()
