#!/usr/bin/env python3
"""What hostile requests cost an idmatd: time, the daemon's memory (VmHWM, VmRSS), the bytes it
took in, and whether others are still served. Prints a table; asserts nothing.

    python3 bench/hostile_bench.py --idmatd build/server/idmatd [--only CASE ...]

Starts its own idmatd on a temporary data directory (port 0) for every case, so the cases do
not disturb each other, and stops it afterwards. Only the standard library; loopback only.
"""
import argparse
import os
import struct
import zlib
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time


def kb(pid, field):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return -1


class Server:
    def __init__(self, binary, extra):
        self.dir = tempfile.mkdtemp(prefix="idmat-hostile-")
        port_file = os.path.join(self.dir, "port")
        self.log = open(os.path.join(self.dir, "log"), "w")
        self.proc = subprocess.Popen(
            [binary, "serve", "--port", "0", "--port-file", port_file, "--data-dir", self.dir,
             "--shutdown-timeout", "10"] + extra, stdout=self.log, stderr=self.log)
        for _ in range(500):
            if os.path.exists(port_file) and open(port_file).read().strip():
                break
            time.sleep(0.01)
        self.port = int(open(port_file).read())
        self.token = open(os.path.join(self.dir, "admin.token")).read().strip()

    def request(self, raw, timeout=2.0, source=None):
        """Sends raw bytes, returns (status line or None, seconds)."""
        t0 = time.monotonic()
        s = socket.socket()
        if source:
            s.bind((source, 0))
        s.settimeout(timeout)
        try:
            s.connect(("127.0.0.1", self.port))
            s.sendall(raw)
            data = s.recv(4096)
            line = data.split(b"\r\n", 1)[0].decode() if data else None
        except OSError:
            line = None
        s.close()
        return line, time.monotonic() - t0

    def healthz(self, timeout=5.0):
        line, _ = self.request(b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\n", timeout)
        return line is not None and " 200 " in line

    def json(self, method, path, body):
        raw = (f"{method} {path} HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer {self.token}\r\n"
               f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n"
               f"Connection: close\r\n\r\n{body}").encode()
        return self.request(raw)[0]

    def stop(self):
        t0 = time.monotonic()
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        took = time.monotonic() - t0
        self.log.close()
        shutil.rmtree(self.dir, ignore_errors=True)
        return took


def send_body(srv, head, total, chunked, chunk=65536):
    """Sends head, then up to total body bytes; returns (status line, bytes sent, seconds)."""
    t0 = time.monotonic()
    s = socket.create_connection(("127.0.0.1", srv.port))
    s.settimeout(10)
    sent = 0
    block = b" " * chunk
    try:
        s.sendall(head)
        while sent < total:
            n = min(chunk, total - sent)
            if chunked:
                s.sendall(b"%x\r\n" % n + block[:n] + b"\r\n")
            else:
                s.sendall(block[:n])
            sent += n
        if chunked:
            s.sendall(b"0\r\n\r\n")
    except OSError:
        pass
    try:
        data = s.recv(4096)
        line = data.split(b"\r\n", 1)[0].decode() if data else None
    except OSError:
        line = None
    s.close()
    return line, sent, time.monotonic() - t0


def case_query_flood(binary, count):
    srv = Server(binary, [])
    q = "&".join(["a=b"] * 4500)
    raw = f"GET /v1?{q} HTTP/1.1\r\nHost: x\r\n\r\n".encode()
    rss0 = kb(srv.proc.pid, "VmRSS")
    t0 = time.monotonic()
    answers = [srv.request(raw, timeout=0.5)[0] for _ in range(count)]
    took = time.monotonic() - t0
    rss1 = kb(srv.proc.pid, "VmRSS")
    ok = srv.healthz()
    stop = srv.stop()
    answered = sum(1 for a in answers if a)
    return (f"{count} GETs with 4500 query args: {answered} answered ({answers[0]}), "
            f"{took:.2f} s, VmRSS +{rss1 - rss0} kB, /healthz {'ok' if ok else 'FAILED'}, "
            f"SIGTERM took {stop:.2f} s")


def case_refused_upload(binary, size):
    srv = Server(binary, [])
    head = (f"PUT /v1/projects/bad.name/textures/T/images/diffuse_std.jpg HTTP/1.1\r\nHost: x\r\n"
            f"Content-Type: image/jpeg\r\nContent-Length: {size}\r\n\r\n").encode()
    hwm0 = kb(srv.proc.pid, "VmHWM")
    line, sent, took = send_body(srv, head, size, False)
    hwm1 = kb(srv.proc.pid, "VmHWM")
    ok = srv.healthz()
    srv.stop()
    return (f"anonymous {size >> 20} MB PUT to bad.name: {line}, {sent >> 20} MB sent before "
            f"the answer, {took:.2f} s, VmHWM +{hwm1 - hwm0} kB, /healthz "
            f"{'ok' if ok else 'FAILED'}")


def case_chunked_over_limit(binary, size):
    srv = Server(binary, [])
    srv.json("POST", "/v1/projects", '{"Name":"Chunk"}')
    head = (f"PUT /v1/projects/Chunk/materials/M HTTP/1.1\r\nHost: x\r\n"
            f"Authorization: Bearer {srv.token}\r\nContent-Type: application/json\r\n"
            f"Transfer-Encoding: chunked\r\n\r\n").encode()
    hwm0 = kb(srv.proc.pid, "VmHWM")
    line, sent, took = send_body(srv, head, size, True)
    hwm1 = kb(srv.proc.pid, "VmHWM")
    ok = srv.healthz()
    srv.stop()
    return (f"chunked {size >> 20} MB JSON body (limit 32 MB): {line}, {sent >> 20} MB sent "
            f"before the answer, {took:.2f} s, VmHWM +{hwm1 - hwm0} kB, /healthz "
            f"{'ok' if ok else 'FAILED'}")


def case_slowloris(binary, addrs, per):
    srv = Server(binary, ["--max-connections", str(addrs * per),
                          "--max-connections-per-ip", str(per)])
    socks = []
    for a in range(addrs):
        for _ in range(per):
            s = socket.socket()
            s.bind((f"127.0.0.{a + 2}", 0))
            try:
                s.connect(("127.0.0.1", srv.port))
                s.send(b"G")
                socks.append(s)
            except OSError:
                s.close()
    time.sleep(0.5)
    for s in socks:
        try:
            s.send(b"E")
        except OSError:
            pass
    t0 = time.monotonic()
    ok = srv.healthz(timeout=15)
    took = time.monotonic() - t0
    hwm = kb(srv.proc.pid, "VmHWM")
    for s in socks:
        s.close()
    srv.stop()
    return (f"{len(socks)} trickling connections from {addrs} addresses: a fresh /healthz "
            f"{'answered' if ok else 'NOT answered'} in {took:.2f} s, VmHWM {hwm} kB")


def ztxt_png(chunks=300, each=7_500_000):
    """A 64 x 64 grey PNG carrying chunks zTXt chunks that inflate to each bytes apiece."""
    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))
    ihdr = struct.pack(">IIBBBBB", 64, 64, 8, 0, 0, 0, 0)
    text = chunk(b"zTXt", b"Comment\0\0" + zlib.compress(b"\0" * each, 9))
    idat = chunk(b"IDAT", zlib.compress(b"".join(b"\0" + bytes(range(64)) for _ in range(64))))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + text * chunks + idat +
            chunk(b"IEND", b""))


def case_ztxt_png(binary):
    srv = Server(binary, [])
    png = ztxt_png()
    srv.json("POST", "/v1/projects", '{"Name":"Z","Visibility":"public"}')
    srv.json("PUT", "/v1/projects/Z/textures/T", "{}")
    head = (f"PUT /v1/projects/Z/textures/T/images/roughness_std.png HTTP/1.1\r\nHost: x\r\n"
            f"Authorization: Bearer {srv.token}\r\nContent-Length: {len(png)}\r\n"
            f"Connection: close\r\n\r\n").encode()
    hwm0 = kb(srv.proc.pid, "VmHWM")
    t0 = time.monotonic()
    line, _ = srv.request(head + png, timeout=120)
    took = time.monotonic() - t0
    hwm1 = kb(srv.proc.pid, "VmHWM")
    t0 = time.monotonic()
    get, _ = srv.request(b"GET /v1/projects/Z/textures/T/images/roughness_low.webp HTTP/1.1\r\n"
                         b"Host: x\r\nConnection: close\r\n\r\n", timeout=120)
    took_get = time.monotonic() - t0
    hwm2 = kb(srv.proc.pid, "VmHWM")
    srv.stop()
    return (f"{len(png) >> 10} kB 64x64 PNG with 300 zTXt: upload {line}, {took:.2f} s, VmHWM "
            f"+{hwm1 - hwm0} kB; anonymous derivative GET {get}, {took_get:.2f} s, VmHWM "
            f"+{hwm2 - hwm1} kB")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--idmatd", required=True)
    ap.add_argument("--only", nargs="*", default=None)
    ap.add_argument("--flood", type=int, default=100, help="query-flood requests")
    a = ap.parse_args()
    cases = {
        "query-flood": lambda: case_query_flood(a.idmatd, a.flood),
        "refused-upload": lambda: case_refused_upload(a.idmatd, 400 << 20),
        "chunked-over-limit": lambda: case_chunked_over_limit(a.idmatd, 300 << 20),
        "slowloris": lambda: case_slowloris(a.idmatd, 16, 64),
        "ztxt-png": lambda: case_ztxt_png(a.idmatd),
    }
    for name, run in cases.items():
        if a.only and name not in a.only:
            continue
        print(f"{name:20} {run()}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
