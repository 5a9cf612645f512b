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

The bare timer, to tell the machine's lateness from the daemon's (--floor):

- beside (the default): build/bench/syscall_floor sleepers with --floor-threads threads
  (16: one a phase of the deadline grid) at the same rate, two waits a cycle, run in the
  same window as the daemon, so that both see the same stalls of the machine;
- after: the same with N threads (one a robot: what a thread per robot would see), run
  after the daemon has stopped;
- none.

With robot_loop "fibers" it also gives the fiber loop's wake-ups a robot cycle, the
lateness of the loop thread's own timer wake-ups (/metrics
nxtloop_fiber_loop_timer_lateness_ms: a bare timer on the loop's thread, in the same run),
the telemetry drain's wake-ups a second, and with --strace-seconds the system calls a
robot cycle (strace -f -c, in a window after the measured one: strace slows what it
traces).

Usage: bench/classroom_load.py BUILD_DIR [--robots 8 32 64] [--rate 20 100] [--seconds 60]
                               [--poll-ms 100] [--floor beside|after|none] [--floor-threads 16]
                               [--robot-loop fibers threads] [--strace-seconds 5] [--repeat 1]
                               [--phase-budget-us 0 500 2500]

With --repeat K, each configuration runs K times, interleaved with the others, and a
summary gives the median CPU and the late cycles of all runs against the bare timer's.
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
    loop_hist = []
    for le in BUCKETS:
        m = re.search(rf'^nxtloop_fiber_loop_timer_lateness_ms_bucket{{le="{re.escape(le)}"}} (\S+)$', text, re.M)
        loop_hist.append(float(m.group(1)) if m else 0.0)
    loop_per = [loop_hist[0]] + [loop_hist[i] - loop_hist[i - 1] for i in range(1, len(loop_hist))]

    def plain(name):  # a metric without labels (robot_loop "fibers" only)
        m = re.search(rf"^nxtloop_{name} (\S+)$", text, re.M)
        return float(m.group(1)) if m else None

    return {"cycles": total("cycles_total"), "late": total("late_cycles_total"), "hist": per, "loop_hist": loop_per,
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


def over(per, limit_ms):
    """The counts of a histogram (per bucket) in the buckets above limit_ms (a bucket bound)."""
    lower = [0.0] + [float(b) for b in BUCKETS[:-1]]  # each bucket's lower bound
    return sum(c for lo, c in zip(lower, per) if lo >= limit_ms)


def floor_cmd(build, threads, rate, seconds):
    return [os.path.join(build, "bench", "syscall_floor"), "sleepers", "--threads", str(threads), "--rate", f"{rate:g}",
            "--seconds", f"{seconds:g}", "--sleeps", "2"]


def print_floor(out, label):
    """Prints syscall_floor's lines; answers its (late, cycles)."""
    for line in out.splitlines():
        print(f"  {label} " + line, flush=True)
    m = re.search(r"late \(over 10 % of the period\) (\d+) of (\d+)", out)
    return (int(m.group(1)), int(m.group(2))) if m else (0, 0)


def run(build, robots, rate, seconds, poll_ms, floor, floor_threads, robot_loop, strace_seconds, loop_threads=1,
        phase_budget_us=0):
    """One daemon; answers {"cpu": share of a core, "late", "cycles", "bare_late", "bare_cycles"}."""
    result = {"bare_late": 0, "bare_cycles": 0}
    with tempfile.TemporaryDirectory() as tmp:
        cfg = os.path.join(tmp, "load.toml")
        with open(cfg, "w") as f:
            f.write(f'[server]\nlisten = "127.0.0.1:0"\nlog_dir = "{tmp}/runs"\nrobot_loop = "{robot_loop}"\n'
                    f'robot_loop_threads = {loop_threads}\nphase_budget_us = {phase_budget_us}\n')
            for i in range(robots):
                f.write(f'[[robot]]\nname = "r{i}"\nexperiment = "orientation"\ntarget_deg = {(37 * i) % 360}\n'
                        f"rate_hz = {rate}\nseed = {i + 1}\n")
        d = subprocess.Popen([os.path.join(build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "warn"],
                             stdout=subprocess.PIPE, text=True)
        beside = None
        try:
            port = int(d.stdout.readline().split(":")[2].split("/")[0])
            base = f"http://127.0.0.1:{port}"
            time.sleep(3)  # connect and start; the writers publish once a second
            t0, c0, m0, s0, k0 = time.time(), cpu_seconds(d.pid), rss_mb(d.pid), switches(d.pid), metrics(base)
            beside = subprocess.Popen(floor_cmd(build, floor_threads, rate, seconds), stdout=subprocess.PIPE,
                                      text=True) if floor == "beside" else None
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
            setting = robot_loop + ("" if loop_threads == 1 else f", {loop_threads} loops") + (
                (f", phases of {phase_budget_us} us" if phase_budget_us else ", phases of a thirtieth of the period")
                if robot_loop == "fibers" else "")
            print(f"robots {robots:3d} at {rate:g} Hz ({setting}), {elapsed:.0f} s, {polls} API polls: CPU {100 * cpu / elapsed:.1f} % "
                  f"of a core, {1e6 * cpu / n:.1f} us a robot cycle; switches {(s1[0] - s0[0]) / n:.2f} voluntary, "
                  f"{(s1[1] - s0[1]) / n:.2f} involuntary a cycle; RSS {m0:.1f} MB -> {m1:.1f} MB "
                  f"({1024 * m1 / robots:.0f} KB a robot)", flush=True)
            limit = 100 / rate  # ms: late is over 10 % of the period
            # The loop's histogram is counted from the first bucket bound at or over it (exact
            # at 20 and 100 Hz, where a tenth of the period is a bound).
            bound = min((float(b) for b in BUCKETS[:-1] if float(b) >= limit), default=float(BUCKETS[-2]))
            print(f"  lateness       {fmt_hist(hist)}; late (over 10 % of the period) {late:.0f} of {cycles:.0f} "
                  f"({100 * late / n:.3f} %)", flush=True)
            loop_hist = [b - a for a, b in zip(k0["loop_hist"], k1["loop_hist"])]
            if sum(loop_hist) > 0:
                print(f"  loop's timer   {fmt_hist(loop_hist)}; over {bound:g} ms {over(loop_hist, bound):.0f} of "
                      f"{sum(loop_hist):.0f} ({100 * over(loop_hist, bound) / sum(loop_hist):.3f} %): the loop "
                      f"thread's own timed wake-ups", flush=True)
            if beside is not None:
                result["bare_late"], result["bare_cycles"] = print_floor(beside.communicate()[0], "beside:")
                beside = None
            result.update(cpu=cpu / elapsed, late=late, cycles=cycles)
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
            if beside is not None:
                beside.kill()
                beside.wait()
            d.terminate()
            d.wait(10)
    if floor == "after":
        result["bare_late"], result["bare_cycles"] = print_floor(
            subprocess.run(floor_cmd(build, robots, rate, seconds), stdout=subprocess.PIPE, text=True, check=True).stdout,
            "after:")
    return result


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--robots", type=int, nargs="+", default=[8, 32, 64])
    ap.add_argument("--rate", type=float, nargs="+", default=[20])
    ap.add_argument("--strace-seconds", type=float, default=0, help="count system calls over this long after (0: not)")
    ap.add_argument("--loop-threads", type=int, default=1, help="[server] robot_loop_threads (fibers)")
    ap.add_argument("--phase-budget-us", type=int, nargs="+", default=[0],
                    help="[server] phase_budget_us (fibers; 0: the default, a thirtieth of the period): each in turn")
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--repeat", type=int, default=1, help="runs of each configuration, interleaved; then a summary")
    ap.add_argument("--poll-ms", type=float, default=100, help="GET /api/robots every this many ms (0: never)")
    ap.add_argument("--floor", choices=["beside", "after", "none"], default="beside",
                    help="the bare timer: in the same window with --floor-threads threads (beside), "
                         "after the daemon with a thread a robot (after), or not")
    ap.add_argument("--floor-threads", type=int, default=16, help="threads of the bare timer beside the daemon")
    ap.add_argument("--robot-loop", nargs="+", default=["fibers"], choices=["fibers", "threads"],
                    help="[server] robot_loop: each in turn, for each number of robots")
    a = ap.parse_args()
    if any(b != 0 and not 25 <= b <= 100000 for b in a.phase_budget_us):
        ap.error("--phase-budget-us: 0 (a thirtieth of the period) or 25 to 100000")
    print(f"date {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores; bench/classroom_load.py {a.build} "
          f"--robots {' '.join(map(str, a.robots))} --rate {' '.join(f'{r:g}' for r in a.rate)} --seconds {a.seconds:g} "
          f"--poll-ms {a.poll_ms:g} --floor {a.floor} --floor-threads {a.floor_threads} --robot-loop {' '.join(a.robot_loop)} --strace-seconds {a.strace_seconds:g} "
          f"--loop-threads {a.loop_threads} --phase-budget-us {' '.join(map(str, a.phase_budget_us))} --repeat {a.repeat}")
    runs = {}
    for k in range(a.repeat):
        if a.repeat > 1:
            print(f"-- run {k + 1} of {a.repeat}", flush=True)
        for rate in a.rate:
            for n in a.robots:
                settings = [(mode, b) for mode in a.robot_loop for b in (a.phase_budget_us if mode == "fibers" else [None])]
                for i, (mode, budget) in enumerate(settings):
                    last = i == len(settings) - 1
                    floor = a.floor if a.floor == "beside" or last else "none"
                    runs.setdefault((rate, n, mode, budget), []).append(
                        run(a.build, n, rate, a.seconds, a.poll_ms, floor, a.floor_threads, mode, a.strace_seconds,
                            a.loop_threads, budget or 0))
    if a.repeat > 1:
        print(f"summary of {a.repeat} runs each (late: over 10 % of the period; the bare timer {a.floor})")
        for (rate, n, mode, budget), rs in runs.items():
            if budget is not None:
                mode += f", phases of {budget} us" if budget else ", phases of a thirtieth of the period"
            cpu = sorted(100 * r["cpu"] for r in rs)
            late, cycles = sum(r["late"] for r in rs), sum(r["cycles"] for r in rs)
            bl, bc = sum(r["bare_late"] for r in rs), sum(r["bare_cycles"] for r in rs)
            bare = f"{100 * bl / bc:.3f} % ({bl} of {bc})" if bc else "not run"
            print(f"  {n:4d} robots at {rate:g} Hz ({mode}): CPU {cpu[len(cpu) // 2]:.1f} % of a core (median; "
                  f"{cpu[0]:.1f}-{cpu[-1]:.1f}); late {100 * late / max(cycles, 1):.3f} % ({late:.0f} of {cycles:.0f}); "
                  f"bare timer late {bare}; runs where the robots were late more often than the bare timer: "
                  f"{sum(1 for r in rs if r['bare_cycles'] and r['late'] / max(r['cycles'], 1) > r['bare_late'] / r['bare_cycles'])}"
                  f" of {len(rs)}", flush=True)


if __name__ == "__main__":
    main()
