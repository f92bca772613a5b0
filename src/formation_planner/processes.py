"""Supervised child processes: start, restart with back-off, log, stop in order (pure: no ROS import).

``formation-lab`` and ``formation-demo`` run the stack's nodes as child processes of one supervisor.
Each child is described by a :class:`ChildSpec` (its command, its restart policy, when it stops) and
runs in its own session (process group), with its output appended to its own log file
``<log_dir>/<name>.log``. :meth:`ProcessSupervisor.poll` (called periodically by the owner's main
loop) notices a child that exited and, as its :class:`RestartPolicy` says, starts it again after a
back-off that doubles with every quick failure (``initial_backoff_s``, ``multiplier``,
``max_backoff_s``; reset once a child has run ``reset_after_s``); every start, exit, restart and
give-up is an event line (the owner's log, ``<log_dir>/supervisor.log``, and the ``on_event``
callback). :meth:`ProcessSupervisor.stop_all` stops the children stage by stage (``stop_stage``,
lowest first: the planner before the drivers, the recorder last), each with SIGINT (the nodes' own
clean shutdown: the planner's stop plan, the drivers' zero command) and SIGKILL for what is left after
``grace`` seconds.

A child dies with its supervisor (Linux: the parent-death signal SIGTERM, set by ``setpriv`` when
installed, else in the child before ``exec``), so a killed launcher or test runner leaves no node
running. The signal is tied to the thread that started the child: call :meth:`start_all` and
:meth:`poll` from one long-lived thread (the main one).

Entry points
------------
:class:`ChildSpec`, :class:`RestartPolicy`
    What to run and when to restart it.
:class:`ProcessSupervisor`
    ``start_all``, ``poll``, ``stop_all``, ``kill`` (tests), and the state of each child
    (:class:`ChildState`).
:func:`exit_text`
    ``"exit 1"``, ``"killed by SIGKILL"``: an exit status for people.
"""

from __future__ import annotations

import contextlib
import ctypes
import datetime
import os
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import IO

from .exceptions import FormationError


class RestartMode(str, Enum):
    """When a child that exited is started again."""

    ON_FAILURE = "on_failure"  # a non-zero exit or a signal (not the fatal exit codes)
    ALWAYS = "always"  # any exit, a clean one included (not the fatal exit codes)
    NEVER = "never"


@dataclass(frozen=True)
class RestartPolicy:
    """Restart with exponential back-off.

    Attributes
    ----------
    mode : RestartMode
    initial_backoff_s : float
        Delay before the first restart after a quick failure, s.
    multiplier : float
        Each further quick failure multiplies the delay by this.
    max_backoff_s : float
        Longest delay, s.
    reset_after_s : float
        A child that ran at least this long before exiting restarts after ``initial_backoff_s`` again
        (its failures are not "in a row"), s.
    max_restarts : int
        Restarts in a row after which the supervisor gives up (0: never gives up).
    fatal_exit_codes : tuple of int
        Exit codes that are never restarted: the stack's scripts exit 2 for bad parameters or files,
        which a restart cannot mend.
    """

    mode: RestartMode = RestartMode.ON_FAILURE
    initial_backoff_s: float = field(default=1.0, metadata={"gt": 0.0, "le": 600.0})
    multiplier: float = field(default=2.0, metadata={"ge": 1.0, "le": 10.0})
    max_backoff_s: float = field(default=30.0, metadata={"gt": 0.0, "le": 3600.0})
    reset_after_s: float = field(default=30.0, metadata={"ge": 0.0})
    max_restarts: int = field(default=0, metadata={"ge": 0})
    fatal_exit_codes: tuple[int, ...] = (2,)

    def validate(self, where: str) -> None:
        if self.max_backoff_s < self.initial_backoff_s:
            raise FormationError(
                f"{where}: max_backoff_s ({self.max_backoff_s:g} s) must be >= initial_backoff_s "
                f"({self.initial_backoff_s:g} s)"
            )

    def should_restart(self, returncode: int) -> bool:
        """Whether a child that exited with ``returncode`` (negative: killed by that signal) restarts."""
        if self.mode is RestartMode.NEVER or returncode in self.fatal_exit_codes:
            return False
        return self.mode is RestartMode.ALWAYS or returncode != 0

    def delay(self, in_a_row: int) -> float:
        """Back-off before restart number ``in_a_row`` (1 for the first after a run), s."""
        return float(
            min(self.max_backoff_s, self.initial_backoff_s * self.multiplier ** max(0, in_a_row - 1))
        )


@dataclass(frozen=True)
class ChildSpec:
    """One supervised child process.

    Attributes
    ----------
    name : str
        Its name in events and its log file name (letters, digits, ``_``, ``-``, ``.``).
    command : sequence of str, or callable ``start number -> sequence of str``
        The argument vector; a callable gets 1 for the first start, 2 for the first restart... (e.g. a
        recorder that writes a new file after a restart).
    env : mapping, optional
        Variables added to the supervisor's environment for this child.
    restart : RestartPolicy
    required : bool
        When the supervisor gives up on a required child (a fatal exit code, too many restarts, or a
        clean exit of a child that is not restarted), :attr:`ProcessSupervisor.failed` names it: the
        owner then stops everything.
    stop_stage : int
        :meth:`ProcessSupervisor.stop_all` stops lower stages first.
    """

    name: str
    command: Sequence[str] | Callable[[int], Sequence[str]]
    env: Mapping[str, str] | None = None
    restart: RestartPolicy = field(default_factory=RestartPolicy)
    required: bool = True
    stop_stage: int = 0

    def argv(self, start: int) -> list[str]:
        cmd = self.command(start) if callable(self.command) else self.command
        return [str(c) for c in cmd]


@dataclass
class ChildState:
    """What the supervisor knows about one child."""

    spec: ChildSpec
    proc: subprocess.Popen[bytes] | None = None
    starts: int = 0
    in_a_row: int = 0  # restarts since the last run longer than reset_after_s
    started_at: float = 0.0
    restart_at: float | None = None  # a restart is due at this time (monotonic)
    last_exit: int | None = None
    gave_up: str | None = None  # why it is not restarted
    exits: list[int] = field(default_factory=list)

    @property
    def running(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc is not None else None


def exit_text(returncode: int | None) -> str:
    """An exit status for people: ``exit 0``, ``exit 1``, ``killed by SIGKILL``, ``running``."""
    if returncode is None:
        return "running"
    if returncode < 0:
        try:
            return f"killed by {signal.Signals(-returncode).name}"
        except ValueError:
            return f"killed by signal {-returncode}"
    return f"exit {returncode}"


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    with contextlib.suppress(Exception):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _pdeathsig_prefix() -> list[str]:
    """``setpriv --pdeathsig TERM --`` (util-linux) when available on Linux, else []."""
    if not sys.platform.startswith("linux"):
        return []
    exe = shutil.which("setpriv")
    return [exe, "--pdeathsig", "TERM", "--"] if exe else []


class ProcessSupervisor:
    """Starts, watches, restarts and stops child processes (see the module docstring).

    Parameters
    ----------
    log_dir : path
        Where each child's log ``<name>.log`` and the event log ``supervisor.log`` go (created).
    env : mapping, optional
        Environment of every child (default: this process's).
    cwd : path, optional
        Working directory of every child.
    on_event : callable ``str -> None``, optional
        Called with every event line (start, exit, restart, give-up, stop) besides the event log.
    clock : callable
        Monotonic time, s (tests may pass their own).

    Raises
    ------
    FormationError
        When ``log_dir`` cannot be created or written, or two children share a name.
    """

    def __init__(
        self,
        log_dir: str | Path,
        env: Mapping[str, str] | None = None,
        cwd: str | Path | None = None,
        on_event: Callable[[str], None] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.log_dir = Path(log_dir)
        try:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            self._event_log: IO[str] | None = (self.log_dir / "supervisor.log").open("a", buffering=1)
        except OSError as ex:
            raise FormationError(f"cannot write logs in {self.log_dir}: {ex.strerror or ex}") from None
        self.env = dict(os.environ if env is None else env)
        self.cwd = None if cwd is None else str(cwd)
        self.on_event = on_event
        self.clock = clock
        self.children: dict[str, ChildState] = {}
        self.stopping = False
        self._stopped_logged = False
        self._prefix = _pdeathsig_prefix()

    # -- events ---------------------------------------------------------------------------------------

    def event(self, text: str) -> None:
        """Record an event line (time-stamped in the event log)."""
        stamp = datetime.datetime.now().isoformat(timespec="milliseconds")
        if self._event_log is not None:
            with contextlib.suppress(OSError, ValueError):
                self._event_log.write(f"{stamp} {text}\n")
        if self.on_event is not None:
            self.on_event(text)

    def log_path(self, name: str) -> Path:
        return self.log_dir / f"{name}.log"

    # -- starting -------------------------------------------------------------------------------------

    def add(self, spec: ChildSpec) -> ChildState:
        if spec.name in self.children:
            raise FormationError(f"two children named {spec.name!r}")
        if not spec.name or any(not (c.isalnum() or c in "_-.") for c in spec.name):
            raise FormationError(f"child name {spec.name!r}: letters, digits, '_', '-' and '.' only")
        st = ChildState(spec)
        self.children[spec.name] = st
        return st

    def start_all(self, specs: Sequence[ChildSpec]) -> None:
        """Add and start every child, in order."""
        for spec in specs:
            self._start(self.add(spec))

    def _start(self, st: ChildState) -> None:
        spec = st.spec
        st.starts += 1
        argv = spec.argv(st.starts)
        env = {**self.env, **(spec.env or {})}
        if not argv or shutil.which(argv[0], path=env.get("PATH")) is None:
            st.proc = None
            st.gave_up = f"cannot start {argv[0] if argv else '(empty command)'}: no such program"
            self.event(f"{spec.name}: {st.gave_up}")
            return
        with self.log_path(spec.name).open("ab") as log:
            stamp = datetime.datetime.now().isoformat(timespec="milliseconds")
            log.write(f"\n=== {stamp} start {st.starts} of {spec.name}: {' '.join(argv)}\n".encode())
            log.flush()
            try:
                st.proc = subprocess.Popen(
                    [*self._prefix, *argv],
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    stdin=subprocess.DEVNULL,
                    env=env,
                    cwd=self.cwd,
                    start_new_session=True,
                    preexec_fn=None if self._prefix else _die_with_parent,
                )
            except OSError as ex:
                st.proc = None
                st.gave_up = f"cannot start {argv[0]}: {ex.strerror or ex}"
                self.event(f"{spec.name}: {st.gave_up}")
                return
        st.started_at = self.clock()
        st.restart_at = None
        self.event(f"{spec.name}: started (pid {st.proc.pid}, start {st.starts})")

    # -- watching -------------------------------------------------------------------------------------

    def poll(self) -> list[str]:
        """Notice exits, schedule and start restarts; returns the names of children that exited now."""
        exited = []
        now = self.clock()
        for st in self.children.values():
            if st.proc is not None and st.restart_at is None and st.gave_up is None:
                rc = st.proc.poll()
                if rc is None:
                    continue
                exited.append(st.spec.name)
                self._on_exit(st, rc, now)
            elif st.restart_at is not None and now >= st.restart_at and not self.stopping:
                self.event(
                    f"{st.spec.name}: restarting (restart {st.starts} after {exit_text(st.last_exit)})"
                )
                self._start(st)
        return exited

    def _on_exit(self, st: ChildState, rc: int, now: float) -> None:
        spec = st.spec
        st.last_exit = rc
        st.exits.append(rc)
        ran = now - st.started_at
        if self.stopping:
            return
        pol = spec.restart
        if not pol.should_restart(rc):
            why = (
                "a fatal exit code: check its parameters and files"
                if rc in pol.fatal_exit_codes
                else "not restarted (restart policy)"
            )
            st.gave_up = f"{exit_text(rc)} after {ran:.1f} s, {why}"
            self.event(f"{spec.name}: {st.gave_up}; see {self.log_path(spec.name)}")
            return
        st.in_a_row = 1 if ran >= pol.reset_after_s else st.in_a_row + 1
        if pol.max_restarts and st.in_a_row > pol.max_restarts:
            st.gave_up = f"{exit_text(rc)}; gave up after {pol.max_restarts} restarts in a row"
            self.event(f"{spec.name}: {st.gave_up}; see {self.log_path(spec.name)}")
            return
        delay = pol.delay(st.in_a_row)
        st.restart_at = now + delay
        self.event(
            f"{spec.name}: {exit_text(rc)} after {ran:.1f} s; restarting in {delay:g} s "
            f"(restart {st.in_a_row} in a row)"
        )

    @property
    def failed(self) -> list[str]:
        """Required children the supervisor gave up on (the owner should stop everything)."""
        return [n for n, st in self.children.items() if st.spec.required and st.gave_up is not None]

    def running(self) -> list[str]:
        return [n for n, st in self.children.items() if st.running]

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one child's process group (tests, and ``formation-lab`` never itself)."""
        st = self.children[name]
        if st.proc is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(st.proc.pid, sig)

    # -- stopping -------------------------------------------------------------------------------------

    def stop_all(self, grace: float = 5.0) -> dict[str, int | None]:
        """Stop every child, stage by stage (SIGINT, SIGKILL after ``grace`` s per stage); no restart
        happens once this is called. Returns each child's last exit status; calling it again returns
        the same."""
        self.stopping = True
        for stage in sorted({st.spec.stop_stage for st in self.children.values()}):
            group = [st for st in self.children.values() if st.spec.stop_stage == stage and st.running]
            for st in group:
                self.kill(st.spec.name, signal.SIGINT)
            end = self.clock() + grace
            for st in group:
                assert st.proc is not None
                with contextlib.suppress(subprocess.TimeoutExpired):
                    st.proc.wait(timeout=max(0.0, end - self.clock()))
            for st in group:
                assert st.proc is not None
                if st.proc.poll() is None:
                    self.event(f"{st.spec.name}: still running {grace:g} s after SIGINT: SIGKILL")
                self.kill(st.spec.name, signal.SIGKILL)  # the group too, in case the child forked
                with contextlib.suppress(subprocess.TimeoutExpired):
                    st.proc.wait(timeout=5.0)
        for st in self.children.values():
            if st.proc is not None:
                self.kill(st.spec.name, signal.SIGKILL)  # any group member left (a child's own children)
        codes = {n: (st.proc.poll() if st.proc is not None else None) for n, st in self.children.items()}
        if not self._stopped_logged:
            self._stopped_logged = True
            self.event("stopped: " + ", ".join(f"{n} {exit_text(c)}" for n, c in codes.items()))
        return codes

    def close(self) -> None:
        """Stop everything (if not done) and close the event log."""
        self.stop_all()
        if self._event_log is not None:
            with contextlib.suppress(OSError):
                self._event_log.close()
            self._event_log = None
