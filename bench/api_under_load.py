#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""nxtloopd's API under load (issue 16): ROBOTS emulated robots at 20 Hz in one daemon,
STREAMS telemetry streams held open (spread over the robots, every one read), GET
/api/robots polled POLLS times a second for SECONDS seconds. Meanwhile a teacher's stop is
sent STOPS times (a robot started, running a second, then stopped). Reported, from the
client's side (real clock, loopback):

- GET /api/robots: answered count, latency p50 / p99 / max (ms), statuses;
- POST .../stop: latency p50 / p99 / max (ms) from the request to the answer that says the
  brick confirmed the motors stopped, and how many said so;
- one stream over the limit: its status and Retry-After;
- events received per stream per second; the daemon's CPU (share of a core) and RSS.

Usage: bench/api_under_load.py BUILD_DIR [--robots 8] [--streams 256] [--polls 50]
                               [--seconds 30] [--stops 20]
"""
import argparse
import http.client
import json
import os
import selectors
import socket
import subprocess
import tempfile
import threading
import time

from proc_stats import cpu_seconds, pct, rss_mb











def request(port, method, path, body=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    t = time.perf_counter()
    c.request(method, path, body=body, headers={"Content-Type": "application/json"} if body is not None else {})
    r = c.getresponse()
    data = r.read()
    ms = (time.perf_counter() - t) * 1000
    c.close()
    return r.status, data, ms, dict(r.getheaders())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--robots", type=int, default=8)
    ap.add_argument("--streams", type=int, default=256)
    ap.add_argument("--polls", type=float, default=50)
    ap.add_argument("--seconds", type=float, default=30)
    ap.add_argument("--stops", type=int, default=20)
    a = ap.parse_args()

    tmp = tempfile.mkdtemp(prefix="nxtloop-apiload-")
    cfg = os.path.join(tmp, "class.toml")
    with open(cfg, "w") as f:
        f.write(f'[server]\nlisten = "127.0.0.1:0"\nlog_dir = "{tmp}/runs"\nmax_streams = {a.streams}\n')
        for i in range(a.robots):
            # The last robot is the one the teacher stops; the rest run all along.
            experiment = "idle" if i == a.robots - 1 else "orientation"
            f.write(f'[[robot]]\nname = "r{i}"\nexperiment = "{experiment}"\ntarget_deg = {(i * 37) % 360}\nrate_hz = 20\n')
    daemon = subprocess.Popen([os.path.join(a.build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "warn"],
                              stdout=subprocess.PIPE, text=True)
    try:
        ready = daemon.stdout.readline()
        port = int(ready.split(":")[2].split("/")[0])
        time.sleep(2)

        # The streams, all read by one selector thread.
        sel = selectors.DefaultSelector()
        streams = []
        for i in range(a.streams):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(f"GET /api/robots/r{i % (a.robots - 1)}/telemetry HTTP/1.1\r\nHost: x\r\n\r\n".encode())
            s.setblocking(False)
            st = {"sock": s, "events": 0, "head": b""}
            streams.append(st)
            sel.register(s, selectors.EVENT_READ, st)
        stop_reading = threading.Event()

        def reader():
            while not stop_reading.is_set():
                for key, _ in sel.select(0.1):
                    st = key.data
                    try:
                        d = st["sock"].recv(65536)
                    except BlockingIOError:
                        continue
                    if not d:
                        sel.unregister(st["sock"])
                        continue
                    st["events"] += d.count(b"\ndata: ") + (1 if d.startswith(b"data: ") else 0)
                    if len(st["head"]) < 200:
                        st["head"] += d[:200]

        rt = threading.Thread(target=reader, daemon=True)
        rt.start()
        time.sleep(1)
        over = request(port, "GET", "/api/robots/r0/telemetry")
        polls, statuses = [], {}
        stops, confirmed = [], 0
        done = threading.Event()

        def poller():
            period = 1.0 / a.polls
            nxt = time.perf_counter()
            while not done.is_set():
                nxt += period
                status, _, ms, _ = request(port, "GET", "/api/robots")
                polls.append(ms)
                statuses[status] = statuses.get(status, 0) + 1
                delay = nxt - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)

        pt = threading.Thread(target=poller)
        cpu0, t0 = cpu_seconds(daemon.pid), time.perf_counter()
        events0 = sum(st["events"] for st in streams)
        pt.start()
        teacher = f"r{a.robots - 1}"
        gap = a.seconds / max(1, a.stops)
        for _ in range(a.stops):
            request(port, "POST", f"/api/robots/{teacher}/start", "")
            time.sleep(max(1.0, gap - 0.2))
            status, data, ms, _ = request(port, "POST", f"/api/robots/{teacher}/stop", "")
            stops.append(ms)
            answer = json.loads(data)
            confirmed += 1 if status == 200 and answer.get("motors_stopped") else 0
        elapsed = time.perf_counter() - t0
        done.set()
        pt.join()
        cpu = cpu_seconds(daemon.pid) - cpu0
        events = sum(st["events"] for st in streams) - events0
        stop_reading.set()
        rt.join()
        open_heads = sum(1 for st in streams if st["head"].startswith(b"HTTP/1.1 200"))
        print(f"nxtloopd, {a.robots} robots at 20 Hz, {a.streams} streams ({open_heads} answered 200), "
              f"GET /api/robots {a.polls:g}/s, {elapsed:.1f} s, {time.strftime('%Y-%m-%d')}")
        print(f"  stream over the limit: {over[0]}, Retry-After: {over[3].get('Retry-After')}")
        print(f"  GET /api/robots: {len(polls)} answered {statuses}, p50 {pct(polls, 50):.1f} ms, "
              f"p99 {pct(polls, 99):.1f} ms, max {max(polls):.1f} ms")
        print(f"  POST stop: {len(stops)}, {confirmed} with motors_stopped, p50 {pct(stops, 50):.1f} ms, "
              f"p99 {pct(stops, 99):.1f} ms, max {max(stops):.1f} ms")
        print(f"  events: {events / elapsed / a.streams:.1f} a stream a second; daemon CPU {100 * cpu / elapsed:.1f} % "
              f"of a core, RSS {rss_mb(daemon.pid):.1f} MB")
        for st in streams:
            st["sock"].close()
    finally:
        daemon.terminate()
        daemon.wait(10)


if __name__ == "__main__":
    main()
