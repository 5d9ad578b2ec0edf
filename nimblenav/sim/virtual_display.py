"""A private X display (Xvfb) for programs that only keep time, or only run, with a window.

Why: Stage 4.3 paces its world to real time only in its FLTK GUI (``WorldGui`` re-arms an FLTK
timeout of ``interval_sim / speedup`` per update); headless ``stageros -g`` loops as fast as it
can (about 170x real time here), so move_base's control loop and tf fall behind the sim clock.
Running the GUI on an X server nobody sees keeps Stage's own pacing, unmodified.

Xvfb picks a free display itself (``-displayfd``), so concurrent runs (rostest suites, demos)
never race for a display number. ROS-free.
"""
from __future__ import annotations

import os
import select
import shutil
import signal
import subprocess
import tempfile
import time
from typing import IO, Dict, List, Optional


class VirtualDisplayError(RuntimeError):
    """Xvfb is missing or did not come up."""


def _die_with_parent() -> None:
    """Child-side: SIGTERM when the parent dies, however it dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass  # not Linux: the parent's own cleanup still stops the child


class VirtualDisplay:
    """``with VirtualDisplay() as env: subprocess.run(cmd, env=env)``: an Xvfb screen for the block.

    ``env`` is a copy of ``os.environ`` with ``DISPLAY`` set and software OpenGL selected
    (``LIBGL_ALWAYS_SOFTWARE=1``: Xvfb has no GPU).
    """

    def __init__(self, size: str = "320x240x24", timeout_s: float = 10.0, xvfb: str = "Xvfb",
                 fbdir: Optional[str] = None) -> None:
        self.size = size
        self.fbdir = fbdir  # Xvfb keeps its screen in <fbdir>/Xvfb_screen0 (XWD): a screenshot without X tools
        self.timeout_s = timeout_s
        self.xvfb = xvfb
        self.proc: Optional[subprocess.Popen] = None
        self._stderr: Optional[IO[bytes]] = None
        self.display = ""

    def start(self) -> Dict[str, str]:
        exe = shutil.which(self.xvfb)
        if exe is None:
            raise VirtualDisplayError(
                f"{self.xvfb} not found: install the xvfb package (apt-get install xvfb), "
                "or give the program a real display")
        read_fd, write_fd = os.pipe()
        cmd: List[str] = [exe, "-displayfd", str(write_fd), "-screen", "0", self.size,
                          "-nolisten", "tcp", "-noreset"]
        if self.fbdir:
            cmd += ["-fbdir", self.fbdir]
        # stderr to a file, not a pipe: nobody reads it while Xvfb runs, and a full pipe blocks it
        self._stderr = tempfile.TemporaryFile()  # noqa: SIM115 (closed in stop())
        # preexec_fn is safe here: the callers start their children before any thread
        # own session: a signal to our process group (roslaunch stops a node so) must reach the
        # program first; Xvfb is stopped after it, by stop()
        self.proc = subprocess.Popen(cmd, pass_fds=(write_fd,), stdout=subprocess.DEVNULL, start_new_session=True,
                                     stderr=self._stderr, preexec_fn=_die_with_parent)  # noqa: PLW1509
        os.close(write_fd)
        number = b""
        deadline = time.monotonic() + self.timeout_s
        try:
            while not number.endswith(b"\n"):
                left = deadline - time.monotonic()
                ready, _, _ = select.select([read_fd], [], [], max(0.0, left))
                chunk = os.read(read_fd, 16) if ready else b""
                if not chunk:
                    break
                number += chunk
        finally:
            os.close(read_fd)
        if not number.strip().isdigit():
            err = self._stop_and_read_stderr()
            raise VirtualDisplayError(f"Xvfb did not start within {self.timeout_s:g} s: {err or 'no output'}")
        self.display = ":" + number.decode().strip()
        env = dict(os.environ)
        env["DISPLAY"] = self.display
        env["LIBGL_ALWAYS_SOFTWARE"] = "1"
        return env

    def _stop_and_read_stderr(self) -> str:
        if self._stderr is None:
            return ""
        self._terminate()
        self._stderr.seek(0)
        text = self._stderr.read().decode("utf-8", "replace").strip()[-400:]
        self.stop()
        return text

    def _terminate(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def stop(self) -> None:
        """Terminate Xvfb (idempotent)."""
        self._terminate()
        if self._stderr is not None:
            self._stderr.close()
            self._stderr = None

    def __enter__(self) -> Dict[str, str]:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def run_forwarding_signals(cmd: List[str], env: Optional[Dict[str, str]] = None) -> int:
    """Run ``cmd`` as a child that dies with us; SIGINT/SIGTERM/SIGHUP we get are passed on to it.

    Returns its exit code (128 + signal number if a signal ended it, as a shell reports it).
    """
    child = subprocess.Popen(cmd, env=env, preexec_fn=_die_with_parent)  # noqa: PLW1509 (no threads yet)

    def forward(signum: int, _frame: object) -> None:
        if child.poll() is None:
            child.send_signal(signum)

    previous = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        code = child.wait()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    return 128 - code if code < 0 else code
