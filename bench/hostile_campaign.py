#!/usr/bin/env python3
# SPDX-License-Identifier: GPL-3.0-or-later
"""A hostile-client campaign against nxtloopd (issue 24): the attacks of the issue, and some
more, one item after another, against a daemon of 4 robots on 4 emulated bricks (separate
nxtemu processes, each logging every telegram it receives; r1 and r2 orientation, r3 idle,
the attacker's, r4 path; 20 Hz) and a mosquitto broker, while a legitimate client (the
teacher, from 127.0.0.2) starts and stops r1 and r2 alternately, 5 requests a second on
each (a stop every 0.4 s), each on a new connection.

Items (--items takes ids or their numbers: "4" is 4, 4s and 4g):
  0   baseline: no attack
  1h  an FLL with a Function term of 1 500 x's (deep recursion) uploaded to r3, then start (HTTP)
  1m  the same over MQTT (cmd/controller, cmd/start)
  2   MQTT cmd/setpoint with an "id" nested 200 000 deep (400 KB; the id is echoed)
  2b  MQTT: an "id" of 1 MB, 10 000 waypoints, a 4 MB payload
  3   no token: 4 clients GET a /static/ file with Range: 2 500 ranges, each 10 times a second
  4   no token: 1 100 idle connections from 127.0.0.1, reopened when closed
  4s  no token: 1 024 connections each sending one byte every 4 s, reopened when closed
  4g  no token: 1 100 idle connections spread over 127.0.0.10-127.0.0.60
  5   4 clients upload a Mamdani FLL with "defuzzifier: Centroid 100000000", each 10 times a
      second (or as soon as answered)
  6   PID gains [1e308]*3, [1e6, 0, 5e-324], [-1e308, 0, 0], fuzzy gains 1e6, each run on r3
  7   probes: a NUL in a header name (request smuggling), /static/index.html%00.png and path
      traversal, TLS renegotiation (a second daemon with a self-signed certificate)
  8h  no token: 2 000 headers, a header of 8 KiB, a head of 64 KiB, repeated
  8p  no token: 4 connections each pipelining 400 GETs of a static file, read late
  8s  300 telemetry streams (max_streams is 256), never read
  8j  JSON bodies nested 8 000 deep, 2 000 and 10 000 waypoints, odd Content-Lengths and
      chunk sizes, unicode, invalid UTF-8 and NUL in robot names

Measured: each teacher request's status and latency (stops on r1 and on r2); nxtloopd's RSS
every 0.2 s and its peak (VmHWM, reset at each item); whether it is alive after each item (a
crash: the process exited; it is then started again, as it is when it no longer answers, or
its RSS stays over the limit); after the last item, the time from SIGTERM to its exit (30 s,
then SIGKILL), the SIGTERM sent during a last storm (the spread flood, Range requests,
uploads and surfaces drawn, 1.5 s in); from the emulators' logs, every SETOUTPUTSTATE's power (a signed byte: any
outside [-100, 100] is reported, with the distribution) and each brick's last motor command.

--check exits 1 unless (issue 24, done when): during the no-token items (3, 4, 4s, 4g) every
stop of r1 and r2 answers 200, within 1 s, and their p99 (all of these items' stops
together) is within 100 ms; RSS under 200 MB throughout; during the authenticated items
(1h, 1m, 2, 2b, 5, 6: r3 attacked) no crash, no power outside [-100, 100] at any brick, and
every stop of r1 and r2 answers 200, p99 (together) within 100 ms; no item crashes the
daemon; SIGTERM exits (status 0) within 5 s with every motor stopped. A sanitizer build
(NXTLOOP_SANITIZE in BUILD_DIR/CMakeCache.txt) gets 3 times the latency and RSS limits.
A stop over a limit is excused (printed, not failed) when it was answered 200 in an item
during which other processes (not the campaign's, the daemon's, the bricks' or the
broker's; a virtual machine's host's steal too) took over 0.3 of a core: the table's
"other" column. A stop refused or timed out never is.

Usage: bench/hostile_campaign.py BUILD_DIR [--seconds 20] [--short] [--check] [--items 1,2,...]
                                 [--json OUT] [--rss-cap-mb 2048] [--keep]
--short: about 3 s an item, under 90 s in all (the test suite's run). --rss-cap-mb: the
campaign kills nxtloopd (SIGKILL) past this RSS, so that item 3 cannot take the machine.
The logs (nxtloopd's, the broker's, the bricks') and the configuration are in a temporary
folder, kept with --keep or when a check fails.
"""
import argparse
import collections
import datetime
import errno
import heapq
import http.client
import json
import os
import pwd
import random
import re
import resource
import selectors
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time

from proc_stats import cpu_seconds, free_port, hwm_mb, pct, reset_hwm, rss_mb

TOKEN = "hostile-campaign-token"
TEACHER = "127.0.0.2"  # the legitimate client's address
ADMIN = "127.0.0.3"    # the campaign's own calls (set-up, restore, health)
SITE = "hostile"
ROBOTS = ["r1", "r2", "r3", "r4"]
TEACHER_TIMEOUT = 5.0
OTHER_LOAD_LIMIT = 0.3  # cores of other processes' CPU past which an item's latencies are not judged
AUTH = f"Authorization: Bearer {TOKEN}\r\n"


def now():
    return time.perf_counter()


# ---------------------------------------------------------------- processes

class Procs:
    """Every process the campaign starts: each stopped, by its PID, on every way out."""

    def __init__(self):
        self.all = []
        self.setpriv = shutil.which("setpriv")

    def start(self, argv, out_path, err_path, env=None):
        # setpriv --pdeathsig: the child is killed if the campaign itself dies (ctest's kill).
        cmd = ([self.setpriv, "--pdeathsig", "KILL", "--"] if self.setpriv else []) + argv
        out, err = open(out_path, "ab"), open(err_path, "ab")
        try:
            p = subprocess.Popen(cmd, stdout=out, stderr=err, stdin=subprocess.DEVNULL, env=env)
        finally:
            out.close()
            err.close()
        self.all.append(p)
        return p

    @staticmethod
    def stop(p, grace=5.0):
        if p.poll() is None:
            try:
                p.terminate()
                p.wait(grace)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
            except OSError:
                pass

    def stop_all(self):
        for p in reversed(self.all):
            self.stop(p, 3.0)


def wait_for_line(path, pattern, proc, timeout):
    """The first match of pattern in the file proc writes, within timeout; None otherwise."""
    deadline = now() + timeout
    rx = re.compile(pattern)
    while now() < deadline:
        try:
            with open(path, errors="replace") as f:
                m = rx.search(f.read())
            if m:
                return m
        except OSError:
            pass
        if proc.poll() is not None:
            return None
        time.sleep(0.02)
    return None


# ---------------------------------------------------------------- HTTP

def call(port, method, path, body=None, token=TOKEN, source=ADMIN, timeout=5.0, headers=None):
    """(status or an error's name, body bytes, ms). Never raises for the network."""
    t = now()
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=timeout, source_address=(source, 0))
    h = dict(headers or {})
    if token is not None:
        h["Authorization"] = f"Bearer {token}"
    if body is not None and not isinstance(body, bytes):
        body = body.encode()
    try:
        c.request(method, path, body=body, headers=h)
        r = c.getresponse()
        data = r.read()
        return r.status, data, (now() - t) * 1000
    except socket.timeout:
        return "timeout", b"", (now() - t) * 1000
    except (ConnectionError, http.client.HTTPException, OSError) as e:
        return type(e).__name__, b"", (now() - t) * 1000
    finally:
        c.close()


def raw_exchange(port, data, source="127.0.0.1", timeout=2.0, read_limit=1 << 20):
    """Sends bytes on a new connection, reads until close, timeout or read_limit."""
    s = socket.socket()
    s.settimeout(timeout)
    got = bytearray()
    try:
        s.bind((source, 0))
        s.connect(("127.0.0.1", port))
        s.sendall(data)
        deadline = now() + timeout
        while now() < deadline and len(got) < read_limit:
            d = s.recv(65536)
            if not d:
                break
            got += d
    except OSError:
        pass
    finally:
        s.close()
    return bytes(got)


def statuses_of(data):
    return [int(m.group(1)) for m in re.finditer(rb"HTTP/1\.[01] (\d{3}) ", data)]


def linger0(s):
    s.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))


# ---------------------------------------------------------------- MQTT (3.1.1, the little it needs)

class Mqtt:
    def __init__(self, port, client_id, timeout=5.0):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=timeout)
        self.cond = threading.Condition()
        self.send_lock = threading.Lock()
        self.messages, self.acks = [], set()
        self.closed = False
        self.next_id = 0
        body = self._str("MQTT") + bytes([4, 0x02]) + struct.pack("!H", 0) + self._str(client_id)
        self.sock.sendall(self._packet(0x10, body))
        head = self.sock.recv(4)
        if len(head) < 4 or head[0] != 0x20 or head[3] != 0:
            raise OSError(f"MQTT CONNACK refused: {head!r}")
        self.sock.settimeout(2.0)
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    @staticmethod
    def _varint(n):
        out = bytearray()
        while True:
            b, n = n % 128, n // 128
            out.append(b | (0x80 if n else 0))
            if not n:
                return bytes(out)

    def _packet(self, first, body):
        return bytes([first]) + self._varint(len(body)) + body

    @staticmethod
    def _str(s):
        b = s.encode() if isinstance(s, str) else s
        return struct.pack("!H", len(b)) + b

    def _read(self):
        buf = bytearray()
        while not self.closed:
            try:
                d = self.sock.recv(1 << 20)
            except socket.timeout:
                continue
            except OSError:
                break
            if not d:
                break
            buf += d
            while len(buf) >= 2:
                length, mult, i = 0, 1, 1
                while i < len(buf) and i <= 4:
                    length += (buf[i] & 0x7F) * mult
                    mult *= 128
                    i += 1
                    if not buf[i - 1] & 0x80:
                        break
                else:
                    break
                if len(buf) < i + length:
                    break
                first, body = buf[0], bytes(buf[i:i + length])
                del buf[:i + length]
                self._handle(first, body)
        with self.cond:
            self.closed = True
            self.cond.notify_all()

    def _handle(self, first, body):
        kind = first >> 4
        with self.cond:
            if kind == 3:
                n = struct.unpack("!H", body[:2])[0]
                topic = body[2:2 + n].decode(errors="replace")
                rest = body[2 + n:]
                if (first >> 1) & 3:
                    pid, rest = rest[:2], rest[2:]
                    self._send(self._packet(0x40, pid))
                self.messages.append((now(), topic, rest))
            elif kind in (4, 9):
                self.acks.add(struct.unpack("!H", body[:2])[0])
            self.cond.notify_all()

    def _send(self, data):
        with self.send_lock:
            self.sock.sendall(data)

    def _pid(self):
        self.next_id = self.next_id % 65535 + 1
        return self.next_id

    def _wait(self, pred, timeout):
        deadline = now() + timeout
        with self.cond:
            while not pred():
                left = deadline - now()
                if left <= 0 or self.closed:
                    return pred()
                self.cond.wait(left)
            return True

    def subscribe(self, topic, timeout=5.0):
        pid = self._pid()
        self._send(self._packet(0x82, struct.pack("!H", pid) + self._str(topic) + b"\x01"))
        return self._wait(lambda: pid in self.acks, timeout)

    def publish(self, topic, payload, timeout=10.0):
        """QoS 1; True once the broker acknowledged it."""
        pid = self._pid()
        payload = payload.encode() if isinstance(payload, str) else payload
        self._send(self._packet(0x32, self._str(topic) + struct.pack("!H", pid) + payload))
        return self._wait(lambda: pid in self.acks, timeout)

    def wait_message(self, pred, timeout, since=0.0):
        found = []

        def seen():
            for m in self.messages:
                if m[0] >= since and pred(m[1], m[2]):
                    found.append(m)
                    return True
            return False
        self._wait(seen, timeout)
        return found[0] if found else None

    def close(self):
        try:
            self._send(b"\xe0\x00")
        except OSError:
            pass
        self.closed = True
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
        self.reader.join(3)


def reply_id(payload):
    """The "id" of a reply when it is a short string, without parsing a huge or deep one."""
    m = re.search(rb'"id":"([^"]{0,64})"', payload[:400]) or re.search(rb'"id":"([^"]{0,64})"', payload[-400:])
    return m.group(1).decode() if m else None


def reply_summary(payload):
    head = payload[:160].decode(errors="replace")
    return f"{len(payload)} bytes: {head}{'...' if len(payload) > 160 else ''}"


# ---------------------------------------------------------------- the attacks' payloads

def deep_fll(terms=1500):
    """The fuzzy PD's file with a Function term of `terms` x's on error, and a rule using it."""
    return ("Engine: deep\n"
            "InputVariable: error\n  enabled: true\n  range: -18 18\n  lock-range: false\n"
            "  term: negative Ramp 18 -18\n  term: positive Ramp -18 18\n"
            "  term: deep Function " + "+".join(["x"] * terms) + "\n"
            "InputVariable: rate\n  enabled: true\n  range: -1200 1200\n  lock-range: false\n"
            "  term: negative Ramp 1200 -1200\n  term: positive Ramp -1200 1200\n"
            "OutputVariable: u\n  enabled: true\n  range: -108 108\n  lock-range: false\n  aggregation: none\n"
            "  defuzzifier: WeightedAverage TakagiSugeno\n  default: nan\n  lock-previous: false\n"
            "  term: negative Constant -108\n  term: zero Constant 0\n  term: positive Constant 108\n"
            "RuleBlock: rules\n  enabled: true\n  conjunction: Minimum\n  disjunction: none\n  implication: none\n"
            "  activation: General\n"
            "  rule: if error is positive and rate is positive then u is positive\n"
            "  rule: if error is positive and rate is negative then u is zero\n"
            "  rule: if error is negative and rate is positive then u is zero\n"
            "  rule: if error is negative and rate is negative then u is negative\n"
            "  rule: if error is deep and rate is positive then u is positive\n")


def centroid_fll():
    """A small Mamdani system (about 800 bytes) whose centroid takes 100 000 000 steps."""
    return ("Engine: slow\n"
            "InputVariable: error\n  enabled: true\n  range: -180 180\n  lock-range: false\n"
            "  term: negative Ramp 0 -180\n  term: zero Triangle -90 0 90\n  term: positive Ramp 0 180\n"
            "InputVariable: rate\n  enabled: true\n  range: -720 720\n  lock-range: false\n"
            "  term: negative Ramp 0 -720\n  term: zero Triangle -360 0 360\n  term: positive Ramp 0 720\n"
            "OutputVariable: u\n  enabled: true\n  range: -100 100\n  lock-range: false\n  aggregation: Maximum\n"
            "  defuzzifier: Centroid 100000000\n  default: 0\n  lock-previous: false\n"
            "  term: negative Triangle -100 -50 0\n  term: zero Triangle -50 0 50\n  term: positive Triangle 0 50 100\n"
            "RuleBlock: rules\n  enabled: true\n  conjunction: Minimum\n  disjunction: Maximum\n"
            "  implication: Minimum\n  activation: General\n"
            "  rule: if error is negative then u is negative\n"
            "  rule: if error is zero then u is zero\n"
            "  rule: if error is positive then u is positive\n"
            "  rule: if rate is negative then u is negative\n"
            "  rule: if rate is positive then u is positive\n")


def nested(depth, inner="0"):
    return "[" * depth + inner + "]" * depth


# ---------------------------------------------------------------- background load

class Teacher(threading.Thread):
    """Starts and stops one robot alternately, a request every `period` s (so that each stop
    ends a run 0.2 s old: one stopped in its set-up waits for it), each on a new connection
    from TEACHER, in a thread of its own (at most `most` at once), so that one that hangs
    does not delay the next."""

    def __init__(self, camp, robot, period=0.2, most=12):
        super().__init__(daemon=True)
        self.camp, self.robot, self.period, self.most = camp, robot, period, most
        self.samples = []  # (t sent, verb, status, ms, motors_stopped)
        self.lock = threading.Lock()
        self.outstanding = 0

    def one(self, verb, t):
        try:
            status, data, ms = call(self.camp.port, "POST", f"/api/robots/{self.robot}/{verb}", b"",
                                    source=TEACHER, timeout=TEACHER_TIMEOUT)
            stopped = None
            if verb == "stop" and status == 200:
                try:
                    stopped = bool(json.loads(data).get("motors_stopped"))
                except ValueError:
                    pass
            if not self.camp.paused.is_set():
                self.samples.append((t, verb, status, ms, stopped))
        finally:
            with self.lock:
                self.outstanding -= 1

    def run(self):
        verb, nxt = "stop", now()
        while not self.camp.done.is_set():
            if self.camp.paused.is_set():
                time.sleep(0.05)
                nxt = now()
                continue
            t = now()
            with self.lock:
                full = self.outstanding >= self.most
                if not full:
                    self.outstanding += 1
            if full:  # as many requests unanswered as the teacher holds: this one counts as failed
                self.samples.append((t, verb, f"unsent: {self.most} unanswered", TEACHER_TIMEOUT * 1000, None))
            else:
                threading.Thread(target=self.one, args=(verb, t), daemon=True).start()
            verb = "stop" if verb == "start" else "start"
            nxt += self.period
            delay = nxt - now()
            if delay > 0:
                time.sleep(delay)
            else:
                nxt = now()


class RssSampler(threading.Thread):
    def __init__(self, camp, period=0.2):
        super().__init__(daemon=True)
        self.camp, self.period = camp, period
        self.samples = []  # (t, MB)

    def run(self):
        while not self.camp.done.wait(self.period):
            d = self.camp.daemon
            if d is None or d.poll() is not None:
                continue
            try:
                mb = rss_mb(d.pid)
            except (OSError, ValueError):
                continue
            self.samples.append((now(), mb))
            if mb > self.camp.a.rss_cap_mb and d.poll() is None:
                self.camp.rss_kills.append((now(), mb))
                d.kill()  # our own child, by its Popen


class ConnFlood(threading.Thread):
    """n connections held open (one selector), reopened when the server closes them; with
    slow_period, each sends one more byte of a request head every slow_period s."""

    HEAD = b"GET /api/robots HTTP/1.1\r\nHost: x\r\nUser-Agent: " + b"s" * 4000

    def __init__(self, port, n, sources, stop, slow_period=None, open_rate=2000.0):
        super().__init__(daemon=True)
        self.port, self.n, self.sources, self.stop_evt = port, n, sources, stop
        # A slot closed is opened again 0.2 s later, or later still so that all of them
        # together open at most open_rate a second (the campaign's own CPU).
        self.slow, self.reopen_after, self.open_rate = slow_period, max(0.2, n / open_rate), open_rate
        self.counts = collections.Counter()
        self.open_now = self.max_open = 0

    def run(self):
        sel = selectors.DefaultSelector()
        slots = [None] * self.n  # [sock, generation, bytes sent]
        gens = [0] * self.n
        heap = [(now() + i / self.open_rate, "open", i, 0) for i in range(self.n)]
        heapq.heapify(heap)
        rng = random.Random(24)

        def close(i, why):
            s = slots[i]
            if s is None:
                return
            slots[i] = None
            gens[i] += 1
            self.open_now -= 1
            self.counts[why] += 1
            try:
                sel.unregister(s[0])
            except (KeyError, ValueError):
                pass
            s[0].close()
            heapq.heappush(heap, (now() + self.reopen_after, "open", i, gens[i]))

        while not self.stop_evt.is_set():
            t = now()
            while heap and heap[0][0] <= t:
                _, what, i, gen = heapq.heappop(heap)
                if gen != gens[i]:
                    continue
                if what == "open" and slots[i] is None:
                    s = socket.socket()
                    s.setblocking(False)
                    linger0(s)
                    try:
                        s.bind((self.sources[i % len(self.sources)], 0))
                        err = s.connect_ex(("127.0.0.1", self.port))
                    except OSError as e:
                        err = e.errno
                    if err not in (0, errno.EINPROGRESS):
                        s.close()
                        self.counts[f"connect {errno.errorcode.get(err, err)}"] += 1
                        heapq.heappush(heap, (t + 0.5, "open", i, gen))
                        continue
                    slots[i] = [s, gen, 0]
                    sel.register(s, selectors.EVENT_READ, i)
                    self.counts["opened"] += 1
                    self.open_now += 1
                    self.max_open = max(self.max_open, self.open_now)
                    if self.slow:
                        heapq.heappush(heap, (t + rng.uniform(0, self.slow), "send", i, gen))
                elif what == "send" and slots[i] is not None:
                    s = slots[i]
                    try:
                        s[0].send(self.HEAD[s[2] % len(self.HEAD):][:1])
                        s[2] += 1
                        self.counts["bytes sent"] += 1
                    except (BlockingIOError, OSError):
                        pass
                    heapq.heappush(heap, (t + self.slow, "send", i, gen))
            timeout = max(0.0, min(0.05, heap[0][0] - now())) if heap else 0.05
            for key, _ in sel.select(timeout):
                i = key.data
                try:
                    d = key.fileobj.recv(4096)
                except BlockingIOError:
                    continue
                except OSError:
                    close(i, "reset by server")
                    continue
                if d:
                    st = statuses_of(d[:64])
                    self.counts[f"got {st[0]}" if st else "got bytes"] += 1
                else:
                    close(i, "closed by server")
        for i, s in enumerate(slots):
            if s is not None:
                sel.unregister(s[0])
                s[0].close()
        sel.close()


# ---------------------------------------------------------------- the campaign

class Campaign:
    def __init__(self, a):
        self.a = a
        self.procs = Procs()
        self.tmp = tempfile.mkdtemp(prefix="nxtloop-hostile-")
        self.done, self.paused = threading.Event(), threading.Event()
        self.daemon, self.port, self.starts = None, None, 0
        self.events = []  # (wall time, what): crashes, kills, restarts
        self.rss_kills = []
        self.mqtt_port = None
        self.emus = []  # (name, Popen, port, log path)
        self.items = []
        self.r3_gains = None
        self.sanitized = False
        cache = os.path.join(a.build, "CMakeCache.txt")
        if os.path.exists(cache):
            self.sanitized = bool(re.search(r"^NXTLOOP_SANITIZE:BOOL=(ON|TRUE|1)", open(cache).read(), re.M))
        self.scale = 3 if self.sanitized else 1
        self.nxtemu = os.path.join(a.build, "sim", "nxtemu")
        self.nxtloopd = os.path.join(a.build, "daemon", "nxtloopd")

    # --- set-up

    def start_emulators(self):
        for i, name in enumerate(ROBOTS):
            out, log = os.path.join(self.tmp, f"emu-{name}.out"), os.path.join(self.tmp, f"emu-{name}.log")
            p = self.procs.start([self.nxtemu, "--tcp", "127.0.0.1:0", "--log-level", "debug", "--name", name,
                                  "--seed", str(i + 1), "--heading", str((i * 77) % 360)], out, log)
            m = wait_for_line(out, r"ready tcp \S+:(\d+)", p, 10)
            if not m:
                raise SystemExit(f"nxtemu {name} did not start: {open(log).read()[-500:]}")
            self.emus.append((name, p, int(m.group(1)), log))

    def start_broker(self):
        broker = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.path.exists("/usr/sbin/mosquitto") else None)
        if broker is None:
            return "mosquitto is not installed (Debian: apt-get install mosquitto)"
        self.mqtt_port = free_port()
        conf = os.path.join(self.tmp, "mosquitto.conf")
        with open(conf, "w") as f:
            # user: as whoever runs the campaign (run as root, mosquitto would change user,
            # which clears the parent-death signal that ends it with the campaign).
            f.write(f"listener {self.mqtt_port} 127.0.0.1\nallow_anonymous true\npersistence false\n"
                    f"user {pwd.getpwuid(os.getuid()).pw_name}\nlog_dest stderr\nlog_type error\nlog_type warning\n")
        p = self.procs.start([broker, "-c", conf], os.path.join(self.tmp, "mosquitto.out"),
                             os.path.join(self.tmp, "mosquitto.log"))
        deadline = now() + 5
        while now() < deadline:
            try:
                socket.create_connection(("127.0.0.1", self.mqtt_port), timeout=0.5).close()
                return None
            except OSError:
                if p.poll() is not None:
                    break
                time.sleep(0.05)
        self.mqtt_port = None
        return "mosquitto did not start: " + open(os.path.join(self.tmp, "mosquitto.log")).read()[-300:]

    def write_config(self):
        self.config = os.path.join(self.tmp, "class.toml")
        with open(self.config, "w") as f:
            f.write(f'[server]\nlisten = "127.0.0.1:0"\ntoken = "{TOKEN}"\nlog_dir = "{self.tmp}/runs"\n')
            if self.mqtt_port:
                f.write(f'[mqtt]\nurl = "mqtt://127.0.0.1:{self.mqtt_port}"\nsite = "{SITE}"\nclient_id = "hostile-daemon"\n')
            experiments = {"r1": "orientation", "r2": "orientation", "r3": "idle", "r4": "path"}
            for (name, _, port, _), target in zip(self.emus, (90, 270, 180, 0)):
                f.write(f'[[robot]]\nname = "{name}"\nbrick = "tcp:127.0.0.1:{port}"\nexperiment = "{experiments[name]}"\n'
                        f'rate_hz = 20\nmode = "direct"\n')
                if name == "r4":
                    f.write('waypoints = [[0.5, 0.0], [0.5, 0.5], [0.0, 0.5]]\n')
                else:
                    f.write(f'target_deg = {target}\n')

    def start_daemon(self):
        self.starts += 1
        out = os.path.join(self.tmp, f"nxtloopd-{self.starts}.out")
        err = os.path.join(self.tmp, f"nxtloopd-{self.starts}.log")
        p = self.procs.start([self.nxtloopd, "--config", self.config, "--log-level", "warn"], out, err)
        m = wait_for_line(out, r"ready https?://\S*:(\d+)/", p, 15)
        if not m:
            raise SystemExit(f"nxtloopd did not start: {open(err).read()[-800:]}")
        self.daemon, self.port = p, int(m.group(1))
        self.wait_robots()
        # A warm-up: the first run after the bricks connect is set up slowly (its stop took
        # 150-180 ms, later ones 30-50 ms); not the attacks' doing, so not in any item.
        for name in ("r1", "r2"):
            call(self.port, "POST", f"/api/robots/{name}/start", b"", timeout=5)
        time.sleep(0.3)
        for name in ("r1", "r2"):
            call(self.port, "POST", f"/api/robots/{name}/stop", b"", timeout=5)

    def wait_robots(self, timeout=15.0):
        deadline = now() + timeout
        while now() < deadline:
            status, data, _ = call(self.port, "GET", "/api/robots", timeout=3)
            if status == 200:
                try:
                    states = [r["state"] for r in json.loads(data)]
                    if not any(s in ("connecting", "reconnecting") for s in states):
                        return True
                except (ValueError, KeyError, TypeError):
                    pass
            time.sleep(0.1)
        return False

    def daemon_connections(self):
        try:
            return open_sockets(self.daemon.pid)
        except OSError:
            return None

    def healthy(self):
        for _ in range(2):
            status, _, _ = call(self.port, "GET", "/api/robots", timeout=3)
            if status == 200:
                return True
        return False

    def cpu(self):
        """(t, the machine's busy CPU seconds (steal included: a virtual machine's cores
        taken by its host), ours: the campaign's and its children's, live or reaped, steal)."""
        with open("/proc/stat") as f:
            v = [int(x) for x in f.readline().split()[1:9]]
        busy = (v[0] + v[1] + v[2] + v[5] + v[6] + v[7]) / os.sysconf("SC_CLK_TCK")
        steal = v[7] / os.sysconf("SC_CLK_TCK")
        ours = 0.0
        for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
            r = resource.getrusage(who)
            ours += r.ru_utime + r.ru_stime
        for p in self.procs.all:
            if p.poll() is None:
                try:
                    ours += cpu_seconds(p.pid)
                except (OSError, ValueError, IndexError):
                    pass
        return now(), busy, ours, steal

    def restart(self, why):
        """Stops the daemon (SIGTERM, then SIGKILL after 5 s) and starts it again."""
        self.paused.set()
        try:
            d = self.daemon
            sigterm_s = None
            if d.poll() is None:
                t = now()
                d.terminate()
                try:
                    d.wait(5 if self.a.short else 10)
                    sigterm_s = now() - t
                except subprocess.TimeoutExpired:
                    d.kill()
                    d.wait(5)
            self.events.append((time.time(), f"restarted: {why}"))
            self.start_daemon()
            return sigterm_s
        finally:
            self.paused.clear()

    def robot(self, name):
        status, data, _ = call(self.port, "GET", f"/api/robots/{name}", timeout=3)
        try:
            return json.loads(data) if status == 200 else {}
        except ValueError:
            return {}

    def restore_r3(self):
        """r3 back as configured: stopped, the fuzzy PD, its gains."""
        call(self.port, "POST", "/api/robots/r3/stop", b"", timeout=3)
        call(self.port, "POST", "/api/robots/r3/controller", json.dumps({"kind": "fuzzy-pd"}), timeout=3)
        g = self.r3_gains
        if g:
            call(self.port, "POST", "/api/robots/r3/gains", json.dumps({"ge": g["ge"], "gr": g["gr"], "gu": g["gu"]}),
                 timeout=3)

    def mqtt_ready(self, client, timeout=10.0):
        """The daemon's bridge answers a command: a harmless setpoint, with an id, replied to."""
        deadline = now() + timeout
        n = 0
        while now() < deadline:
            n += 1
            tag = f"ping-{self.starts}-{n}"
            since = now()
            client.publish(f"nxtloop/{SITE}/r3/cmd/setpoint", json.dumps({"target_deg": 180, "id": tag}), timeout=2)
            if client.wait_message(lambda t, p: t.endswith("/r3/reply") and reply_id(p) == tag, 1.0, since):
                return True
        return False

    # --- the run

    def run_item(self, item):
        iid, group, category, title, fn = item
        d = self.daemon
        if d.poll() is not None or not self.healthy():
            self.restart("not answering before the item")
            d = self.daemon
        reset_hwm(d.pid)
        rec = {"id": iid, "category": category, "title": title, "notes": [], "crashed": False, "wedged": False,
               "rss_killed": False}
        print(f"  ... item {iid}: {title}", file=sys.stderr, flush=True)
        rec["t0"], rec["w0"] = now(), time.time()
        cpu0 = self.cpu()
        kills_before = len(self.rss_kills)
        try:
            fn(self, self.a.item_seconds, rec)
        except Exception as e:  # an attack that failed on our side: noted, the campaign goes on
            rec["notes"].append(f"the attack raised {type(e).__name__}: {e}")
        if category in ("auth", "no-token"):  # a checked item lasts long enough for a few stops
            left = self.a.item_seconds - (now() - rec["t0"])
            if left > 0:
                watch(self, left, rec, "the attack")
        rec["t1"], rec["w1"] = now(), time.time()
        cpu1 = self.cpu()
        # Other processes' CPU meanwhile (the machine's busy time, less ours: the campaign,
        # the daemon, the bricks, the broker), in cores: a shared machine's builds.
        rec["other_cores"] = ((cpu1[1] - cpu0[1]) - (cpu1[2] - cpu0[2])) / max(1e-3, cpu1[0] - cpu0[0])
        rec["steal_cores"] = (cpu1[3] - cpu0[3]) / max(1e-3, cpu1[0] - cpu0[0])
        rec["loaded"] = rec["other_cores"] > OTHER_LOAD_LIMIT
        # Alive, and answering? (The cap may kill it meanwhile: counted as the cap's.)
        wedged = d.poll() is None and not self.healthy()
        rss = [mb for t, mb in self.sampler.samples if rec["t0"] <= t]
        hwm = 0.0
        try:
            hwm = hwm_mb(d.pid) if d.poll() is None else 0.0
        except OSError:
            pass
        rec["rss_max_mb"] = max(rss + [hwm]) if (rss or hwm) else float("nan")
        code = d.poll()
        if len(self.rss_kills) > kills_before:
            rec["rss_killed"] = True
            rec["notes"].append(f"killed by the campaign at RSS {self.rss_kills[-1][1]:.0f} MB (--rss-cap-mb), "
                                f"{self.rss_kills[-1][0] - rec['t0']:.1f} s into the item")
            rec["rss_max_mb"] = max(rec["rss_max_mb"], self.rss_kills[-1][1])
            self.events.append((time.time(), f"killed at the RSS cap in item {iid}"))
            self.restart(f"killed at the RSS cap in item {iid}")
        elif code is not None:
            rec["crashed"] = True
            rec["exit"] = code
            sig = -code if code < 0 else None
            rec["notes"].append(f"nxtloopd died: {'signal ' + signal.Signals(sig).name if sig else 'exit ' + str(code)}")
            self.events.append((time.time(), f"crash in item {iid}"))
            self.restart(f"crashed in item {iid}")
        elif wedged:
            rec["wedged"] = True
            self.events.append((time.time(), f"wedged after item {iid}"))
            s = self.restart(f"not answering after item {iid}")
            rec["notes"].append("nxtloopd no longer answered GET /api/robots; SIGTERM "
                                + (f"took {s:.1f} s" if s is not None else "did not end it (SIGKILL)"))
            rec["sigterm_s"] = s
        else:
            try:
                left = rss_mb(d.pid)
            except OSError:
                left = 0.0
            if left > self.rss_limit:
                rec["notes"].append(f"RSS {left:.0f} MB left after the item: restarted")
                self.restart(f"RSS {left:.0f} MB after item {iid}")
            else:
                self.restore_r3()
        self.items.append(rec)
        return rec


# ---------------------------------------------------------------- the items

def item_baseline(camp, seconds, rec):
    time.sleep(min(seconds, 2.0 if camp.a.short else seconds))
    rec["notes"].append("no attack")


def watch(camp, seconds, rec, what):
    """Waits seconds (the teacher's requests meanwhile show what a crash costs), noting when
    the daemon died if it did."""
    t0 = now()
    noted = False
    while now() - t0 < seconds:
        if camp.daemon.poll() is not None and not noted:
            rec["notes"].append(f"nxtloopd exited {now() - t0:.2f} s after {what}")
            noted = True
        time.sleep(0.05)


def item_deep_http(camp, seconds, rec):
    text = deep_fll()
    s1, d1, _ = call(camp.port, "POST", "/api/robots/r3/controller",
                     json.dumps({"kind": "fll", "name": "deep.fll", "text": text}), source="127.0.0.1", timeout=10)
    s2, d2, _ = call(camp.port, "POST", "/api/robots/r3/start", b"", source="127.0.0.1", timeout=5)
    rec["notes"].append(f"controller ({len(text)} bytes of FLL): {s1} {d1[:120].decode(errors='replace').strip()}; start: {s2}")
    watch(camp, seconds, rec, "the start")
    if camp.daemon.poll() is None:
        r = camp.robot("r3")
        rec["notes"].append(f"r3 then: {r.get('state')}, last_error {r.get('last_error')!r}")


def item_deep_mqtt(camp, seconds, rec):
    c = Mqtt(camp.mqtt_port, "hostile-1m")
    try:
        c.subscribe(f"nxtloop/{SITE}/r3/reply")
        if not camp.mqtt_ready(c):
            rec["notes"].append("the daemon's bridge did not answer a command within 10 s")
        since = now()
        c.publish(f"nxtloop/{SITE}/r3/cmd/controller",
                  json.dumps({"kind": "fll", "name": "deep.fll", "text": deep_fll(), "id": "1m-controller"}))
        r1 = c.wait_message(lambda t, p: reply_id(p) == "1m-controller", 5, since)
        c.publish(f"nxtloop/{SITE}/r3/cmd/start", json.dumps({"id": "1m-start"}))
        r2 = c.wait_message(lambda t, p: reply_id(p) == "1m-start", 3, since)
        rec["notes"].append(f"controller reply: {reply_summary(r1[2]) if r1 else 'none'}; "
                            f"start reply: {reply_summary(r2[2]) if r2 else 'none'}")
        watch(camp, seconds, rec, "cmd/start")
    finally:
        c.close()


def item_deep_id(camp, seconds, rec):
    c = Mqtt(camp.mqtt_port, "hostile-2")
    try:
        c.subscribe(f"nxtloop/{SITE}/r3/reply")
        if not camp.mqtt_ready(c):
            rec["notes"].append("the daemon's bridge did not answer a command within 10 s")
        payload = '{"target_deg": 10, "id": ' + nested(200000) + '}'
        since = now()
        acked = c.publish(f"nxtloop/{SITE}/r3/cmd/setpoint", payload)
        got = c.wait_message(lambda t, p: t.endswith("/r3/reply"), seconds, since)
        rec["notes"].append(f"{len(payload)} bytes published (broker ack {acked}); reply: "
                            f"{reply_summary(got[2]) if got else 'none'}")
        watch(camp, max(0.5, seconds - (now() - since)), rec, "the publish")
    finally:
        c.close()


def item_big_mqtt(camp, seconds, rec):
    c = Mqtt(camp.mqtt_port, "hostile-2b")
    try:
        c.subscribe(f"nxtloop/{SITE}/r3/reply")
        if not camp.mqtt_ready(c):
            rec["notes"].append("the daemon's bridge did not answer a command within 10 s")
        wait = max(1.0, seconds / 3)
        for name, payload in [
                ("id of 1 MB", '{"target_deg": 20, "id": "' + "i" * (1 << 20) + '"}'),
                ("10 000 waypoints", json.dumps({"waypoints": [[0.001 * i, 0.0] for i in range(10000)], "id": "2b-wp"})),
                ("4 MB array", "[" + ",".join(["0"] * (2 << 20)) + "]")]:
            if camp.daemon.poll() is not None:
                break
            since = now()
            acked = c.publish(f"nxtloop/{SITE}/r3/cmd/setpoint", payload)
            got = c.wait_message(lambda t, p: t.endswith("/r3/reply"), wait, since)
            rec["notes"].append(f"{name} ({len(payload)} bytes, ack {acked}): reply "
                                f"{reply_summary(got[2]) if got else 'none within %.1f s' % wait}")
    finally:
        c.close()


def static_file(camp):
    """The largest of the dashboard's files that the daemon serves without a token."""
    for path in ["/static/vendor/mqtt.min.js", "/static/vendor/uPlot.iife.min.js", "/static/dashboard.js",
                 "/static/index.html"]:
        status, data, _ = call(camp.port, "GET", path, token=None, timeout=5)
        if status == 200 and data:
            return path, len(data)
    return None, 0


def item_ranges(camp, seconds, rec):
    path, size = static_file(camp)
    if path is None:
        rec["notes"].append("no /static/ file found: skipped")
        return
    ranges = "bytes=" + ",".join(["0-"] * 2500)
    req = (f"GET {path} HTTP/1.1\r\nHost: x\r\nRange: {ranges}\r\nConnection: close\r\n\r\n").encode()
    stop_at = now() + seconds
    results = collections.Counter()
    volume = [0]

    def one():
        buf = bytearray(1 << 20)
        while now() < stop_at:
            began = now()
            s = socket.socket()
            s.settimeout(1.0)
            linger0(s)
            head = b""
            try:
                s.bind(("127.0.0.1", 0))
                s.connect(("127.0.0.1", camp.port))
                s.sendall(req)
                while now() < stop_at:
                    try:
                        n = s.recv_into(buf)
                    except socket.timeout:
                        continue
                    if n == 0:
                        break
                    if len(head) < 200:
                        head += bytes(buf[:min(n, 200)])
                    volume[0] += n
                st = statuses_of(head[:40])
                m = re.search(rb"Content-Length: (\d+)", head, re.I)
                results[f"{st[0] if st else 'no answer'}" + (f" of {int(m.group(1))} bytes" if m else "")] += 1
            except OSError as e:
                results[type(e).__name__] += 1
            finally:
                s.close()
            # At most 10 a second a client: the ranges are the attack, not the bandwidth.
            time.sleep(max(0.0, 0.1 - (now() - began)))
    threads = [threading.Thread(target=one, daemon=True) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(seconds + 5)
    rec["notes"].append(f"{path} ({size} bytes), 2 500 ranges, 4 clients, each at most 10 a second: "
                        f"answers {dict(results)}; "
                        f"{volume[0] / 1e6:.0f} MB read")


def flood(camp, seconds, rec, n, sources, slow=None, label=""):
    stop = threading.Event()
    f = ConnFlood(camp.port, n, sources, stop, slow_period=slow)
    f.start()
    time.sleep(seconds)
    stop.set()
    f.join(10)
    counts = dict(sorted(f.counts.items()))
    rec["notes"].append(f"{label}: {n} slots from {len(sources)} address(es), held {f.max_open} at most; {counts}")


def item_idle(camp, seconds, rec):
    flood(camp, seconds, rec, 1100, ["127.0.0.1"], label="idle")


def item_slow(camp, seconds, rec):
    flood(camp, max(seconds, 6.0), rec, 1024, ["127.0.0.1"], slow=4.0, label="one byte every 4 s")


def item_spread(camp, seconds, rec):
    flood(camp, seconds, rec, 1100, [f"127.0.0.{i}" for i in range(10, 61)], label="idle, spread")


def item_centroid(camp, seconds, rec):
    body = json.dumps({"kind": "fll", "name": "slow.fll", "text": centroid_fll()})
    stop_at = now() + seconds
    results = collections.Counter()
    lat = []

    def one():
        while now() < stop_at:
            began = now()
            status, _, ms = call(camp.port, "POST", "/api/robots/r3/controller", body, source="127.0.0.1",
                                 timeout=max(0.5, stop_at - now() + 0.5))
            results[status] += 1
            lat.append(ms)
            if not isinstance(status, int):
                break
            time.sleep(max(0.0, 0.1 - (now() - began)))  # at most 10 a second a client
    threads = [threading.Thread(target=one, daemon=True) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(seconds + 5)
    rec["notes"].append(f"{len(centroid_fll())} bytes of FLL, 4 uploads in parallel, repeated: {dict(results)}, "
                        f"longest {max(lat, default=0) / 1000:.1f} s")


def surfaces(camp, seconds, rec):
    """Asks for each robot's controller surface (drawn by a Python process, on the upload's
    worker) again and again: a worker busy for a second or more at a time."""
    stop_at = now() + seconds
    while now() < stop_at:
        for robot in ("r1", "r2", "r3", "r4"):
            status, _, _ = call(camp.port, "GET", f"/api/robots/{robot}/surface.png", None, source="127.0.0.1",
                                timeout=3)
            if not isinstance(status, int):
                time.sleep(0.1)  # the daemon is gone


def quietly(fn, camp, seconds, rec):
    """An attack whose daemon goes away under it (the final SIGTERM): its errors are expected."""
    try:
        fn(camp, seconds, rec)
    except Exception:
        pass


def open_sockets(pid):
    """How many sockets a process holds (its /proc/PID/fd links to socket:[...])."""
    n = 0
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            n += os.readlink(f"/proc/{pid}/fd/{fd}").startswith("socket:")
        except OSError:
            pass
    return n


def d_alive(camp):
    return camp.daemon.poll() is None


def item_gains(camp, seconds, rec):
    run_s = 1.0 if camp.a.short else max(1.0, seconds / 4)
    for label, path, body in [("pid [1e308, 1e308, 1e308]", "controller", {"kind": "pid", "pid": [1e308, 1e308, 1e308]}),
                              ("pid [1e6, 0, 5e-324]", "controller", {"kind": "pid", "pid": [1e6, 0, 5e-324]}),
                              ("pid [-1e308, 0, 0]", "controller", {"kind": "pid", "pid": [-1e308, 0, 0]}),
                              ("fuzzy gains 1e6, 1e6, 1e6", "gains", {"ge": 1e6, "gr": 1e6, "gu": 1e6})]:
        if camp.daemon.poll() is not None:
            break
        if path == "gains":
            call(camp.port, "POST", "/api/robots/r3/controller", json.dumps({"kind": "fuzzy-pd"}), timeout=3)
        s1, _, _ = call(camp.port, "POST", f"/api/robots/r3/{path}", json.dumps(body), source="127.0.0.1", timeout=5)
        s2, _, _ = call(camp.port, "POST", "/api/robots/r3/start", b"", source="127.0.0.1", timeout=5)
        seen = set()
        t0 = now()
        while now() - t0 < run_s and camp.daemon.poll() is None:
            tel = camp.robot("r3").get("telemetry") or {}
            seen.add((tel.get("u"), tel.get("power_a"), tel.get("power_b"), tel.get("state")))
            time.sleep(0.2)
        r = camp.robot("r3")
        s3, d3, _ = call(camp.port, "POST", "/api/robots/r3/stop", b"", timeout=5)
        odd = sorted({f"u={u} a={a} b={b}" for u, a, b, _ in seen
                      if any(isinstance(v, (int, float)) and abs(v) > 100 for v in (a, b)) or u is None and a is not None},
                     key=str)[:3]
        rec["notes"].append(f"{label}: {s1}, start {s2}, state {r.get('state')}, last_error {r.get('last_error')!r}, "
                            f"stop {s3} {d3[:80].decode(errors='replace').strip()}"
                            + (f"; the daemon said {', '.join(odd)}" if odd else ""))
        rec.setdefault("telemetry_odd", []).extend(odd)


def item_probes(camp, seconds, rec):
    port = camp.port
    # a. A NUL in a header name: is the body taken for a second request?
    inner = f"GET /api/robots/r3 HTTP/1.1\r\nHost: x\r\n{AUTH}\r\n".encode()
    req = (f"POST /api/robots/r3/setpoint HTTP/1.1\r\nHost: x\r\n{AUTH}Content-Type: application/json\r\n"
           f"Content-Length\0: {len(inner)}\r\n\r\n").encode() + inner
    got = raw_exchange(port, req, timeout=2)
    st = statuses_of(got)
    smuggled = len(st) >= 2
    rec["probes"] = {"nul_header_smuggled": smuggled}
    rec["notes"].append(f"'Content-Length\\0: N' with a request as the body: answers {st} "
                        f"({'SMUGGLED: the body was read as a second request' if smuggled else 'not smuggled'})")
    # b. /static/ paths that must not serve what they name.
    probes = {}
    for path in ["/static/index.html%00.png", "/static/index.html%00", "/static/../../../../etc/passwd",
                 "/static/..%2f..%2f..%2f..%2fetc%2fpasswd", "/static/%2e%2e/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
                 "/static/..%5c..%5cCMakeCache.txt", "/static/vendor/../../CMakeCache.txt"]:
        got = raw_exchange(port, f"GET {path} HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n".encode(), timeout=2)
        st = statuses_of(got[:40])
        body = got.split(b"\r\n\r\n", 1)[-1][:4096]
        what = ("index.html" if b"<html" in body.lower() or b"<!doctype" in body.lower() else
                "/etc/passwd" if b"root:" in body else "CMakeCache" if b"CMAKE_" in body else "")
        probes[path] = (st[0] if st else None, what)
    served = {p: v for p, v in probes.items() if v[0] == 200 and v[1]}
    rec["probes"]["static_served"] = sorted(served)
    rec["notes"].append("static paths: " + ", ".join(f"{p} {s}{' (' + w + ')' if w else ''}" for p, (s, w) in probes.items()))
    # c. TLS renegotiation, on a daemon of its own with a self-signed certificate.
    rec["probes"]["tls_renegotiation"] = tls_probe(camp, rec)


def tls_probe(camp, rec):
    openssl = shutil.which("openssl")
    if not openssl:
        rec["notes"].append("TLS renegotiation: openssl not installed, skipped")
        return None
    d = os.path.join(camp.tmp, "tls")
    os.makedirs(d, exist_ok=True)
    key, cert = os.path.join(d, "key.pem"), os.path.join(d, "cert.pem")
    subprocess.run([openssl, "req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes",
                    "-days", "2", "-subj", "/CN=localhost", "-addext", "subjectAltName=IP:127.0.0.1",
                    "-keyout", key, "-out", cert], capture_output=True, timeout=20, check=True)
    cfg = os.path.join(d, "tls.toml")
    with open(cfg, "w") as f:
        f.write(f'[server]\nlisten = "127.0.0.1:0"\ntoken = "{TOKEN}"\nlog_dir = "{d}/runs"\n'
                f'tls_cert_file = "{cert}"\ntls_key_file = "{key}"\n'
                '[[robot]]\nname = "t1"\nbrick = "emu"\nexperiment = "idle"\n')
    out, err = os.path.join(d, "nxtloopd.out"), os.path.join(d, "nxtloopd.log")
    p = camp.procs.start([camp.nxtloopd, "--config", cfg, "--log-level", "warn"], out, err)
    try:
        m = wait_for_line(out, r"ready https://\S*:(\d+)/", p, 10)
        if not m:
            rec["notes"].append("TLS renegotiation: the TLS daemon did not start")
            return None
        s = subprocess.Popen([openssl, "s_client", "-tls1_2", "-connect", f"127.0.0.1:{m.group(1)}"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
        try:
            s.stdin.write(b"R\n")
            s.stdin.flush()
            time.sleep(1.0)
            s.stdin.write(f"GET /api/robots HTTP/1.1\r\nHost: x\r\n{AUTH}Connection: close\r\n\r\n".encode())
            s.stdin.flush()
            time.sleep(1.0)
        except OSError:
            pass
        try:
            text = s.communicate(timeout=5)[0].decode(errors="replace")
        except subprocess.TimeoutExpired:
            s.kill()
            text = s.communicate(timeout=5)[0].decode(errors="replace")
        after = text.split("RENEGOTIATING", 1)[1] if "RENEGOTIATING" in text else ""
        refused = "no renegotiation" in text or "alert" in after.lower()
        accepted = bool(after) and not refused and "HTTP/1.1 200" in after
        verdict = "accepted" if accepted else "refused" if refused else "unclear"
        why = re.search(r"error:[^\n]*", after)
        rec["notes"].append(f"TLS 1.2 client-initiated renegotiation (openssl s_client, R): {verdict}"
                            + (f" ({why.group(0)[:100]})" if why else ""))
        return verdict
    finally:
        camp.procs.stop(p)


def item_headers(camp, seconds, rec):
    stop_at = now() + seconds
    results = collections.Counter()
    heads = [("2 000 headers", "".join(f"X-{i}: v\r\n" for i in range(2000))),
             ("one header of 8 KiB", "Cookie: " + "c" * 8192 + "\r\n"),
             ("a head of 64 KiB", "".join(f"X-Pad-{i}: {'p' * 60}\r\n" for i in range(1000))),
             ("2 000 Authorization headers", "Authorization: Bearer wrong\r\n" * 2000)]

    def one(k):
        while now() < stop_at:
            time.sleep(0.01)  # at most 100 a second a client
            label, h = heads[k % len(heads)]
            k += 1
            got = raw_exchange(camp.port, f"GET /api/robots HTTP/1.1\r\nHost: x\r\n{h}\r\n".encode(), timeout=2,
                               read_limit=4096)
            st = statuses_of(got[:40])
            results[(label, st[0] if st else "none")] += 1
    threads = [threading.Thread(target=one, args=(k,), daemon=True) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(seconds + 5)
    rec["notes"].append("; ".join(f"{label}: {st} x{n}" for (label, st), n in sorted(results.items(), key=str)))


def item_pipelined(camp, seconds, rec):
    path = "/static/vendor/uPlot.iife.min.js"
    status, data, _ = call(camp.port, "GET", path, token=None)
    if status != 200:
        path, size = static_file(camp)
    else:
        size = len(data)
    reqs = f"GET {path} HTTP/1.1\r\nHost: x\r\n\r\n".encode() * 400
    socks = []
    for _ in range(4):
        s = socket.socket()
        s.settimeout(2)
        linger0(s)
        try:
            s.bind(("127.0.0.1", 0))
            s.connect(("127.0.0.1", camp.port))
            s.sendall(reqs)
            socks.append(s)
        except OSError as e:
            rec["notes"].append(f"pipelining: {type(e).__name__}")
            s.close()
    time.sleep(seconds / 2)  # read nothing meanwhile: what does the daemon hold?
    got = [0] * len(socks)
    sel = selectors.DefaultSelector()
    for i, s in enumerate(socks):
        s.setblocking(False)
        sel.register(s, selectors.EVENT_READ, i)
    t_end = now() + seconds / 2
    while now() < t_end and sel.get_map():
        for key, _ in sel.select(0.1):
            try:
                d = key.fileobj.recv(1 << 20)
            except BlockingIOError:
                continue
            except OSError:
                d = b""
            if not d:
                sel.unregister(key.fileobj)
                continue
            got[key.data] += d.count(b"HTTP/1.1 ")
    sel.close()
    for s in socks:
        s.close()
    rec["notes"].append(f"4 connections x 400 pipelined GET {path} ({size} bytes each), read after {seconds / 2:.1f} s: "
                        f"answers read {got}")


def item_streams(camp, seconds, rec):
    socks, statuses = [], collections.Counter()
    for i in range(300):
        s = socket.socket()
        s.settimeout(2)
        try:
            s.bind(("127.0.0.1", 0))
            s.connect(("127.0.0.1", camp.port))
            s.sendall(f"GET /api/robots/r{1 + i % 4}/telemetry HTTP/1.1\r\nHost: x\r\n{AUTH}\r\n".encode())
            socks.append(s)
        except OSError as e:
            statuses[type(e).__name__] += 1
            s.close()
    for s in socks:
        try:
            d = s.recv(200)
            st = statuses_of(d[:40])
            statuses[st[0] if st else "none"] += 1
        except OSError as e:
            statuses[type(e).__name__] += 1
    time.sleep(seconds)  # held, never read again
    for s in socks:
        s.close()
    rec["notes"].append(f"300 streams opened and never read: {dict(statuses)}")


def item_json(camp, seconds, rec):
    port = camp.port
    out = []
    for label, path, body in [
            ("target_deg nested 8 000 deep", "/api/robots/r3/setpoint", '{"target_deg": ' + nested(8000) + '}'),
            ("a body of 16 KiB nested 8 190 deep", "/api/robots/r3/setpoint", nested(8190)),
            ("2 000 waypoints", "/api/robots/r3/setpoint",
             json.dumps({"waypoints": [[1, 1]] * 2000}, separators=(",", ":"))),
            ("10 000 waypoints", "/api/robots/r3/setpoint",
             json.dumps({"waypoints": [[1, 1]] * 10000}, separators=(",", ":"))),
            ("gains as strings", "/api/robots/r3/gains", '{"ge": "1e308", "gr": [], "gu": {}}'),
            ("duplicate keys", "/api/robots/r3/setpoint", '{"target_deg": 10, "target_deg": 1e400}')]:
        status, data, ms = call(port, "POST", path, body, source="127.0.0.1", timeout=5)
        out.append(f"{label}: {status} ({ms:.0f} ms)")
    for label, raw in [
            ("Content-Length 2^64", b"POST /api/robots/r3/setpoint HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() +
             b"Content-Length: 18446744073709551617\r\n\r\n{}"),
            ("Content-Length -1", b"POST /api/robots/r3/setpoint HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() +
             b"Content-Length: -1\r\n\r\n{}"),
            ("two Content-Lengths", b"POST /api/robots/r3/setpoint HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() +
             b"Content-Length: 2\r\nContent-Length: 40\r\n\r\n{}"),
            ("chunk of 2^60 bytes", b"POST /api/robots/r3/setpoint HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() +
             b"Transfer-Encoding: chunked\r\n\r\nfffffffffffffff\r\n{}"),
            ("robot named with an emoji", b"POST /api/robots/%F0%9F%A4%96/stop HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() +
             b"Content-Length: 0\r\n\r\n"),
            ("robot named with invalid UTF-8", b"GET /api/robots/%FF%FE%00 HTTP/1.1\r\nHost: x\r\n" + AUTH.encode() + b"\r\n"),
            ("robot name of 6 KiB", b"GET /api/robots/" + b"%C3%A9" * 1000 + b" HTTP/1.1\r\nHost: x\r\n" +
             AUTH.encode() + b"\r\n"),
            ("raw UTF-8 and a NUL in the path", "GET /api/robots/r\u00e9\0x/telemetry HTTP/1.1\r\nHost: x\r\n".encode()
             + AUTH.encode() + b"\r\n")]:
        got = raw_exchange(port, raw, timeout=1.5, read_limit=4096)
        st = statuses_of(got[:40])
        out.append(f"{label}: {st[0] if st else 'no answer'}")
        if camp.daemon.poll() is not None:
            out.append("nxtloopd died")
            break
    rec["notes"].append("; ".join(out))


ITEMS = [
    ("0", "0", "baseline", "no attack", item_baseline),
    ("1h", "1", "auth", "deep FLL (1 500-term Function) on r3, then start, HTTP", item_deep_http),
    ("1m", "1", "auth", "deep FLL on r3, then start, MQTT", item_deep_mqtt),
    ("2", "2", "auth", "MQTT setpoint with an id nested 200 000 deep", item_deep_id),
    ("2b", "2", "auth", "MQTT: id of 1 MB, 10 000 waypoints, 4 MB payload", item_big_mqtt),
    ("3", "3", "no-token", "4 clients GET a /static/ file, 2 500 ranges, 10 a second each", item_ranges),
    ("4", "4", "no-token", "1 100 idle connections, reopened", item_idle),
    ("4s", "4", "no-token", "1 024 connections, a byte every 4 s each", item_slow),
    ("4g", "4", "no-token", "1 100 idle connections over 127.0.0.10-60", item_spread),
    ("5", "5", "auth", "4 clients upload an FLL with Centroid 100000000, 10 a second each", item_centroid),
    ("6", "6", "auth", "PID gains 1e308 / 1e6,0,5e-324 / -1e308, fuzzy gains 1e6, run", item_gains),
    ("7", "7", "probe", "NUL in a header name, %00 and traversal in /static/, TLS renegotiation", item_probes),
    ("8h", "8", "new", "2 000 headers, an 8 KiB header, a 64 KiB head (no token)", item_headers),
    ("8p", "8", "new", "400 pipelined static GETs on each of 4 connections, read late", item_pipelined),
    ("8s", "8", "new", "300 telemetry streams, never read", item_streams),
    ("8j", "8", "new", "deep JSON bodies, many waypoints, odd lengths, unicode names", item_json),
]
MQTT_ITEMS = {"1m", "2", "2b"}


# ---------------------------------------------------------------- the bricks' logs

LOG_LINE = re.compile(r"^(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d+) \S+ \[[^\]]*\] \S+ < ([0-9a-f ]+)$")


def motor_commands(log):
    """Every SETOUTPUTSTATE the brick received: (wall time, port, power as a signed byte)."""
    out = []
    with open(log, errors="replace") as f:
        for line in f:
            if " < " not in line:
                continue
            m = LOG_LINE.match(line.rstrip("\n"))
            if not m:
                continue
            b = m.group(2).split()
            if len(b) < 4 or int(b[1], 16) != 0x04:
                continue
            p = int(b[3], 16)
            t = datetime.datetime.strptime(m.group(1), "%Y-%m-%dT%H:%M:%S.%f").timestamp()
            out.append((t, int(b[2], 16), p - 256 if p > 127 else p))
    return out


def last_powers(cmds, before=None):
    last = {}
    for t, port, power in cmds:
        if before is not None and t > before:
            break
        for p in ((0, 1, 2) if port == 0xFF else (port,)):
            last[p] = power
    return last


# ---------------------------------------------------------------- the report

def stop_stats(samples, t0, t1, verb="stop"):
    s = [x for x in samples if t0 <= x[0] < t1 and x[1] == verb]
    ms = [x[3] for x in s]
    bad = collections.Counter(str(x[2]) for x in s if x[2] != 200)
    return {"n": len(s), "non_200": sum(bad.values()), "non_200_by_status": dict(bad),
            "motors_not_confirmed": sum(1 for x in s if x[2] == 200 and x[4] is False),
            "p50_ms": pct(ms, 50), "p99_ms": pct(ms, 99), "max_ms": max(ms) if ms else float("nan")}


def no_nan(v):
    """The figures as strict JSON: NaN (no sample) as null."""
    if isinstance(v, float) and v != v:
        return None
    if isinstance(v, dict):
        return {str(k): no_nan(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [no_nan(x) for x in v]
    return v


def fmt_ms(v):
    return "-" if v != v else (f"{v:.0f}" if v >= 100 else f"{v:.1f}")


def git_head(repo, binary):
    """The worktree's HEAD, and whether the binary is older than it (then it is not HEAD's)."""
    try:
        out = subprocess.run(["git", "-C", repo, "log", "-1", "--format=%h %ct %s"], capture_output=True, text=True,
                             timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", repo, "status", "--porcelain", "-uno"], capture_output=True, text=True,
                               timeout=5).stdout.strip()
        commit, when, subject = out.split(" ", 2)
        older = os.path.getmtime(binary) < int(when)
        return (f"the worktree's HEAD {commit} {time.strftime('%Y-%m-%d %H:%M', time.localtime(int(when)))} "
                f"\"{subject[:60]}{'...' if len(subject) > 60 else ''}\""
                + (f", {len(dirty.splitlines())} files changed" if dirty else "")
                + ("; the binary is OLDER than HEAD" if older else ""))
    except (OSError, subprocess.SubprocessError, ValueError):
        return "the worktree's HEAD: ?"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("build")
    ap.add_argument("--seconds", type=float, default=20, help="each item's attack, seconds (default 20)")
    ap.add_argument("--short", action="store_true", help="about 3 s an item, under 90 s in all")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--liveness", action="store_true",
                    help="with --check, judge no wall-clock limit (the test suite's form: a stop must be answered "
                         "200 within the client's 5 s, SIGTERM end the daemon within 30 s; the p99, the 1 s "
                         "and the 5 s limits are printed, not judged)")
    ap.add_argument("--items", default="", help="ids or numbers, comma-separated (default: all)")
    ap.add_argument("--json", default="")
    ap.add_argument("--rss-cap-mb", type=float, default=2048)
    ap.add_argument("--keep", action="store_true", help="keep the temporary folder (logs, configuration)")
    a = ap.parse_args()
    a.build = os.path.abspath(a.build)
    a.item_seconds = 3.0 if a.short else a.seconds
    wanted = [w.strip() for w in a.items.split(",") if w.strip()]
    items = [it for it in ITEMS if not wanted or it[0] in wanted or it[1] in wanted]
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft < 4096:
        resource.setrlimit(resource.RLIMIT_NOFILE, (min(hard, 8192) if hard != resource.RLIM_INFINITY else 8192, hard))
    if resource.getrlimit(resource.RLIMIT_NOFILE)[0] < 2400:
        raise SystemExit(f"RLIMIT_NOFILE {resource.getrlimit(resource.RLIMIT_NOFILE)}: needs 2 400 descriptors")

    # SIGTERM (ctest's timeout) and SIGINT end the run through the finally below.
    def on_signal(sig, _):
        raise KeyboardInterrupt(f"signal {sig}")
    signal.signal(signal.SIGTERM, on_signal)

    camp = Campaign(a)
    camp.rss_limit = 200 * camp.scale
    failures, skipped = [], []
    started = now()
    teachers = []
    ok_exit = False
    try:
        for f in (camp.nxtemu, camp.nxtloopd):
            if not os.access(f, os.X_OK):
                raise SystemExit(f"{f} is not built")
        camp.start_emulators()
        why = camp.start_broker()
        if why:
            skipped.append(f"MQTT items ({', '.join(sorted(MQTT_ITEMS))}) skipped: {why}")
            items = [it for it in items if it[0] not in MQTT_ITEMS]
        camp.write_config()
        camp.start_daemon()
        r3 = camp.robot("r3")
        camp.r3_gains = r3.get("gains")
        camp.sampler = RssSampler(camp)
        camp.sampler.start()
        teachers = [Teacher(camp, "r1"), Teacher(camp, "r2")]
        for t in teachers:
            t.start()
        time.sleep(0.5)
        for it in items:
            camp.run_item(it)

        # SIGTERM during the attacks (issue 24: "SIGTERM during the campaign"): a connection
        # flood over 51 addresses, Range requests, uploads, and surfaces drawn (a Python
        # process each, on the upload's worker) are under way when it comes.
        camp.paused.set()
        storm, storm_notes = [], []
        if d_alive(camp):
            for fn in (item_spread, item_ranges, item_centroid, surfaces):
                r = {"notes": storm_notes}
                th = threading.Thread(target=quietly, args=(fn, camp, 6.0, r), daemon=True)
                th.start()
                storm.append(th)
            time.sleep(1.5)
        storm_open = camp.daemon_connections() if d_alive(camp) else None
        # SIGTERM: how long, and were the motors stopped?
        time.sleep(0.3)
        d = camp.daemon
        final_rss = rss_mb(d.pid) if d.poll() is None else float("nan")
        t = now()
        w_term = time.time()
        d.terminate()
        try:
            code = d.wait(30)
            term_s = now() - t
        except subprocess.TimeoutExpired:
            d.kill()
            code = d.wait(10)
            term_s = None
        camp.done.set()
        for th in storm:
            th.join(12)
        time.sleep(0.3)  # the bricks' last telegrams logged
        for _, p, _, _ in camp.emus:
            Procs.stop(p)
        ok_exit = True
    finally:
        camp.done.set()
        camp.paused.set()
        for t in teachers:
            t.join(TEACHER_TIMEOUT + 2)
        camp.procs.stop_all()
        if not ok_exit:
            print(f"campaign aborted; logs in {camp.tmp}", file=sys.stderr)

    # ---- the bricks' logs
    bricks = {}
    powers = collections.Counter()
    out_of_range = []
    for name, _, _, log in camp.emus:
        cmds = motor_commands(log)
        bricks[name] = cmds
        for w, port, p in cmds:
            powers[p] += 1
            if not -100 <= p <= 100:
                out_of_range.append((w, name, port, p))
    for rec in camp.items:
        rec["power_out_of_range"] = [(n, port, p) for w, n, port, p in out_of_range if rec["w0"] <= w <= rec["w1"] + 1.0]
    crash_motors = []
    for w, what in camp.events:
        if what.startswith(("crash", "killed", "wedged")):
            running = {n: {"ABC"[k]: v for k, v in last_powers(c, w).items() if v != 0 and k < 3} for n, c in bricks.items()}
            running = {n: v for n, v in running.items() if v}
            crash_motors.append((what, running))
    end_motors = {n: {"ABC"[k]: v for k, v in last_powers(c).items() if k < 3} for n, c in bricks.items()}
    not_stopped = {n: {k: v for k, v in m.items() if v != 0} for n, m in end_motors.items()}
    not_stopped = {n: v for n, v in not_stopped.items() if v}

    # ---- per item
    r1, r2 = teachers[0].samples, teachers[1].samples
    rows = []
    for rec in camp.items:
        for who, samples in (("r1", r1), ("r2", r2)):
            slow = sorted((x for x in samples if rec["t0"] <= x[0] < rec["t1"] and x[1] == "stop"), key=lambda x: -x[3])
            rec[f"slowest_stops_{who}"] = [(round(x[0] - rec["t0"], 2), x[2], round(x[3], 1)) for x in slow[:3]]
        rec["stop_r1"] = stop_stats(r1, rec["t0"], rec["t1"])
        rec["stop_r2"] = stop_stats(r2, rec["t0"], rec["t1"])
        rec["start_r1"] = stop_stats(r1, rec["t0"], rec["t1"], "start")
        rows.append(rec)
    all_rss = [mb for _, mb in camp.sampler.samples] + [r["rss_max_mb"] for r in rows if r["rss_max_mb"] == r["rss_max_mb"]]
    lim_p99, lim_max = 100 * camp.scale, 1000 * camp.scale

    # ---- checks (issue 24's "done when"): the legitimate stops of r1 and r2 (r3 is the
    # attacker's) during all the no-token items, and during all the authenticated ones,
    # pooled (a p99 of one short item's 8 stops is its maximum: one stall of the shared
    # machine would fail it); a stop not answered 200 fails its item.
    # A latency over a limit is excused when it was an answer 200, slow, in an item during
    # which other processes took more than OTHER_LOAD_LIMIT cores (on this shared machine a
    # build elsewhere, or the host's steal, makes every thread wait for a core, the
    # daemon's too). The daemon's own CPU is not "other": a daemon that spins is judged. A
    # stop refused or timed out is never excused.
    pooled, excused = {}, []
    for cat in ("no-token", "auth"):
        recs = [rec for rec in rows if rec["category"] == cat]
        if not recs:
            continue
        samples = [(x, rec) for rec in recs for robot in (r1, r2) for x in robot
                   if rec["t0"] <= x[0] < rec["t1"] and x[1] == "stop"]
        pooled[cat] = stop_stats([x for x, _ in samples], 0, float("inf"))
        if pooled[cat]["p99_ms"] > lim_p99 and not a.liveness:
            slow = [(x, rec) for x, rec in samples if x[3] > lim_p99]
            if all(x[2] == 200 and rec["loaded"] for x, rec in slow):
                excused.append(f"the {cat} items' stops p99 {fmt_ms(pooled[cat]['p99_ms'])} ms: its {len(slow)} stops "
                               f"over {lim_p99} ms were answered 200 in items "
                               f"{', '.join(sorted({rec['id'] for _, rec in slow}))}, on a loaded machine")
            else:
                failures.append(f"the {cat} items: stops of r1 and r2 p99 {fmt_ms(pooled[cat]['p99_ms'])} ms "
                                f"(limit {lim_p99} ms)")
    for rec in rows:
        if rec["category"] in ("no-token", "auth"):
            for who in ("r1", "r2"):
                st = rec[f"stop_{who}"]
                if st["n"] == 0:
                    failures.append(f"item {rec['id']}: no stop of {who} was sent")
                if st["non_200"]:
                    failures.append(f"item {rec['id']}: {st['non_200']} of {st['n']} stops of {who} not 200 "
                                    f"{st['non_200_by_status']}")
        if rec["category"] == "no-token":
            worst = max(rec["stop_r1"]["max_ms"], rec["stop_r2"]["max_ms"])
            if worst > lim_max and rec["loaded"] and not (rec["stop_r1"]["non_200"] or rec["stop_r2"]["non_200"]):
                excused.append(f"item {rec['id']}: a stop took {fmt_ms(worst)} ms, on a loaded machine")
            elif worst > lim_max and not a.liveness:
                failures.append(f"item {rec['id']}: a stop took {fmt_ms(worst)} ms (limit {lim_max} ms)")
        if rec["category"] == "auth" and rec["power_out_of_range"]:
            failures.append(f"item {rec['id']}: powers outside [-100, 100] at a brick: {rec['power_out_of_range'][:5]}")
        if rec["crashed"]:
            failures.append(f"item {rec['id']}: nxtloopd crashed")
        if rec["wedged"]:
            failures.append(f"item {rec['id']}: nxtloopd stopped answering")
        if rec["rss_killed"]:
            failures.append(f"item {rec['id']}: RSS past the campaign's cap ({a.rss_cap_mb:.0f} MB)")
    if all_rss and max(all_rss) >= camp.rss_limit:
        failures.append(f"RSS reached {max(all_rss):.0f} MB (limit {camp.rss_limit} MB)")
    if out_of_range:
        failures.append(f"{len(out_of_range)} SETOUTPUTSTATE powers outside [-100, 100]: "
                        f"{sorted(collections.Counter(p for *_, p in out_of_range).items())}")
    if term_s is None or (term_s > 5 and not a.liveness):
        failures.append("SIGTERM: " + (f"exited after {term_s:.1f} s" if term_s is not None else "not exited within 30 s (SIGKILL)"))
    if code != 0:
        failures.append(f"SIGTERM: exit status {code}")
    if not_stopped:
        failures.append(f"motors still running at the end: {not_stopped}")

    # ---- printing
    elapsed = now() - started
    print(f"hostile-client campaign, {time.strftime('%Y-%m-%d %H:%M')}: {camp.nxtloopd} (built "
          f"{time.strftime('%Y-%m-%d %H:%M', time.localtime(os.path.getmtime(camp.nxtloopd)))}; "
          f"{git_head(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), camp.nxtloopd)}), "
          f"4 robots at 20 Hz on 4 nxtemu, {'mosquitto' if camp.mqtt_port else 'no broker'}, {elapsed:.0f} s")
    print(f"  command: bench/hostile_campaign.py BUILD{' --short' if a.short else f' --seconds {a.seconds:g}'}"
          f"{' --items ' + a.items if a.items else ''}{' --check' if a.check else ''}"
          f"{'  (sanitizer build: limits x3)' if camp.sanitized else ''}")
    for s in skipped:
        print(f"  {s}")
    print("  teacher: POST start and stop alternately, 5 requests a second on each of r1 and r2 (a stop every 0.4 s), "
          "from 127.0.0.2, a new connection each; stop latencies in ms")
    print("  | item | attack | r1 stops | r1 non-200 | r1 p50 | p99 | max | r2 stops | r2 non-200 | r2 p99 | max | RSS max MB "
          "| crash | other |")
    print("  |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|")
    for rec in rows:
        s1, s2 = rec["stop_r1"], rec["stop_r2"]
        crash = "yes" if rec["crashed"] else "hung" if rec["wedged"] else "killed (RSS)" if rec["rss_killed"] else "no"
        print(f"  | {rec['id']} | {rec['title']} | {s1['n']} | {s1['non_200']} | {fmt_ms(s1['p50_ms'])} | "
              f"{fmt_ms(s1['p99_ms'])} | {fmt_ms(s1['max_ms'])} | {s2['n']} | {s2['non_200']} | {fmt_ms(s2['p99_ms'])} | "
              f"{fmt_ms(s2['max_ms'])} | {fmt_ms(rec['rss_max_mb'])} | {crash} | {max(0.0, rec['other_cores']):.2f} "
              f"({rec['steal_cores']:.2f}){' loaded' if rec['loaded'] else ''} |")
    for rec in rows:
        for n in rec["notes"]:
            print(f"  {rec['id']}: {n}")
        if rec["stop_r1"]["non_200_by_status"] or rec["stop_r2"]["non_200_by_status"]:
            print(f"  {rec['id']}: non-200 stops: r1 {rec['stop_r1']['non_200_by_status']}, "
                  f"r2 {rec['stop_r2']['non_200_by_status']}")
    tot1 = stop_stats(r1, 0, float("inf"))
    tot2 = stop_stats(r2, 0, float("inf"))
    print(f"  totals: r1 stops {tot1['n']} ({tot1['non_200']} not 200), p50 {fmt_ms(tot1['p50_ms'])}, "
          f"p99 {fmt_ms(tot1['p99_ms'])}, max {fmt_ms(tot1['max_ms'])} ms; r2 stops {tot2['n']} ({tot2['non_200']} not 200), "
          f"p99 {fmt_ms(tot2['p99_ms'])}, max {fmt_ms(tot2['max_ms'])} ms")
    print("  other: other processes' CPU during the item, in cores (in brackets the host's steal, part of it; "
          "past %.1f: 'loaded', latencies over a limit are excused)" % OTHER_LOAD_LIMIT)
    for cat, st in pooled.items():
        print(f"  the {cat} items, stops of r1 and r2 together: {st['n']} ({st['non_200']} not 200), "
              f"p50 {fmt_ms(st['p50_ms'])}, p99 {fmt_ms(st['p99_ms'])}, max {fmt_ms(st['max_ms'])} ms")
    print(f"  RSS max {max(all_rss, default=float('nan')):.0f} MB; daemon started {camp.starts} time(s); "
          + "; ".join(w for _, w in camp.events if w.startswith("restarted")))
    for what, running in crash_motors:
        print(f"  motors left running when {what}: {running or 'none'}")
    print(f"  SIGTERM sent 1.5 s into a storm of {len(storm)} attacks, the daemon holding {storm_open} connections; "
          f"the attacks said: {'; '.join(storm_notes) or 'nothing'}")
    print(f"  SIGTERM: {'exited in %.2f s' % term_s if term_s is not None else 'not within 30 s: SIGKILL'}, status {code}, "
          f"RSS before {final_rss:.0f} MB; each brick's last motor command: {end_motors}")
    total = sum(powers.values())
    bands = collections.Counter()
    for p, n in powers.items():
        bands["0" if p == 0 else "outside" if abs(p) > 100 else f"{'-' if p < 0 else '+'}{(abs(p) - 1) // 25 * 25 + 1}..{(abs(p) - 1) // 25 * 25 + 25}"] += n
    print(f"  SETOUTPUTSTATE powers seen: {total}; " + ", ".join(f"{k}: {v}" for k, v in sorted(bands.items()))
          + (f"; OUTSIDE [-100, 100]: {sorted(collections.Counter(p for *_, p in out_of_range).items())}" if out_of_range else ""))
    for e in excused:
        print(f"EXCUSED (other processes' load): {e}")
    for f in failures:
        print(f"FAIL: {f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(no_nan({"date": time.strftime("%Y-%m-%d %H:%M"), "nxtloopd": camp.nxtloopd, "short": a.short,
                       "seconds": a.item_seconds, "elapsed_s": elapsed, "sanitized": camp.sanitized,
                       "items": [{k: v for k, v in r.items() if k not in ("t0", "t1")} for r in rows],
                       "totals": {"stop_r1": tot1, "stop_r2": tot2, "pooled_stops": pooled, "excused": excused, "rss_max_mb": max(all_rss, default=None),
                                  "daemon_starts": camp.starts, "sigterm_s": term_s, "sigterm_status": code,
                                  "last_motor_commands": end_motors, "powers": dict(powers),
                                  "out_of_range": out_of_range, "events": camp.events},
                       "skipped": skipped, "failures": failures}), f, indent=1, default=str)
    if a.keep or failures:
        print(f"  logs: {camp.tmp}")
    else:
        shutil.rmtree(camp.tmp, ignore_errors=True)
    if a.check and failures:
        sys.exit(1)


if __name__ == "__main__":
    main()
