#!/usr/bin/env python3
"""Load on a running session's control API (issue 20), as a report, not a test:

    posesynth run EXP --headless --realtime --control-port 7300 --control-token tok.txt --seconds 120 &
    python3 tests/bench/control_load.py --port 7300 --token-file tok.txt

prints: a second connection's session.info latency beside a batch of 300 session.info on
another; 1,000 sequential connects (each connect, auth, close); 2,000 wrong tokens (time, and how
many were checked rather than refused unseen); with --connections N, N connections held open at
once and what a new one gets then (with --pid, the session's CPU use before and meanwhile). For
the descriptor limit start the session under `ulimit -n 1024` and pass --connections 1030."""
import argparse
import json
import os
import socket
import threading
import time


def connect(port, timeout=30.0):
    s = socket.create_connection(("127.0.0.1", port), timeout=timeout)
    s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return s, s.makefile("rwb")


def call(f, method, rid=1, **params):
    f.write((json.dumps({"jsonrpc": "2.0", "id": rid, "method": method, "params": params}) + "\n").encode())
    f.flush()
    line = f.readline()
    return json.loads(line) if line else None


def beside_a_batch(port, token):
    a, fa = connect(port)
    b, fb = connect(port)
    call(fa, "auth", token=token)
    call(fb, "auth", token=token)
    batch = [{"jsonrpc": "2.0", "id": i, "method": "session.info"} for i in range(300)]
    done = {}

    def run_batch():
        t0 = time.monotonic()
        fa.write((json.dumps(batch) + "\n").encode())
        fa.flush()
        fa.readline()
        done["batch"] = time.monotonic() - t0

    t = threading.Thread(target=run_batch)
    t.start()
    time.sleep(0.1)
    t0 = time.monotonic()
    call(fb, "session.info")
    single = time.monotonic() - t0
    t.join()
    print(f"session.info beside a batch of 300: {single * 1000:.1f} ms; the batch: {done['batch']:.2f} s")
    a.close()
    b.close()


def sequential_connects(port, token, n=1000):
    t0 = time.monotonic()
    for _ in range(n):
        s, f = connect(port)
        call(f, "auth", token=token)
        s.close()
    print(f"{n} sequential connects (connect, auth, close): {time.monotonic() - t0:.2f} s")


def wrong_tokens(port, n=2000):
    s, f = connect(port)
    t0 = time.monotonic()
    checked = 0
    for i in range(n):
        r = call(f, "auth", rid=i, token=f"guess{i}")
        checked += r is not None and r.get("error", {}).get("code") == -32001
    print(f"{n} wrong tokens: {time.monotonic() - t0:.2f} s, {checked} checked, {n - checked} refused unchecked")
    s.close()


def cpu_seconds(pid):
    fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def cpu_share(pid, seconds=5.0):
    if not pid:
        return "-"
    c0 = cpu_seconds(pid)
    time.sleep(seconds)
    return f"{(cpu_seconds(pid) - c0) / seconds * 100:.0f}% of a core"


def many_connections(port, n, pid):
    before = cpu_share(pid)
    held = []
    failed = 0
    for _ in range(n):
        try:
            held.append(connect(port, timeout=1.0))
        except OSError:
            failed += 1
    time.sleep(1.0)
    during = cpu_share(pid)
    t0 = time.monotonic()
    try:
        s, f = connect(port, timeout=5.0)
        line = f.readline()
        answer = line.decode().strip() or "(closed without a line)"
        s.close()
    except OSError as e:
        answer = f"({e})"
    print(f"{len(held)} connections held ({failed} connects failed within 1 s); a new one got in "
          f"{time.monotonic() - t0:.2f} s: {answer}")
    print(f"session CPU (whole process) before: {before}, while held: {during}")
    for s, _ in held:
        s.close()


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--token-file", required=True)
    p.add_argument("--connections", type=int, default=0)
    p.add_argument("--pid", type=int, default=0, help="the session's process, for its CPU use")
    a = p.parse_args()
    token = open(a.token_file, encoding="utf-8").readline().strip()
    beside_a_batch(a.port, token)
    sequential_connects(a.port, token)
    if a.connections:
        many_connections(a.port, a.connections, a.pid)
    wrong_tokens(a.port)


if __name__ == "__main__":
    main()
