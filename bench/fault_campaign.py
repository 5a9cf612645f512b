#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""A fault campaign against nxtloopd (issue 16): ROBOTS emulated robots at 20 Hz, each
with its brick's fault campaign (emu_fault_gap_s: episodes of every class -- link drops,
delay spikes, corrupted bytes, I2C errors, battery sag, sleep -- a few seconds long, GAP
seconds apart on average, drawn from the robot's seed), for MINUTES minutes, while clients
poll the API (five times a second; the dashboard polls once, beside its stream), hold STREAMS telemetry streams and send
generated bad requests (wrong or missing tokens, broken JSON, wrong methods and paths, too
large bodies).

Reported: per fault class, episodes injected (the emulator acted on them), detected (a
counter or the state showed it within 2 s of its end), recovered (running again, cycles
advancing) and the time from the episode's end to recovery (p50 / p99, at the poll's 0.2 s
resolution); requests answered by status; the poll's latency; rows lost; late cycles; RSS
over time. With --check, exits 1 on a 5xx, a crash, an API that stopped answering, or a
recoverable episode not recovered within 30 s (the test suite's short campaign).

Usage: bench/fault_campaign.py BUILD_DIR [--robots 32] [--minutes 10] [--gap 20]
                               [--streams 32] [--bad-per-s 10] [--seed 1] [--check]
"""
import argparse
import http.client
import json
import os
import random
import selectors
import socket
import subprocess
import sys
import tempfile
import threading
import time

from proc_stats import pct, rss_mb

TOKEN = "campaign-token"
KINDS = ["drop", "delay_spike", "corrupt", "i2c_errors", "battery_sag", "sleep"]
# What shows each class to the daemon (its robot's counters), besides leaving "running".
SIGNS = {
    "drop": ["reconnects", "link_errors"],
    "sleep": ["reconnects", "link_errors"],
    "delay_spike": ["lost_replies", "late_cycles", "link_errors", "faulted_runs"],
    "corrupt": ["lost_replies", "link_errors", "faulted_runs"],
    "i2c_errors": ["stale_samples", "lost_replies", "link_errors", "faulted_runs"],
    "battery_sag": [],  # the loop does not read the battery: only its effect on the motors
}








class Api:
    def __init__(self, port):
        self.port = port

    def call(self, method, path, body=None, token=TOKEN, raw_headers=None, timeout=30):
        c = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        headers = dict(raw_headers or {})
        if token is not None:
            headers["Authorization"] = f"Bearer {token}"
        t = time.perf_counter()
        c.request(method, path, body=body, headers=headers)
        r = c.getresponse()
        data = r.read()
        c.close()
        return r.status, data, (time.perf_counter() - t) * 1000


def bad_request(rng, robots):
    """A request that must change nothing: no or a wrong token, or the right token with
    a body that cannot be valid, a method the path does not take, or a path that is none."""
    name = rng.choice(robots + ["nobody", "%00", ""])
    path = rng.choice([f"/api/robots/{name}/setpoint", f"/api/robots/{name}/gains", f"/api/robots/{name}/stop",
                       f"/api/robots/{name}", "/api/robots", "/metrics", "/" + "".join(rng.choices("abc/%.?", k=8))])
    method = rng.choice(["GET", "POST", "PUT", "DELETE", "PATCH"])
    body = rng.choice(["", "{", "[1,2]", '{"target_deg": "north"}', '{"ge": 1e309}', "x" * rng.randint(0, 20000),
                       json.dumps({"waypoints": [[1, 2, 3]]}), '{"target_deg": 1e400}'])
    token = rng.choice([None, "wrong", TOKEN])
    if token == TOKEN and method == "POST" and path.endswith(("/stop", "/start")):
        token = "wrong"  # with the token, any body: a real stop or start, not a bad request
    if token == TOKEN and method == "POST" and path.endswith(("/setpoint", "/gains")) and body.startswith("x"):
        body = "{" + body  # broken JSON, never a valid one
    return method, path, body, token


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--robots", type=int, default=32)
    ap.add_argument("--minutes", type=float, default=10)
    ap.add_argument("--gap", type=float, default=20)
    ap.add_argument("--streams", type=int, default=32)
    ap.add_argument("--bad-per-s", type=float, default=10)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--check", action="store_true")
    a = ap.parse_args()
    rng = random.Random(a.seed)

    tmp = tempfile.mkdtemp(prefix="nxtloop-campaign-")
    cfg = os.path.join(tmp, "class.toml")
    names = [f"r{i}" for i in range(a.robots)]
    with open(cfg, "w") as f:
        f.write(f'[server]\nlisten = "127.0.0.1:0"\ntoken = "{TOKEN}"\nlog_dir = "{tmp}/runs"\n')
        for i, n in enumerate(names):
            f.write(f'[[robot]]\nname = "{n}"\nexperiment = "orientation"\ntarget_deg = {(i * 47) % 360}\n'
                    f'rate_hz = 20\nseed = {a.seed * 1000 + i + 1}\nemu_fault_gap_s = {a.gap}\n')
    daemon = subprocess.Popen([os.path.join(a.build, "daemon", "nxtloopd"), "--config", cfg, "--log-level", "error"],
                              stdout=subprocess.PIPE, text=True)
    failures = []
    try:
        port = int(daemon.stdout.readline().split(":")[2].split("/")[0])
        api = Api(port)
        started = time.perf_counter()
        duration = a.minutes * 60
        done = threading.Event()

        samples = []  # (t, {name: robot json})
        poll_ms, statuses = [], {}
        status_lock = threading.Lock()

        def note(status):
            with status_lock:
                statuses[status] = statuses.get(status, 0) + 1

        def poller():
            while not done.is_set():
                t0 = time.perf_counter()
                try:
                    status, data, ms = api.call("GET", "/api/robots")
                except OSError as e:
                    failures.append(f"GET /api/robots failed: {e}")
                    time.sleep(0.2)
                    continue
                note(status)
                poll_ms.append(ms)
                if status == 200:
                    samples.append((t0, {r["name"]: r for r in json.loads(data)}))
                time.sleep(max(0.0, 0.2 - (time.perf_counter() - t0)))

        sel = selectors.DefaultSelector()
        streams = []
        for i in range(a.streams):
            s = socket.create_connection(("127.0.0.1", port))
            s.sendall(f"GET /api/robots/{names[i % len(names)]}/telemetry HTTP/1.1\r\nAuthorization: Bearer {TOKEN}\r\n\r\n".encode())
            s.setblocking(False)
            st = {"sock": s, "bytes": 0, "closed": False}
            streams.append(st)
            sel.register(s, selectors.EVENT_READ, st)

        def reader():
            while not done.is_set():
                for key, _ in sel.select(0.2):
                    st = key.data
                    try:
                        d = st["sock"].recv(65536)
                    except (BlockingIOError, ConnectionError):
                        continue
                    if not d:
                        st["closed"] = True
                        sel.unregister(st["sock"])
                    st["bytes"] += len(d)

        def bad():
            period = 1.0 / a.bad_per_s
            while not done.is_set():
                method, path, body, token = bad_request(rng, names)
                try:
                    status, _, _ = api.call(method, path, body=body.encode(), token=token)
                    note(status)
                except OSError as e:
                    note(f"error {type(e).__name__}")
                time.sleep(period)

        rss = []

        def rss_sampler():
            while not done.is_set():
                rss.append((time.perf_counter() - started, rss_mb(daemon.pid)))
                done.wait(10)

        threads = [threading.Thread(target=f) for f in (poller, reader, bad, rss_sampler)]
        for t in threads:
            t.start()
        last_report = started
        while time.perf_counter() - started < duration:
            time.sleep(1)
            if daemon.poll() is not None:
                failures.append(f"nxtloopd exited with {daemon.returncode}")
                break
            if time.perf_counter() - last_report >= 60:
                last_report = time.perf_counter()
                print(f"  ... {int(last_report - started)} s of {int(duration)}", file=sys.stderr, flush=True)
        done.set()
        for t in threads:
            t.join()
        end = time.perf_counter()
        if daemon.poll() is not None:
            raise SystemExit(f"nxtloopd died: {daemon.returncode}")

        # The campaigns, on each robot's clock, put on ours.
        episodes = []
        for n in names:
            t_ask = time.perf_counter()
            _, data, _ = api.call("GET", f"/api/robots/{n}")
            body = json.loads(data)
            offset = t_ask - body["emu_faults"]["clock_s"]
            for e in body["emu_faults"]["episodes"]:
                episodes.append({"robot": n, "kind": e["kind"], "begin": e["begin_s"] + offset,
                                 "end": e["end_s"] + offset, "applied": e["applied"]})
        _, metrics, _ = api.call("GET", "/metrics")
        totals = {}
        for line in metrics.decode().splitlines():
            if line.startswith("nxtloop_") and "{" in line and "_bucket" not in line:
                fam = line.split("{")[0]
                totals[fam] = totals.get(fam, 0) + float(line.split()[-1])

        # Per episode: detected, recovered, time to recover.
        times = [t for t, _ in samples]
        import bisect
        by_kind = {k: {"injected": 0, "detected": 0, "recovered": 0, "cut": 0, "ttr": [], "not": 0} for k in KINDS}
        not_recovered = []
        episodes.sort(key=lambda e: (e["robot"], e["begin"]))
        for i, e in enumerate(episodes):
            if not e["applied"] or e["end"] + 30 > end or e["begin"] < started + 1:
                continue
            nxt = episodes[i + 1]["begin"] if i + 1 < len(episodes) and episodes[i + 1]["robot"] == e["robot"] else end
            k = by_kind[e["kind"]]
            k["injected"] += 1
            lo = bisect.bisect_left(times, e["begin"] - 0.25)
            hi = bisect.bisect_right(times, e["end"] + 2.0)
            window = [samples[j][1][e["robot"]] for j in range(max(0, lo - 1), min(len(samples), hi))]
            if len(window) >= 2:
                first, rest = window[0], window[1:]
                shown = any(r["state"] != "running" for r in rest) or any(
                    r["counters"][c] > first["counters"][c] for r in rest for c in SIGNS[e["kind"]])
                k["detected"] += 1 if shown else 0
            # Recovery: the first sample after the end that is running with cycles advancing.
            j = bisect.bisect_left(times, e["end"])
            recovered = None
            while j + 1 < len(samples) and times[j + 1] < min(nxt, e["end"] + 30):
                r0, r1 = samples[j][1][e["robot"]], samples[j + 1][1][e["robot"]]
                if r1["state"] == "running" and r1["counters"]["cycles"] > r0["counters"]["cycles"]:
                    recovered = max(0.0, times[j] - e["end"])
                    break
                j += 1
            if recovered is not None:
                k["recovered"] += 1
                k["ttr"].append(recovered)
            elif nxt < e["end"] + 30:
                k["cut"] += 1  # the next episode began first
            else:
                k["not"] += 1
                not_recovered.append(e)

        print(f"fault campaign: nxtloopd, {a.robots} robots at 20 Hz (emulated, in the daemon), "
              f"{(end - started) / 60:.1f} min, an episode every {a.gap:g} s a robot on average, "
              f"{a.streams} streams, GET /api/robots 5/s, {a.bad_per_s:g} bad requests/s; {time.strftime('%Y-%m-%d')}")
        print(f"  command: bench/fault_campaign.py BUILD --robots {a.robots} --minutes {a.minutes:g} --gap {a.gap:g} "
              f"--streams {a.streams} --bad-per-s {a.bad_per_s:g} --seed {a.seed}")
        print("  | class | injected | detected | recovered | cut short | not recovered | recovery p50 | p99 |")
        print("  |---|---:|---:|---:|---:|---:|---:|---:|")
        for kind in KINDS:
            k = by_kind[kind]
            print(f"  | {kind} | {k['injected']} | {k['detected']} | {k['recovered']} | {k['cut']} | {k['not']} | "
                  f"{pct(k['ttr'], 50):.1f} s | {pct(k['ttr'], 99):.1f} s |")
        print(f"  requests by status: {dict(sorted(statuses.items(), key=str))}")
        print(f"  GET /api/robots: {len(poll_ms)}, p50 {pct(poll_ms, 50):.1f} ms, p99 {pct(poll_ms, 99):.1f} ms, "
              f"max {max(poll_ms):.1f} ms")
        print(f"  streams still open: {sum(1 for s in streams if not s['closed'])} of {len(streams)}")
        print(f"  cycles {totals.get('nxtloop_cycles_total', 0):.0f}, late {totals.get('nxtloop_late_cycles_total', 0):.0f}, "
              f"lost replies {totals.get('nxtloop_lost_replies_total', 0):.0f}, reconnects "
              f"{totals.get('nxtloop_reconnects_total', 0):.0f}, faulted runs {totals.get('nxtloop_faulted_runs_total', 0):.0f}, "
              f"CSV rows lost {totals.get('nxtloop_csv_rows_lost_total', 0):.0f}")
        print("  RSS MB over time: " + ", ".join(f"{t:.0f} s {m:.1f}" for t, m in rss))
        five = sum(n for s, n in statuses.items() if isinstance(s, int) and s >= 500)
        if five:
            failures.append(f"{five} answers 5xx")
        if poll_ms and max(poll_ms) > 10000:
            failures.append(f"the API took {max(poll_ms):.0f} ms to answer once")
        for e in not_recovered:
            if e["kind"] != "battery_sag":
                failures.append(f"{e['robot']}: {e['kind']} ending at {e['end'] - started:.1f} s not recovered within 30 s")
            # What the robot showed meanwhile: its states and last errors, as they changed.
            seen = []
            for t, robots in samples:
                if e["begin"] - 1 <= t <= e["end"] + 30:
                    r = robots[e["robot"]]
                    what = (r["state"], r["last_error"], r["counters"]["cycles"] > 0)
                    if not seen or seen[-1][1] != what:
                        seen.append((t - started, what))
            print(f"  {e['robot']} {e['kind']} {e['begin'] - started:.1f}-{e['end'] - started:.1f} s: "
                  + "; ".join(f"{t:.1f} s {st} ({err})" for t, (st, err, _) in seen[:12]))
        for s in streams:
            s["sock"].close()
    finally:
        daemon.terminate()
        code = daemon.wait(20)
        if code != 0:
            failures.append(f"nxtloopd exited with {code} at SIGTERM")
    for f in failures:
        print(f"FAIL: {f}")
    if a.check and failures:
        sys.exit(1)


if __name__ == "__main__":
    main()
