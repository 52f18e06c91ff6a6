"""Interrupting a CLI process in tests, as a user would: Ctrl-C on a terminal (SIGINT to the
process group) or ``kill PID`` (SIGTERM), once the run has reached a given point."""

import os
import signal
import subprocess
import time


def wait_for(condition, timeout: float, what: str):
    """Poll ``condition()`` until it is truthy (returned) or ``timeout`` s pass (AssertionError)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")


def interrupt_when(command, cwd, env, ready, what: str, signum: int, timeout: float = 600, before_signal=None):
    """Start ``command`` in its own session; once ``ready()`` holds, send ``signum`` (SIGINT to the
    group, else to the process). Returns (exit code, stderr, ``before_signal(proc)``'s value); the
    process group is killed if it outlives the test."""
    proc = subprocess.Popen(command, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    seen = None
    try:
        wait_for(lambda: proc.poll() is not None or ready(), timeout, what)
        assert proc.poll() is None, proc.communicate()
        if before_signal is not None:
            seen = before_signal(proc)
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signal.SIGINT)         # Ctrl-C on a terminal
        else:
            proc.send_signal(signal.SIGTERM)           # kill PID
        _, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, stderr, seen
