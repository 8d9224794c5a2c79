"""Screenshot a served replay in headless Chromium (the README picture: --out docs/replay.png); --report/--dump-recording say what the browser got."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from selfrescue_mj.cli import script_main

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
)
"""Flags that run Debian's chromium headless as root; software WebGL (SwiftShader) renders the viewer."""
WINDOW = (1600, 1000)
FRESH_ENV = "selfrescue_mj/PitEscape-v1"
URL_PATTERN = re.compile(r"serving the replay at (\S+) \(server pid (\d+)")

# Rerun's page makes its WebHandle in a local variable; wrapping the constructor before the wasm
# loads keeps a reference, so we can ask the viewer what recording it holds.
CAPTURE_HANDLE = """(() => {
  if (typeof wasm_bindgen === "undefined" || !wasm_bindgen.WebHandle) return "not yet";
  if (wasm_bindgen.__captured) return "captured";
  const Original = wasm_bindgen.WebHandle;
  wasm_bindgen.WebHandle = function (options) { const h = new Original(options); window.__rerunHandle = h; return h; };
  wasm_bindgen.__captured = true;
  return "captured";
})()"""
"""Run until it says "captured": between re_viewer.js defining ``wasm_bindgen`` and the wasm
finishing to compile (seconds, in software) the page has not made its handle yet."""
RECORDING_SIZE = "(() => { try { return window.__rerunHandle ? window.__rerunHandle.save_recording().length : -1; } catch (e) { return -2; } })()"
RECORDING_BASE64 = """(() => {
  const bytes = window.__rerunHandle.save_recording();
  let s = "";
  for (let i = 0; i < bytes.length; i += 0x8000) s += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(s);
})()"""


def chromium_binary() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Chromium:
    """Headless Chromium driven over the DevTools protocol (on loopback, a fresh profile)."""

    def __init__(self, binary: str, window=WINDOW):
        from websockets.sync.client import connect

        self.profile = tempfile.mkdtemp(prefix="chromium-profile-")
        self.process = subprocess.Popen(
            [binary, *CHROMIUM_FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-port=0",
             f"--window-size={window[0]},{window[1]}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
        port_file = Path(self.profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            if time.monotonic() > deadline or self.process.poll() is not None:
                self.close()
                raise RuntimeError("chromium did not open its DevTools port")
            time.sleep(0.05)
        port = port_file.read_text().split()[0]
        pages = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list"))
        page = next(p for p in pages if p.get("type") == "page")
        self._connection = connect(page["webSocketDebuggerUrl"], max_size=None, open_timeout=30)
        self.ws = self._connection.__enter__()
        self._id = 0
        self.events: list[dict] = []
        self.call("Runtime.enable")
        self.call("Log.enable")
        self.call("Network.enable")
        self.call("Emulation.setDeviceMetricsOverride", width=window[0], height=window[1], deviceScaleFactor=1, mobile=False)

    def call(self, method: str, **params):
        self._id += 1
        self.ws.send(json.dumps({"id": self._id, "method": method, "params": params}))
        while True:
            message = json.loads(self.ws.recv(timeout=60))
            if message.get("id") == self._id:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)

    def evaluate(self, expression: str):
        result = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        return result.get("result", {}).get("value")

    def pump(self, seconds: float) -> None:
        """Collect events for ``seconds``."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                self.events.append(json.loads(self.ws.recv(timeout=max(0.01, deadline - time.monotonic()))))
            except TimeoutError:
                pass

    def screenshot(self, path: Path) -> None:
        path.write_bytes(base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"]))

    def report(self) -> dict:
        """What the browser said: HTTP responses, failed loads, warnings and errors (debug noise left out)."""
        out = {"responses": [], "failed": [], "console": [], "exceptions": []}
        urls = {}
        for m in self.events:
            method, params = m.get("method"), m.get("params", {})
            if method == "Network.requestWillBeSent":
                urls[params.get("requestId")] = params.get("request", {}).get("url", "")[:200]
            elif method == "Network.responseReceived":
                out["responses"].append([params["response"]["status"], params["response"]["url"][:200]])
            elif method == "Network.loadingFailed":
                out["failed"].append([params.get("errorText"), urls.get(params.get("requestId"), "?")])
            elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "warning"):
                out["console"].append(" ".join(str(a.get("value", a.get("description", "")))[:300] for a in params.get("args", [])))
            elif method == "Log.entryAdded" and params["entry"]["level"] in ("error", "warning"):
                out["console"].append(params["entry"]["text"][:300])
            elif method == "Runtime.exceptionThrown":
                out["exceptions"].append(json.dumps(params.get("exceptionDetails", {}))[:500])
        return out

    def close(self) -> None:
        try:
            self.ws.close()
        except Exception:
            pass
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        shutil.rmtree(self.profile, ignore_errors=True)


def start_replay(run_dir: Path, save: Path, extra: list[str]) -> tuple[subprocess.Popen, str]:
    """scripts/replay.py --serve on free ports; returns it and the viewer URL it printed."""
    cmd = [sys.executable, str(ROOT / "scripts" / "replay.py"), str(run_dir), "--serve", "--web-port", "0", "--grpc-port", "0", "--save", str(save), *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
    for line in proc.stdout:
        match = URL_PATTERN.search(line)
        if match:
            return proc, match.group(1)
    proc.wait()
    raise ValueError(f"replay.py --serve exited {proc.returncode} without serving: {proc.stderr.read().strip()}")


def stop(proc: subprocess.Popen) -> int:
    """Ctrl-C to replay.py by its process id; it stops its server."""
    proc.send_signal(signal.SIGINT)
    try:
        return proc.wait(30)
    except subprocess.TimeoutExpired:
        proc.kill()
        return proc.wait()


def capture(url: str, out: Path | None, dump: Path | None, settle: float, timeout: float) -> dict:
    """Open ``url``, wait until the viewer holds a recording that stops growing, then screenshot it."""
    binary = chromium_binary()
    if binary is None:
        raise FileNotFoundError("chromium is not installed (Debian: apt-get install -y chromium)")
    browser = Chromium(binary)
    try:
        browser.call("Page.navigate", url=url)
        deadline, last, sizes = time.monotonic() + timeout, None, []
        while browser.evaluate(CAPTURE_HANDLE) != "captured":
            if time.monotonic() > deadline:
                raise RuntimeError("the viewer page never defined wasm_bindgen.WebHandle")
            time.sleep(0.01)
        if browser.evaluate("typeof window.__rerunHandle") != "undefined":
            raise RuntimeError("the viewer made its handle before it could be captured")
        while time.monotonic() < deadline:
            browser.pump(0.5)
            size = browser.evaluate(RECORDING_SIZE)
            sizes.append(size)
            if isinstance(size, int) and size > 0 and size == last:
                break
            last = size
        browser.pump(settle)  # let the software renderer draw a few frames
        report = {"url": url, "recording_bytes": browser.evaluate(RECORDING_SIZE), "sizes_seen": sizes[-5:], **browser.report()}
        if out is not None:
            browser.screenshot(out)
        if dump is not None and isinstance(report["recording_bytes"], int) and report["recording_bytes"] > 0:
            dump.write_bytes(base64.b64decode(browser.evaluate(RECORDING_BASE64)))
        return report
    finally:
        browser.close()


def add_arguments(p) -> None:
    p.add_argument("run_dir", type=Path, nargs="?", default=None, help="a folder written by train.py (default: train the rover afresh)")
    p.add_argument("--episodes", type=int, default=100, help="trials of the fresh run without RUN_DIR")
    p.add_argument("--out", type=Path, default=Path("logs") / "replay.png", help="the picture (the README's is docs/replay.png)")
    p.add_argument("--report", type=Path, default=None, help="write what the browser reported here (JSON)")
    p.add_argument("--dump-recording", type=Path, default=None, help="write the recording the viewer holds here (.rrd)")
    p.add_argument("--settle", type=float, default=4.0, help="seconds to let the viewer draw")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds to wait for the recording")
    p.add_argument("replay_args", nargs="*", help="passed to replay.py after --, e.g. -- --starts 3")


def run(args) -> int:
    if args.run_dir is not None and not args.run_dir.is_dir():
        raise FileNotFoundError(f"no run folder {args.run_dir}")
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = args.run_dir
        if run_dir is None:  # the README picture: the rover, heuristic reward, seed 0
            run_dir = Path(tmp) / "run"
            subprocess.run([sys.executable, str(ROOT / "scripts" / "train.py"), "--env", FRESH_ENV, "--reward", "heuristic", "--seed", "0",
                            "--episodes", str(args.episodes), "--out", str(run_dir), "--quiet"], check=True, stdout=subprocess.DEVNULL)
        proc, url = start_replay(run_dir, Path(tmp) / "replay.rrd", args.replay_args)
        try:
            args.out.parent.mkdir(parents=True, exist_ok=True)
            report = capture(url, args.out, args.dump_recording, args.settle, args.timeout)
        finally:
            report_rc = stop(proc)
    report["replay_exit_status"] = report_rc
    if args.report is not None:
        args.report.write_text(json.dumps(report, indent=2) + "\n")
    print(f"{args.out}: viewer holds {report['recording_bytes']} bytes of recording; replay.py exited {report_rc}")
    return 0 if isinstance(report["recording_bytes"], int) and report["recording_bytes"] > 0 else 1


if __name__ == "__main__":
    script_main(sys.modules[__name__], "screenshot.py")
