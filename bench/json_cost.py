#!/usr/bin/env python3
"""Peak memory (VmHWM) and time of the JSON requests of the hostile-clients issue (point 5).

Starts the idmatd given on a temporary data directory and measures, each from a reset high-water
mark (/proc/<pid>/clear_refs), so that every figure is that one request's peak:
  put-11M   PUT of a material whose Extensions hold 11 M empty objects (a 32 MB body)
  get-mat   GET of that material (when it was stored)
  get-index GET /index of its project
  both      the two GETs at once
  put-20k   PUT /index of 20 000 materials;  get-20k  GET /index of it
Prints one line per case: status, answer bytes, peak RSS in MB, seconds. Asserts nothing.

  python3 bench/json_cost.py --idmatd build/idmatd [-- extra serve flags...]
"""
import argparse, http.client, json, os, shutil, subprocess, sys, tempfile, threading, time


def hwm_kb(pid, field="VmHWM"):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return -1


def reset_hwm(pid):
    with open(f"/proc/{pid}/clear_refs", "w") as f:
        f.write("5")


def request(port, token, method, path, body=None):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=600)
    headers = {"Authorization": "Bearer " + token}
    if body is not None:
        headers["Content-Type"] = "application/json"
    c.request(method, path, body=body, headers=headers)
    r = c.getresponse()
    data = r.read()
    c.close()
    return r.status, len(data)


def measure(pid, name, fn):
    reset_hwm(pid)
    base = hwm_kb(pid)
    t = time.monotonic()
    out = fn()
    dt = time.monotonic() - t
    peak = hwm_kb(pid)
    print(f"{name:10s} {out}  peak {peak / 1024:8.1f} MB (from {base / 1024:.1f})  {dt:6.2f} s",
          flush=True)


class Server:
    """idmatd on data directory d, started fresh for each case: its peak is that case's."""

    def __init__(self, binary, d, extra):
        self.d = d
        pf = os.path.join(d, "port")
        if os.path.exists(pf):
            os.unlink(pf)
        self.log = open(os.path.join(d, "log"), "a")
        self.p = subprocess.Popen([binary, "serve", "--port", "0", "--port-file", pf,
                                   "--data-dir", os.path.join(d, "data")] + extra,
                                  stderr=self.log)
        for _ in range(400):
            if os.path.exists(pf) and open(pf).read().strip():
                break
            time.sleep(0.05)
        self.port = int(open(pf).read())
        self.token = open(os.path.join(d, "data", "admin.token")).read().strip()
        self.pid = self.p.pid

    def req(self, method, path, body=None):
        return request(self.port, self.token, method, path, body)

    def stop(self):
        self.p.terminate()
        self.p.wait()
        self.log.close()


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--idmatd", required=True)
    ap.add_argument("extra", nargs="*")
    a = ap.parse_args()
    d = tempfile.mkdtemp(prefix="jsoncost-")
    try:
        s = Server(a.idmatd, d, a.extra)
        print("idle       peak %.1f MB" % (hwm_kb(s.pid) / 1024))
        for name in ("Big", "Many"):
            s.req("POST", "/v1/projects",
                  json.dumps({"Name": name, "Title": "t", "Visibility": "public"}))
        n = 11_000_000
        body = b'{"Diffuse":{"Red":0.5,"Green":0.5,"Blue":0.5},"Extensions":{"x":[' + \
            b"{}," * (n - 1) + b"{}]}}"
        measure(s.pid, "put-11M",
                lambda: s.req("PUT", "/v1/projects/Big/materials/M", body) + (len(body),))
        del body
        s.stop()
        for name, path in (("get-mat", "/v1/projects/Big/materials/M"),
                           ("get-index", "/v1/projects/Big/index")):
            s = Server(a.idmatd, d, a.extra)
            measure(s.pid, name, lambda: s.req("GET", path))
            s.stop()
        s = Server(a.idmatd, d, a.extra)
        res = {}

        def both():
            ts = [threading.Thread(target=lambda k=k, u=u: res.__setitem__(k, s.req("GET", u)))
                  for k, u in (("mat", "/v1/projects/Big/materials/M"),
                               ("index", "/v1/projects/Big/index"))]
            for t in ts:
                t.start()
            for t in ts:
                t.join()
            return res["mat"], res["index"]
        measure(s.pid, "both", both)
        s.stop()

        mats = [{"Name": "M%05d" % i, "Diffuse": {"Red": 0.5, "Green": 0.4, "Blue": 0.3},
                 "Ambient": 0.3, "Shininess": 10,
                 "Extensions": {"acme": {"sku": "S-%d" % i, "tags": [1, 2, 3]}}}
                for i in range(20000)]
        idx = json.dumps({"Version": "1.2", "Materials": mats}).encode()
        s = Server(a.idmatd, d, a.extra)
        measure(s.pid, "put-20k",
                lambda: s.req("PUT", "/v1/projects/Many/index", idx) + (len(idx),))
        s.stop()
        s = Server(a.idmatd, d, a.extra)
        measure(s.pid, "get-20k", lambda: s.req("GET", "/v1/projects/Many/index"))
        s.stop()
    finally:
        shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    main()
