#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""Load figures for nxtloopd: N emulated robots (orientation, in-process emulator, `usb`
latency) at RATE Hz in one daemon, for SECONDS seconds after a 3 s start, the API polled
every --poll-ms (0: never). Measured over that window:

- CPU of the whole process (user + system, /proc/PID/stat), as a share of one core and
  per robot cycle;
- context switches per robot cycle (every thread's /proc/PID/task/*/status);
- cycles, late cycles and the lateness histogram (differences of /metrics);
- RSS at the start and the end, and per robot.

Then, unless --no-floor, the bare timer beside it: build/bench/syscall_floor sleepers with
N threads at the same rate, two waits a cycle (an emulated robot's cycle waits for its
deadline and for its reply), for the same time: its lateness histogram in the same
buckets, and its CPU.

Usage: bench/classroom_load.py BUILD_DIR [--robots 8 32 64] [--rate 20 100] [--seconds 60]
                               [--poll-ms 100] [--no-floor] [--robot-loop fibers threads]
                               [--strace-seconds 5]

With robot_loop "fibers" it also gives the fiber loop's wake-ups a robot cycle and the
telemetry drain's a second (/metrics), and with --strace-seconds the system calls a robot
cycle (strace -f -c, in a window after the measured one: strace slows what it traces).
"""
import argparse
import json
import os
import re
import signal
import subprocess
import tempfile
import time

from proc_stats import cpu_seconds, rss_mb, switches
import urllib.request

BUCKETS = ["0.5", "1", "2", "5", "10", "20", "50", "100", "+Inf"]











def metrics(base):
    text = urllib.request.urlopen(base + "/metrics").read().decode()

    def total(name):
        return sum(float(m.group(1)) for m in re.finditer(rf"^nxtloop_{name}{{[^}}]*}} (\S+)$", text, re.M))

    hist = []
    for le in BUCKETS:
        hist.append(sum(float(m.group(1)) for m in re.finditer(
            rf'^nxtloop_cycle_lateness_ms_bucket{{robot="[^"]*",le="{re.escape(le)}"}} (\S+)$', text, re.M)))
    # cumulative -> per bucket
    per = [hist[0]] + [hist[i] - hist[i - 1] for i in range(1, len(hist))]

    def plain(name):  # a metric without labels (robot_loop "fibers" only)
        m = re.search(rf"^nxtloop_{name} (\S+)$", text, re.M)
        return float(m.group(1)) if m else None

    return {"cycles": total("cycles_total"), "late": total("late_cycles_total"), "hist": per,
            "loop_wakeups": plain("fiber_loop_wakeups_total"), "drain_wakeups": plain("telemetry_drain_wakeups_total")}


def count_syscalls(pid, seconds):
    """System calls of every thread of pid over `seconds` (strace -f -c), or None without strace."""
    with tempfile.NamedTemporaryFile(mode="r", suffix=".strace") as out:
        try:
            st = subprocess.Popen(["strace", "-f", "-c", "-q", "-o", out.name, "-p", str(pid)],
                                  stderr=subprocess.DEVNULL)
        except FileNotFoundError:
            return None
        time.sleep(seconds)
        st.send_signal(signal.SIGINT)
        st.wait(30)
        for line in out.read().splitlines():
            f = line.split()
            if f and f[-1] == "total" and len(f) >= 4:
                return int(f[3])  # % time, seconds, usecs/call, calls, [errors,] total
        return None


def fmt_hist(per):
    names = ["<=0.5", "<=1", "<=2", "<=5", "<=10", "<=20", "<=50", "<=100", ">100"]
    return ", ".join(f"{n} ms {int(c)}" for n, c in zip(names, per))


def run(build, robots, rate, seconds, poll_ms, floor, robot_loop, strace_seconds, loop_threads=1):
    with tempfile.TemporaryDirectory() as tmp:
        cfg = os.path.join(tmp, "load.toml")
        with open(cfg, "w") as f:
            f.write(f'[server]\nlisten = "127.0.0.1:0"\nlog_dir = "{tmp}/runs"\nrobot_loop = "{robot_loop}"\n'
                    f'robot_loop_threads = {loop_threads}\n')
            for i in range(robots):
                f.write(f'[[robot]]\nname = "r{i}"\nexperiment = "orientation"\ntarget_deg = {(37 * i) % 360}\n'
                        f"rate_hz = {rate}\nseed = {i + 1}\n")
        d = subprocess.Popen([os.path.join(build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "warn"],
                             stdout=subprocess.PIPE, text=True)
        try:
            port = int(d.stdout.readline().split(":")[2].split("/")[0])
            base = f"http://127.0.0.1:{port}"
            time.sleep(3)  # connect and start; the writers publish once a second
            t0, c0, m0, s0, k0 = time.time(), cpu_seconds(d.pid), rss_mb(d.pid), switches(d.pid), metrics(base)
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
            elapsed, cpu, m1, s1 = time.time() - t0, cpu_seconds(d.pid) - c0, rss_mb(d.pid), switches(d.pid)
            time.sleep(1.1)  # the last second's rows reach /metrics
            k1 = metrics(base)
            cycles = k1["cycles"] - k0["cycles"]
            late = k1["late"] - k0["late"]
            hist = [b - a for a, b in zip(k0["hist"], k1["hist"])]
            n = max(cycles, 1)
            print(f"robots {robots:3d} at {rate:g} Hz ({robot_loop}{'' if loop_threads == 1 else f', {loop_threads} loops'}), {elapsed:.0f} s, {polls} API polls: CPU {100 * cpu / elapsed:.1f} % "
                  f"of a core, {1e6 * cpu / n:.1f} us a robot cycle; switches {(s1[0] - s0[0]) / n:.2f} voluntary, "
                  f"{(s1[1] - s0[1]) / n:.2f} involuntary a cycle; RSS {m0:.1f} MB -> {m1:.1f} MB "
                  f"({1024 * m1 / robots:.0f} KB a robot)", flush=True)
            print(f"  lateness       {fmt_hist(hist)}; late (over 10 % of the period) {late:.0f} of {cycles:.0f}",
                  flush=True)
            if k1["loop_wakeups"] is not None:
                print(f"  wake-ups       fiber loop {(k1['loop_wakeups'] - k0['loop_wakeups']) / n:.3f} a robot cycle, "
                      f"telemetry drain {(k1['drain_wakeups'] - k0['drain_wakeups']) / elapsed:.1f} a second", flush=True)
            if strace_seconds > 0:
                ka = metrics(base)
                calls = count_syscalls(d.pid, strace_seconds)
                time.sleep(1.1)
                kb = metrics(base)
                if calls is not None:
                    print(f"  system calls   {calls / max(kb['cycles'] - ka['cycles'], 1):.2f} a robot cycle "
                          f"(strace -f -c over {strace_seconds:g} s, after the window above: strace slows the process)",
                          flush=True)
        finally:
            d.terminate()
            d.wait(10)
    if floor:
        out = subprocess.run([os.path.join(build, "bench", "syscall_floor"), "sleepers", "--threads", str(robots),
                              "--rate", f"{rate:g}", "--seconds", f"{seconds:g}", "--sleeps", "2"],
                             stdout=subprocess.PIPE, text=True, check=True).stdout
        for line in out.splitlines():
            print("  " + line, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--robots", type=int, nargs="+", default=[8, 32, 64])
    ap.add_argument("--rate", type=float, nargs="+", default=[20])
    ap.add_argument("--strace-seconds", type=float, default=0, help="count system calls over this long after (0: not)")
    ap.add_argument("--loop-threads", type=int, default=1, help="[server] robot_loop_threads (fibers)")
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--poll-ms", type=float, default=100, help="GET /api/robots every this many ms (0: never)")
    ap.add_argument("--no-floor", action="store_true", help="skip the bare timer run")
    ap.add_argument("--robot-loop", nargs="+", default=["fibers"], choices=["fibers", "threads"],
                    help="[server] robot_loop: each in turn, for each number of robots")
    a = ap.parse_args()
    print(f"date {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores; bench/classroom_load.py {a.build} "
          f"--robots {' '.join(map(str, a.robots))} --rate {' '.join(f'{r:g}' for r in a.rate)} --seconds {a.seconds:g} "
          f"--poll-ms {a.poll_ms:g} --robot-loop {' '.join(a.robot_loop)} --strace-seconds {a.strace_seconds:g} "
          f"--loop-threads {a.loop_threads}")
    for rate in a.rate:
        for n in a.robots:
            for i, mode in enumerate(a.robot_loop):
                run(a.build, n, rate, a.seconds, a.poll_ms, not a.no_floor and i == len(a.robot_loop) - 1, mode,
                    a.strace_seconds, a.loop_threads)


if __name__ == "__main__":
    main()
