#!/usr/bin/env python3
"""teleopctl view in a real browser (headless Chromium over the DevTools protocol).

teleopd runs the embedded default (config/examples/paper-sim.yaml: §V on emulated drives
in-process, over the memory bus, in real time) with its control socket in a temporary directory;
teleopctl view serves it on a free loopback port; Chromium loads the page. Checks:
  1. the page's plots fill: every plot holds rows, more than 3 s of windows arrived, the slave moved
     (its plotted position spans more than 1 mm), the latency histogram has buckets;
  2. a plotted value matches the daemon: after `teleopctl stop` the tank and the reclaimed energy
     hold still, and the page's last window must equal `teleopctl status` (to 1e-12 J), in state
     safe_stop; after the run, the page's reclaimed energy is at most the friction the emulated
     plant dissipated (the summary's friction_dissipated_J, the emulator's truth);
  3. a subscriber that never reads holds nothing up: one is connected through all of this, the
     page still streams, and the daemon drops it after 10 s without a byte taken;
  4. HTTP: the read-only view answers POST /api/set with 403; a view with --allow-set sets
     passivity.tank.desired_energy through the daemon's set (its `old → new` log line) and the
     stream's H_d follows; a bad request gets 400 with what was expected; the CSP header is there.
  5. the last-stop panel: after the stop, /last-stop.csv serves the file the flight recorder wrote
     (the status's last_stop_file) and the panel draws all its rows; against a stand-in control
     socket whose status names another CSV, the view serves and draws that one;
  6. teleopctl view refuses a non-loopback --listen without --allow-remote, and a bad --listen.
Positive controls: the same fill check against a view with no daemon behind it must fail, the
comparison must fail for a value off by 1 mJ, and the panel is empty for a status naming no file.
  view_browser.py TELEOPD TELEOPCTL SOURCE_DIR [--screenshot FILE.png]
"""
import base64
import json
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request

teleopd, teleopctl, src = sys.argv[1:4]
if shutil.which("chromium") is None:
    sys.exit("FAIL chromium not found: apt-get install chromium (.ci/install-deps installs it)")
screenshot = sys.argv[sys.argv.index("--screenshot") + 1] if "--screenshot" in sys.argv else None
work = tempfile.mkdtemp(prefix="view-browser-")
sock_path = os.path.join(work, "teleopd.sock")
procs = []
failures = []


def fail(msg):
    print("FAIL", msg, flush=True)
    failures.append(msg)


def ok(msg):
    print("ok  ", msg, flush=True)


def cleanup():
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
            try:
                p.wait(5)
            except subprocess.TimeoutExpired:
                p.kill()


def ctl(*args):
    return subprocess.run([teleopctl, "--socket", sock_path, "--timeout", "3", *args],
                          capture_output=True, text=True)


def status():
    r = ctl("--json", "status")
    return json.loads(r.stdout) if r.returncode == 0 else None


def start_view(extra=(), socket_path=sock_path):
    err = open(os.path.join(work, f"view-{len(procs)}.log"), "w")
    p = subprocess.Popen([teleopctl, "--socket", socket_path, "view", "--listen", "127.0.0.1:0", *extra],
                         stdout=subprocess.PIPE, stderr=err, text=True)
    procs.append(p)
    line = p.stdout.readline()
    m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
    if not m:
        raise SystemExit(f"FAIL teleopctl view printed no URL: {line!r}")
    return int(m.group(1)), p


def http(port, path, method="GET", body=None, headers=None):
    req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=body, method=method, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, dict(r.headers), r.read().decode()
    except urllib.error.HTTPError as e:
        return e.code, dict(e.headers), e.read().decode()


# --- a minimal DevTools-protocol client (RFC 6455 text frames, stdlib only) ---
class Cdp:
    def __init__(self, ws_url):
        m = re.match(r"ws://([^:/]+):(\d+)(/.*)", ws_url)
        self.s = socket.create_connection((m.group(1), int(m.group(2))), timeout=30)
        key = base64.b64encode(os.urandom(16)).decode()
        self.s.sendall((f"GET {m.group(3)} HTTP/1.1\r\nHost: {m.group(1)}:{m.group(2)}\r\nUpgrade: websocket\r\n"
                        f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            head += self.s.recv(1)
        if b" 101 " not in head.split(b"\r\n")[0]:
            raise RuntimeError(f"DevTools handshake: {head[:100]!r}")
        self.next_id = 0

    def _recv_exact(self, n):
        b = b""
        while len(b) < n:
            chunk = self.s.recv(n - len(b))
            if not chunk:
                raise RuntimeError("DevTools connection closed")
            b += chunk
        return b

    def _recv(self):
        data = b""
        while True:
            b0, b1 = self._recv_exact(2)
            n = b1 & 0x7F
            if n == 126:
                n = struct.unpack(">H", self._recv_exact(2))[0]
            elif n == 127:
                n = struct.unpack(">Q", self._recv_exact(8))[0]
            data += self._recv_exact(n)
            if b0 & 0x80:
                return json.loads(data)

    def call(self, method, **params):
        self.next_id += 1
        payload = json.dumps({"id": self.next_id, "method": method, "params": params}).encode()
        mask = os.urandom(4)
        n = len(payload)
        head = bytes([0x81]) + (bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
                                if n < 65536 else bytes([0x80 | 127]) + struct.pack(">Q", n))
        self.s.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(payload)))
        while True:
            msg = self._recv()
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg["result"]

    def evaluate(self, expression):
        r = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(f"page: {r['exceptionDetails'].get('exception', {}).get('description')}")
        return r["result"].get("value")


def open_browser(url):
    profile = tempfile.mkdtemp(prefix="chromium-", dir=work)
    args = ["chromium", "--headless=new", "--disable-gpu", "--no-first-run", "--remote-debugging-port=0",
            f"--user-data-dir={profile}", "--window-size=1500,2100", "about:blank"]
    if os.geteuid() == 0:
        args.insert(1, "--no-sandbox")
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    procs.append(p)
    deadline = time.time() + 60
    ws = None
    while time.time() < deadline and ws is None:
        line = p.stderr.readline()
        m = re.search(r"DevTools listening on (ws://\S+)", line)
        if m:
            ws = m.group(1)
    if ws is None:
        raise SystemExit("FAIL chromium did not start its DevTools endpoint")
    port = int(re.match(r"ws://[^:]+:(\d+)", ws).group(1))
    req = urllib.request.Request(f"http://127.0.0.1:{port}/json/new?{url}", method="PUT")
    with urllib.request.urlopen(req, timeout=30) as r:
        target = json.loads(r.read())
    return Cdp(target["webSocketDebuggerUrl"]), p


PAGE_FACTS = """(() => {
  const b = document.body ? document.body.dataset : {};
  const rows = {};
  for (const d of document.querySelectorAll('.plot[id^="plot-"]')) rows[d.id] = Number(d.dataset.rows);
  const pos = (typeof view !== 'undefined') ? view.windows.map(w => w.slave_position[0][2]) : [];
  return JSON.stringify({windows: Number(b.windows || 0), tank: b.tankLast === undefined ? null : Number(b.tankLast),
    reclaimed: b.reclaimedLast === undefined ? null : Number(b.reclaimedLast), state: b.stateLast || null,
    rows, slave_span: pos.length ? Math.max(...pos) - Math.min(...pos) : 0,
    desired: (typeof view !== 'undefined' && view.last) ? view.last.desired_energy[2] : null,
    text: document.getElementById('state') ? document.getElementById('state').textContent : 'not loaded'});
})()"""


def page_facts(cdp):
    return json.loads(cdp.evaluate(PAGE_FACTS))


def filled(facts, min_windows=300):
    """Empty when the plots filled: every plot has rows, enough windows, the slave moved."""
    why = []
    if facts["windows"] < min_windows:
        why.append(f"{facts['windows']} windows (< {min_windows})")
    if not facts["rows"] or any(n <= 0 for n in facts["rows"].values()):
        why.append(f"plots without rows: {facts['rows']}")
    if facts["slave_span"] < 1e-3:
        why.append(f"the slave's plotted position spans {facts['slave_span']:.3g} m (< 1 mm)")
    return why


def matches(page_value, daemon_value, tolerance=1e-12):
    return page_value is not None and daemon_value is not None and abs(page_value - daemon_value) <= tolerance


def wait_for(cdp, predicate, seconds):
    deadline = time.time() + seconds
    facts = page_facts(cdp)
    while time.time() < deadline and not predicate(facts):
        time.sleep(0.5)
        facts = page_facts(cdp)
    return facts


try:
    cfg = os.path.join(work, "teleopd.yaml")
    with open(os.path.join(src, "config/examples/paper-sim.yaml")) as f, open(cfg, "w") as out:
        text = re.sub(r"^(\s*status_socket:).*$", rf'\1 "{sock_path}"', f.read(), flags=re.M)
        out.write(text)
    subprocess.run(["sed", "-i", "-f", os.path.join(src, "tests/integration/stall-tolerant.sed"), cfg], check=True)
    summary = os.path.join(work, "summary.json")
    log = open(os.path.join(work, "teleopd.log"), "w")
    env = dict(os.environ, TELEOPD_LOCK_DIR=work)
    daemon = subprocess.Popen([teleopd, "--config", cfg, "--duration", "45", "--summary", summary,
                               "--no-status-line"], stdout=subprocess.DEVNULL, stderr=log, env=env)
    procs.append(daemon)
    for _ in range(150):
        s = status()
        if s and s.get("state") == "running":
            break
        time.sleep(0.1)
    else:
        raise SystemExit("FAIL teleopd did not reach running:\n" + open(log.name).read()[-2000:])
    ok("teleopd running on the embedded default")

    # 3. A subscriber that never reads, for the whole test.
    stalled = socket.socket(socket.AF_UNIX)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.connect(sock_path)
    stalled.sendall(b"subscribe\n")
    stalled_since = time.time()

    port, _ = start_view()
    cdp, _ = open_browser(f"http://127.0.0.1:{port}/")
    facts = wait_for(cdp, lambda f: not filled(f), 40)
    why = filled(facts)
    if why:
        fail("the page's plots did not fill: " + "; ".join(why))
    else:
        ok(f"plots filled: {facts['windows']} windows, {len(facts['rows'])} plots, slave moved "
           f"{facts['slave_span'] * 1e3:.1f} mm")
    if screenshot:
        time.sleep(float(os.environ.get("VIEW_SCREENSHOT_AFTER_S", "1")))
        height = cdp.evaluate("document.querySelector('header').offsetHeight + document.querySelector('main').scrollHeight + 8")
        clip = {"x": 0, "y": 0, "width": 1500, "height": min(2100, int(height)), "scale": 1}
        png = base64.b64decode(cdp.call("Page.captureScreenshot", format="png", clip=clip)["data"])
        with open(screenshot, "wb") as f:
            f.write(png)
        ok(f"screenshot {screenshot} ({len(png)} bytes)")

    # 2. The tank and the reclaim hold still in safe stop: the page's last window against status.
    if ctl("stop").returncode != 0:
        fail("teleopctl stop refused")
    facts = wait_for(cdp, lambda f: f["state"] == "safe_stop", 15)
    time.sleep(1.0)  # a few more safe-stop windows
    facts = page_facts(cdp)
    s = status()
    if facts["state"] != "safe_stop" or s is None:
        fail(f"the page's last window is in state {facts['state']}, the daemon {s and s['state']}")
    elif matches(facts["tank"], s["tank"]) and matches(facts["reclaimed"], s["reclaimed"]):
        ok(f"page tank {facts['tank']!r} J, reclaimed {facts['reclaimed']!r} J = teleopctl status's")
    else:
        fail(f"page tank {facts['tank']!r}, reclaimed {facts['reclaimed']!r} J; status {s['tank']!r}, "
             f"{s['reclaimed']!r} J")
    if s is not None and matches(facts["tank"], s["tank"] + 1e-3):
        fail("positive control: the comparison took a tank off by 1 mJ")
    else:
        ok("positive control: a tank off by 1 mJ does not match")

    # 4. HTTP: read-only set, CSP, a bad request; then --allow-set through the daemon's set.
    code, headers, body = http(port, "/api/set", "POST", b"key=passivity.tank.desired_energy&value=0.12",
                               {"X-Teleop-View": "1"})
    if code == 403 and "--allow-set" in body:
        ok("read-only view: POST /api/set is 403 (" + json.loads(body)["error"] + ")")
    else:
        fail(f"read-only view answered set with {code}: {body}")
    code, headers, body = http(port, "/")
    if headers.get("Content-Security-Policy") == "default-src 'self'" and code == 200:
        ok("the page is served with Content-Security-Policy: default-src 'self'")
    else:
        fail(f"GET / {code}, CSP {headers.get('Content-Security-Policy')!r}")
    with socket.create_connection(("127.0.0.1", port), timeout=5) as raw:
        raw.sendall(b"GET /api/status FTP/9\r\nHost: 127.0.0.1\r\n\r\n")
        answer = raw.recv(4096).decode()
    if " 505 " in answer.split("\r\n")[0] and "expected HTTP/1.1" in answer:
        ok("a bad request line: " + answer.split("\r\n")[0])
    else:
        fail("bad request line answered: " + answer[:200])
    # The flight recorder wrote last-stop.csv beside the summary at the stop; the status names it
    # and the view serves exactly that file.
    s = status()
    recorded = (s or {}).get("last_stop_file") or ""
    code, _, body = http(port, "/last-stop.csv")
    on_disk = open(recorded).read() if recorded and os.path.exists(recorded) else None
    if code == 200 and on_disk is not None and body == on_disk and '"cause": "operator stop"' in body.split("\n")[0]:
        ok(f"/last-stop.csv serves teleopd's flight recorder file {recorded} (cause: operator stop)")
    else:
        fail(f"/last-stop.csv: {code} {body[:200]!r}; status names {recorded!r}")

    ctl("enable")
    wport, _ = start_view(["--allow-set"])
    code, _, body = http(wport, "/api/set", "POST", b"key=passivity.tank.desired_energy&value=0.12",
                         {"X-Teleop-View": "1", "Content-Type": "application/x-www-form-urlencoded"})
    logged = "passivity.tank.desired_energy: 0.1 → 0.12" in open(log.name).read()
    if code == 200 and logged:
        ok("--allow-set: set through the daemon, logged as `passivity.tank.desired_energy: 0.1 → 0.12`")
    else:
        fail(f"--allow-set: {code} {body}, logged: {logged}")
    code, _, body = http(wport, "/api/set", "POST", b"key=passivity.tank.desired_energy&value=99",
                         {"X-Teleop-View": "1"})
    if code == 422 and "expected [0, 10] J" in body:
        ok("--allow-set: out of range refused by the daemon's rule (422): " + json.loads(body)["error"])
    else:
        fail(f"--allow-set, 99 J: {code} {body}")
    facts = wait_for(cdp, lambda f: f["desired"] == 0.12, 10)
    if facts["desired"] == 0.12:
        ok("the stream's H_d follows the set: 0.12 J")
    else:
        fail(f"the stream's H_d is {facts['desired']} after the set")

    # 3. The stalled subscriber: the page kept streaming; the daemon dropped it.
    time.sleep(max(0.0, 10 - (time.time() - stalled_since)))
    before = page_facts(cdp)["windows"]
    time.sleep(1.5)
    after = page_facts(cdp)["windows"]
    deadline = time.time() + 15  # the daemon drops it 10 s after the last byte it took
    while time.time() < deadline:
        dropped = "a subscriber took nothing for 10000 ms: dropped" in open(log.name).read()
        if dropped:
            break
        time.sleep(0.5)
    if after > before + 50 and dropped:
        ok(f"a subscriber that never read: the page went on ({after - before} windows in 1.5 s), the daemon dropped it")
    else:
        fail(f"stalled subscriber: page {before} -> {after} windows, dropped logged: {dropped}")
    stalled.close()

    # Positive control: a view with no daemon behind it does not fill.
    nport, _ = start_view(socket_path=os.path.join(work, "nothing.sock"))
    cdp2, _ = open_browser(f"http://127.0.0.1:{nport}/")
    time.sleep(4)
    why = filled(page_facts(cdp2))
    if why:
        ok("positive control: with no daemon the fill check fails (" + "; ".join(why) + ")")
    else:
        fail("positive control: the fill check passed with no daemon behind the view")

    # 5. The last-stop panel against a stand-in control socket whose status names a last_stop_file;
    # the view serves that file and the page draws it. Positive control: the stand-in then names
    # none, and a fresh page's panel stays empty.
    csv_path = os.path.join(work, "stand-in-last-stop.csv")
    with open(csv_path, "w") as f:
        f.write("t_s,tank_J,slave_position_m\n" + "".join(f"{i * 0.001},{0.05 - i * 1e-4},{i * 1e-3}\n"
                                                          for i in range(50)))
    fake_path = os.path.join(work, "fake.sock")
    fake = socket.socket(socket.AF_UNIX)
    fake.bind(fake_path)
    fake.listen(8)

    def serve_fake():
        while True:
            try:
                c, _ = fake.accept()
            except OSError:
                return
            req = c.recv(4096).decode().strip()
            if req == "status":
                named = {"last_stop_file": csv_path} if fake_names_file else {}
                c.sendall((json.dumps({"ok": True, "state": "safe_stop", "state_cause": "teleopctl stop",
                                       "rate_hz": 1000, "cycles": 1, **named}) + "\n").encode())
            elif req == "tunables":
                c.sendall(b'{"ok":true,"tunables":[]}\n')
            elif req == "subscribe":
                c.sendall(b'{"ok":false,"error":"no stream here"}\n')
            c.close()
    fake_names_file = True
    threading.Thread(target=serve_fake, daemon=True).start()
    fport, _ = start_view(socket_path=fake_path)
    code, _, body = http(fport, "/last-stop.csv")
    if code == 200 and body == open(csv_path).read():
        ok("/last-stop.csv serves the file the status names (last_stop_file)")
    else:
        fail(f"/last-stop.csv with last_stop_file: {code} {body[:200]}")
    cdp3, _ = open_browser(f"http://127.0.0.1:{fport}/")
    panel = "JSON.stringify({text: document.getElementById('last-stop-text').textContent, " \
            "canvas: document.querySelectorAll('#last-stop canvas').length})"
    deadline = time.time() + 20
    shown = {}
    while time.time() < deadline:
        try:
            shown = json.loads(cdp3.evaluate(panel))
        except RuntimeError:
            shown = {}
        if shown.get("canvas", 0) > 0:
            break
        time.sleep(0.5)
    if shown.get("canvas", 0) > 0 and "(50 rows)" in shown.get("text", ""):
        ok(f"the last-stop panel draws it: {shown['text']}")
    else:
        fail(f"the last-stop panel: {shown}")
    # Against teleopd: the panel draws the recorder's file, every row of it.
    real = json.loads(cdp.evaluate(panel))
    rows = len(on_disk.strip().split("\n")) - 2 if on_disk else -1  # the JSON header and the column names
    if real["canvas"] > 0 and f"({rows} rows)" in real["text"]:
        ok(f"the last-stop panel against teleopd draws its recorder's file: {real['text']}")
    else:
        fail(f"the panel against teleopd: {real} (the file has {rows} rows)")
    # Positive control: a status that names no file leaves the panel empty.
    fake_names_file = False
    cdp4, _ = open_browser(f"http://127.0.0.1:{fport}/")
    time.sleep(3)
    none = json.loads(cdp4.evaluate(panel))
    if none["canvas"] == 0 and none["text"].startswith("none"):
        ok(f"positive control: a status without last_stop_file leaves the panel saying {none['text']!r}")
    else:
        fail(f"positive control: the panel with no last_stop_file: {none}")
    fake.close()

    # teleopctl view's refusals: a non-loopback address without --allow-remote, a bad --listen.
    r = subprocess.run([teleopctl, "--socket", sock_path, "view", "--listen", "0.0.0.0:0"], capture_output=True,
                       text=True, timeout=10)
    if r.returncode == 2 and "add --allow-remote to mean it" in r.stderr:
        ok("--listen 0.0.0.0 without --allow-remote: exit 2, " + r.stderr.splitlines()[0])
    else:
        fail(f"--listen 0.0.0.0: exit {r.returncode}, {r.stderr[:300]}")
    r = subprocess.run([teleopctl, "view", "--listen", "nowhere"], capture_output=True, text=True, timeout=10)
    if r.returncode == 2 and "expected HOST:PORT" in r.stderr:
        ok("--listen nowhere: exit 2, " + r.stderr.splitlines()[0])
    else:
        fail(f"--listen nowhere: exit {r.returncode}, {r.stderr[:300]}")

    # The emulator's truth: what the page shows as reclaimed is at most what the plant dissipated.
    daemon.wait(60)
    facts = page_facts(cdp)
    with open(summary) as f:
        dissipated = json.load(f)["friction_dissipated_J"]
    if facts["reclaimed"] is not None and facts["reclaimed"] <= dissipated + 1e-3:
        ok(f"page reclaimed {facts['reclaimed']:.4g} J <= the plant's friction dissipated {dissipated:.4g} J")
    else:
        fail(f"page reclaimed {facts['reclaimed']} J against dissipated {dissipated} J")
finally:
    cleanup()

if failures:
    print(f"{len(failures)} failure(s); teleopd's log: {os.path.join(work, 'teleopd.log')}")
    sys.exit(1)
subprocess.run(["rm", "-rf", work])
print("all passed")
