#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""What a whole `nxtloop run` costs the host, as `top` would show it, next to the floor:
the same cycle's system calls made by a bare program (build/bench/syscall_floor) against
the same emulated brick, in the same run, turn about.

    bench/whole_process.py [--build build] [--rates 20,100] [--experiment path]
                           [--seconds 10] [--repeat 5] [--no-callgrind]

For each rate, nxtloop runs against `nxtemu --pty` (a pseudo-terminal, as /dev/rfcommN
would be), direct commands, on the real clock: at 20 Hz with 30 ms a reply (about what a
Bluetooth reply costs), at 100 Hz with 2 ms (no Bluetooth link runs 100 Hz). Figures:

- CPU a cycle, user + system, every thread (nxtloop's own "host cost" line:
  CLOCK_PROCESS_CPUTIME_ID over the cycles after the tenth, so start-up is left out; the
  floor program measures itself the same way). The machine is shared and noisy: the
  medians of --repeat runs of each, and the median of the runs' ratios, are reported.
- context switches a cycle (getrusage, the same window);
- system calls a cycle (strace -f -c; start-up taken out by running 40 and N cycles);
- user-space instructions a cycle (valgrind --tool=callgrind, every thread; 40 and N
  cycles), the one figure here the machine's noise does not move;
- peak RSS (getrusage of the child).
"""
import argparse
import glob
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time


def run(argv, what):
    out = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, check=False)
    if out.returncode != 0:
        sys.exit(f"whole_process: {what} failed ({out.returncode}): {' '.join(argv)}\n{out.stdout}")
    return out.stdout


def cost_line(text, label):
    """(us CPU a cycle, voluntary, involuntary switches a cycle) from a 'host cost' / 'floor cost' line."""
    m = re.search(rf"^{label}\s+(\d+) us CPU a cycle .*?, ([\d.]+) voluntary and ([\d.]+) involuntary", text, re.M)
    if not m:
        sys.exit(f"whole_process: no '{label}' line in:\n{text}")
    return float(m.group(1)), float(m.group(2)), float(m.group(3))


def strace_calls(argv, tmp):
    summary = os.path.join(tmp, "strace.txt")
    run(["strace", "-f", "-c", "-o", summary] + argv, "strace")
    with open(summary) as f:
        for line in f:
            if line.strip().endswith(" total"):
                return int(line.split()[3])  # % time, seconds, usecs/call, calls, [errors,] total
    return 0


def callgrind_ir(argv, tmp):
    for f in glob.glob(os.path.join(tmp, "callgrind.out.*")):
        os.remove(f)
    run(["valgrind", "--tool=callgrind", "--callgrind-out-file=" + os.path.join(tmp, "callgrind.out.%p")] + argv,
        "callgrind")
    total = 0
    for f in glob.glob(os.path.join(tmp, "callgrind.out.*")):
        with open(f) as fh:
            for line in fh:
                if line.startswith("totals:") or line.startswith("summary:"):
                    total = max(total, int(line.split()[1]))
    return total


def peak_rss_kb(argv):
    """The child's own peak RSS (wait4's rusage: this child only)."""
    child = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(child.pid, 0)
    child.returncode = os.waitstatus_to_exitcode(status)
    if child.returncode != 0:
        sys.exit(f"whole_process: {' '.join(argv)} failed ({child.returncode})")
    return usage.ru_maxrss


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default="build")
    ap.add_argument("--rates", default="20,100")
    ap.add_argument("--experiment", default="path", choices=["path", "orientation"])
    ap.add_argument("--seconds", type=float, default=10, help="each measured run's length")
    ap.add_argument("--repeat", type=int, default=5, help="runs of each, turn about; medians reported")
    ap.add_argument("--no-callgrind", action="store_true")
    a = ap.parse_args()
    nxtloop = os.path.join(a.build, "daemon", "nxtloop")
    nxtemu = os.path.join(a.build, "sim", "nxtemu")
    floor = os.path.join(a.build, "bench", "syscall_floor")
    tmp = tempfile.mkdtemp(prefix="nxtloop-whole-")
    print(f"date {time.strftime('%Y-%m-%d %H:%M')}, {os.cpu_count()} cores; bench/whole_process.py "
          f"--build {a.build} --rates {a.rates} --experiment {a.experiment} --seconds {a.seconds:g} --repeat {a.repeat}")
    try:
        for rate in (float(r) for r in a.rates.split(",")):
            latency = "30:0" if rate <= 30 else "2:0"
            pty = os.path.join(tmp, "pty")
            emu = subprocess.Popen([nxtemu, "--pty", pty, "--latency", latency], stdout=subprocess.PIPE, text=True)
            try:
                emu.stdout.readline()  # "ready pty ..."
                n = int(rate * a.seconds)
                what = ["path", "--waypoints", "30,0"] if a.experiment == "path" else ["orientation", "--target", "90"]

                def nx(cycles):
                    return [nxtloop, "run"] + what + ["--brick", "tty:" + pty, "--rate", f"{rate:g}", "--iterations",
                                                      str(cycles), "--mode", "direct", "--no-progress"]

                def fl(cycles):
                    return [floor, "cycle", "--tty", pty, "--rate", f"{rate:g}", "--cycles", str(cycles)]

                ours, bare, ratio = [], [], []
                for i in range(a.repeat):
                    pair = [("nx", nx(n)), ("fl", fl(n))]
                    if i % 2:
                        pair.reverse()
                    got = {}
                    for kind, argv in pair:
                        text = run(argv, kind)
                        got[kind] = cost_line(text, "host cost" if kind == "nx" else "floor cost")
                    ours.append(got["nx"])
                    bare.append(got["fl"])
                    ratio.append(got["nx"][0] / max(got["fl"][0], 1e-9))
                med = statistics.median
                print(f"\n{rate:g} Hz, {a.experiment}, nxtemu --pty --latency {latency}, {n} cycles a run, "
                      f"{a.repeat} runs of each:")
                print(f"  command          {' '.join(nx(n))}")
                print(f"  floor command    {' '.join(fl(n))}")
                for label, xs in (("nxtloop", ours), ("floor", bare)):
                    cpu = [x[0] for x in xs]
                    print(f"  {label:8s} CPU    {med(cpu):.0f} us a cycle median ({min(cpu):.0f} to {max(cpu):.0f}); "
                          f"switches {med([x[1] for x in xs]):.2f} voluntary, {med([x[2] for x in xs]):.2f} "
                          f"involuntary a cycle")
                print(f"  nxtloop / floor  {med(ratio):.2f} median of the runs' ratios ({min(ratio):.2f} to "
                      f"{max(ratio):.2f})")
                short = 40
                if shutil.which("strace"):
                    d_nx = (strace_calls(nx(n), tmp) - strace_calls(nx(short), tmp)) / (n - short)
                    d_fl = (strace_calls(fl(n), tmp) - strace_calls(fl(short), tmp)) / (n - short)
                    print(f"  syscalls         nxtloop {d_nx:.2f} a cycle, floor {d_fl:.2f} (strace -f -c, "
                          f"{short} and {n} cycles)")
                if not a.no_callgrind and shutil.which("valgrind"):
                    i_nx = (callgrind_ir(nx(n), tmp) - callgrind_ir(nx(short), tmp)) / (n - short)
                    i_fl = (callgrind_ir(fl(n), tmp) - callgrind_ir(fl(short), tmp)) / (n - short)
                    print(f"  instructions     nxtloop {i_nx:.0f} a cycle in user space, floor {i_fl:.0f} "
                          f"(callgrind, every thread, {short} and {n} cycles)")
                print(f"  peak RSS         nxtloop {peak_rss_kb(nx(n))} KB")
            finally:
                emu.terminate()
                emu.wait(timeout=10)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
