#!/usr/bin/env python3
"""Daemons joined through an MQTT broker: the delay from a robot's cycle to a subscriber
through the broker, and what the broker and the daemons cost.

D nxtloopd processes with R emulated robots each (orientation, in-process emulator, `usb`
latency model, RATE Hz), all on one mosquitto on loopback; a subscriber (mosquitto_sub) to
every robot's telemetry. For each message: its delay, the subscriber's receipt time
(mosquitto_sub's %U) less the cycle's wall-clock time in the message (`unix_s`, taken when
the cycle hands its row over). CPU from /proc (user + system, every thread) of each daemon,
of the broker and of the subscriber, over the measured seconds.

The delay includes the robot's telemetry hand-over (its writer wakes every 50 ms while the
broker listens), the bridge's poll (every 50 ms), the broker, and mosquitto_sub's output.

Usage: bench/mqtt_load.py BUILD_DIR [--daemons 4] [--robots 16] [--rate 20] [--seconds 30]
"""
import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from proc_stats import cpu_seconds, free_port, pct, rss_mb  # noqa: E402


def wait_port(port, seconds=10):
    end = time.time() + seconds
    while time.time() < end:
        try:
            socket.create_connection(("127.0.0.1", port), 0.2).close()
            return True
        except OSError:
            time.sleep(0.05)
    return False


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--daemons", type=int, default=4)
    ap.add_argument("--robots", type=int, default=16)
    ap.add_argument("--rate", type=float, default=20)
    ap.add_argument("--seconds", type=float, default=30)
    a = ap.parse_args()
    print(f"# {time.strftime('%Y-%m-%d %H:%M')} bench/mqtt_load.py {a.build} --daemons {a.daemons} --robots {a.robots} "
          f"--rate {a.rate:g} --seconds {a.seconds:g}", flush=True)
    procs = []
    with tempfile.TemporaryDirectory() as tmp:
        port = free_port()
        conf = os.path.join(tmp, "mosquitto.conf")
        with open(conf, "w") as f:
            f.write(f"listener {port} 127.0.0.1\nallow_anonymous true\n")
        broker = subprocess.Popen(["/usr/sbin/mosquitto", "-c", conf], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        procs.append(broker)
        try:
            if not wait_port(port):
                raise SystemExit("mqtt_load.py: mosquitto did not start")
            daemons = []
            for d in range(a.daemons):
                cfg = os.path.join(tmp, f"d{d}.toml")
                with open(cfg, "w") as f:
                    f.write(f'[server]\nlisten = "127.0.0.1:0"\nlog_dir = "{tmp}/runs{d}"\n'
                            f'[mqtt]\nurl = "mqtt://127.0.0.1:{port}"\nsite = "bench"\nclient_id = "d{d}"\n')
                    for i in range(a.robots):
                        f.write(f'[[robot]]\nname = "d{d}r{i}"\nexperiment = "orientation"\n'
                                f'target_deg = {(37 * i) % 360}\nrate_hz = {a.rate:g}\nemu_heading_deg = {(101 * i) % 360}\n')
                p = subprocess.Popen([os.path.join(a.build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "warn"],
                                     stdout=subprocess.PIPE, text=True)
                procs.append(p)
                line = p.stdout.readline()
                if not line.startswith("ready "):
                    raise SystemExit(f"mqtt_load.py: daemon {d} did not start: {line!r}")
                daemons.append(p)
            sub = subprocess.Popen(["mosquitto_sub", "-p", str(port), "-t", "nxtloop/bench/+/telemetry", "-F", "%U %p"],
                                   stdout=subprocess.PIPE, text=True)
            procs.append(sub)
            delays = []
            measuring = threading.Event()

            def read():
                for line in sub.stdout:
                    got, _, payload = line.partition(" ")
                    if measuring.is_set():
                        try:
                            delays.append(1000 * (float(got) - json.loads(payload)["unix_s"]))
                        except (ValueError, KeyError):
                            pass

            threading.Thread(target=read, daemon=True).start()
            time.sleep(3)  # every robot's link probe done, the subscriber connected
            pids = {"broker": broker.pid, "subscriber": sub.pid}
            pids.update({f"daemon {i}": p.pid for i, p in enumerate(daemons)})
            c0 = {k: cpu_seconds(v) for k, v in pids.items()}
            measuring.set()
            t0 = time.time()
            time.sleep(a.seconds)
            measuring.clear()
            elapsed = time.time() - t0
            c1 = {k: cpu_seconds(v) for k, v in pids.items()}
            n = len(delays)
            robots = a.daemons * a.robots
            print(f"{robots} robots ({a.daemons} daemons x {a.robots}) at {a.rate:g} Hz, {elapsed:.0f} s: "
                  f"{n} telemetry messages, {n / elapsed / robots:.1f} a robot a second", flush=True)
            print(f"delay cycle -> subscriber through the broker: p50 {pct(delays, 50):.1f} ms, "
                  f"p99 {pct(delays, 99):.1f} ms, max {max(delays) if delays else float('nan'):.1f} ms", flush=True)
            daemon_cpu = [100 * (c1[k] - c0[k]) / elapsed for k in pids if k.startswith("daemon")]
            print(f"CPU (% of a core): broker {100 * (c1['broker'] - c0['broker']) / elapsed:.1f}, "
                  f"subscriber {100 * (c1['subscriber'] - c0['subscriber']) / elapsed:.1f}, daemons "
                  f"{', '.join(f'{c:.1f}' for c in daemon_cpu)} (sum {sum(daemon_cpu):.1f}); RSS daemons "
                  f"{', '.join(f'{rss_mb(p.pid):.1f}' for p in daemons)} MB", flush=True)
        finally:
            for p in reversed(procs):  # the subscriber, the daemons, then the broker
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()


if __name__ == "__main__":
    main()
