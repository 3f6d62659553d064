"""Child node processes started the way `ros2 run` would, and stopped cleanly.

Used by the bringup script and by the tests, so both start and stop nodes the same way.
"""

from __future__ import annotations

import ctypes
import os
import select
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ament_index_python.packages import get_package_prefix

from palm_common.dds_profile import with_stream_profile

PR_SET_PDEATHSIG = 1  # linux/prctl.h
# The environment variable naming the file descriptors of a gated child: the one it waits on
# before it joins the ROS graph, and the one it tells its parent on that it waits there
# (NodeProcess(gated=True), wait_for_start_gate)
START_GATE_ENV = "PALM_START_GATE"
# s a gated child still waiting gets to end by itself once its gate closes, before any signal
GATE_CLOSE_WAIT = 1.0


def executable_path(package: str, executable: str) -> Path:
    """Where `ros2 run <package> <executable>` finds the executable:
    <prefix>/lib/<package>/<exe>."""
    path = Path(get_package_prefix(package)) / "lib" / package / executable
    if not path.is_file() or not os.access(path, os.X_OK):
        raise FileNotFoundError(f"no executable '{executable}' in package '{package}' ({path})")
    return path


def isolated_environment(domain_id: int | None = None, base: dict | None = None) -> dict:
    """Environment for ROS children: localhost-only discovery, the project's Fast DDS profile
    (unless one is set) and an optional ROS_DOMAIN_ID."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.setdefault("PYTHONUNBUFFERED", "1")
    with_stream_profile(env)
    if domain_id is not None:
        if not 0 <= domain_id <= 232:
            raise ValueError(f"ROS_DOMAIN_ID must be in [0, 232], got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env


@dataclass
class NodeProcess:
    """One node run as a child process, with its parameters file and extra ROS arguments."""

    package: str
    executable: str
    name: str | None = None
    params_files: list[Path] = field(default_factory=list)
    parameters: dict = field(default_factory=dict)
    arguments: list[str] = field(default_factory=list)
    env: dict | None = None
    log_path: Path | None = None
    gated: bool = False  # imports, then waits for open_gate() before joining the graph
    process: subprocess.Popen | None = None
    gate: int | None = None  # the write end of a gated child's start pipe, until used
    waiting: int | None = None  # the read end of the pipe it says "at the gate" on, until heard

    @property
    def label(self) -> str:
        return self.name or self.executable

    def command(self) -> list[str]:
        cmd = [str(executable_path(self.package, self.executable)), *self.arguments, "--ros-args"]
        if self.name:
            cmd += ["-r", f"__node:={self.name}"]
        for params_file in self.params_files:
            cmd += ["--params-file", str(params_file)]
        # Named after the node when it has a name: a plain `-p` is a `/**` rule, and rclpy lets a
        # file's section for the node beat `/**` whatever the order, so it would lose to the file.
        scope = f"{self.name}:" if self.name else ""
        for key, value in self.parameters.items():
            cmd += ["-p", f"{scope}{key}:={_param_literal(value)}"]
        return cmd

    def start(self) -> "NodeProcess":
        stdout = None
        if self.log_path is not None:
            self.log_path.parent.mkdir(parents=True, exist_ok=True)
            stdout = open(self.log_path, "wb")  # noqa: SIM115 - owned by the child for its life
        env, pass_fds = self.env, ()
        if self.gated:
            read_end, self.gate = os.pipe()
            self.waiting, waiting_end = os.pipe()
            env = {
                **(os.environ if env is None else env),
                START_GATE_ENV: f"{read_end},{waiting_end}",
            }
            pass_fds = (read_end, waiting_end)
        # A new session: Ctrl-C at the terminal reaches only the parent, which forwards it.
        try:
            self.process = subprocess.Popen(
                self.command(),
                env=env,
                stdout=stdout,
                stderr=subprocess.STDOUT if stdout else None,
                start_new_session=True,
                preexec_fn=_stop_with_parent,
                pass_fds=pass_fds,
            )
        finally:
            for fd in pass_fds:
                os.close(fd)
        return self

    def at_gate(self) -> bool:
        """Whether the child is done importing: waiting at its gate, through it, or gone (an
        ungated child always is)."""
        if self.waiting is not None and select.select([self.waiting], [], [], 0.0)[0]:
            os.close(self.waiting)  # its word, or EOF: either way no longer importing
            self.waiting = None
        return self.waiting is None

    def open_gate(self) -> None:
        """Lets a gated child join the graph (no-op for an ungated or already released one)."""
        self._release(b"1")

    def close_gate(self) -> None:
        """Tells a gated child still waiting to exit without joining the graph."""
        self._release(b"")

    def _release(self, data: bytes) -> None:
        if self.gate is None:
            return
        try:
            if data:
                os.write(self.gate, data)
        except BrokenPipeError:
            pass  # the child is gone already
        finally:
            os.close(self.gate)
            self.gate = None
            if self.waiting is not None:
                os.close(self.waiting)
                self.waiting = None

    def poll(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def stop(self, timeout: float = 10.0) -> int | None:
        """SIGINT (rclpy's clean shutdown), then SIGTERM, then SIGKILL, each with a bounded wait."""
        stop_all([self], timeout)
        return self.poll()


def stop_all(
    children: list[NodeProcess],
    timeout: float = 10.0,
    term_wait: float = 3.0,
    first: signal.Signals = signal.SIGINT,
) -> None:
    """Stop the children together: SIGINT to all, then SIGTERM, then SIGKILL to those still
    running, each step waiting at most its bound for all of them (not the sum over children):
    `timeout` for SIGINT, `term_wait` for SIGTERM. With `first=SIGTERM` the SIGINT step is
    skipped and SIGTERM gets `timeout` (a stop in a hurry: the simulator then waits for no
    acknowledgement)."""
    waiting = [child for child in children if child.gate is not None]
    for child in waiting:
        child.close_gate()  # one still waiting to start ends by itself, without a signal
    wait_all(waiting, GATE_CLOSE_WAIT)
    steps = [(signal.SIGINT, timeout), (signal.SIGTERM, term_wait), (signal.SIGKILL, 3.0)]
    if first == signal.SIGTERM:
        steps = [(signal.SIGTERM, timeout), (signal.SIGKILL, 3.0)]
    for sig, wait in steps:
        running = [
            c.process for c in children if c.process is not None and c.process.poll() is None
        ]
        if not running:
            return
        for process in running:
            try:
                process.send_signal(sig)
            except ProcessLookupError:
                pass
        wait_all(children, wait)


def wait_all(children: list[NodeProcess], timeout: float) -> bool:
    """Wait at most `timeout` seconds in all for every child to exit; True if all did."""
    deadline = time.monotonic() + timeout
    for child in children:
        if child.process is None:
            continue
        try:
            child.process.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            return False
    return True


def _stop_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux PR_SET_PDEATHSIG), so a parent
    killed with SIGKILL (a bringup, a test runner) leaves no node running. Elsewhere a no-op."""
    try:
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    except OSError:
        pass


def _param_literal(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_param_literal(v) for v in value) + "]"
    return str(value)


def wait_until(predicate, timeout: float, period: float = 0.05) -> bool:
    """Poll `predicate` until it is true or `timeout` seconds pass; returns its last value."""
    deadline = time.monotonic() + timeout
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(period)


def wait_for_start_gate() -> bool:
    """In a child started with NodeProcess(gated=True): wait, after the imports and before
    joining the ROS graph, until the parent opens the gate. False when it closed it instead (it
    found the domain taken, or it stopped or died): the child then ends without having been on
    the domain. True at once for a node started any other way (`ros2 run`).

    The bringup checks the domain for another graph (3 s of discovery) while its children
    import (1.5-4 s each), instead of one after the other (docs/bringup.md, "Start-up").
    """
    fds = os.environ.pop(START_GATE_ENV, None)
    if fds is None:
        return True
    gate, waiting = (int(fd) for fd in fds.split(","))
    try:
        os.write(waiting, b"w")
        os.close(waiting)
        return os.read(gate, 1) == b"1"
    except (KeyboardInterrupt, OSError):
        return False
    finally:
        try:
            os.close(gate)
        except OSError:
            pass


def exit_now(code: int = 0) -> None:
    """Ends the process after a clean shutdown without Python's interpreter finalization.

    The node has left the graph (its context is shut down) and closed what it wrote; tearing
    down every module and object then took 0.2-0.7 s under load, most of what stopping a graph
    after a node died cost (docs/bringup.md, "When a node is killed"). Only reached when no
    exception is propagating, so a real error still ends the process with its traceback.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
