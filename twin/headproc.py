"""The pipelined master's head: FMUs that run in a child process, one step or more ahead.

In the default system nothing flows back from the ring pack to the engine or
the lubricator. Those two (the *head*) can then be stepped in a second
process, on the second core, while the master's process steps the ring pack
(the *tail*) and the observers; their FMI calls, which cost about as much as
their models, leave the ring pack's critical path. The head sends the values
of each communication point in batches through a pipe; the tail consumes them
in order. The FMI calls each FMU receives are exactly those of a
single-process run, so the results are the same to the last bit (tested).

:func:`split` decides whether a system can be split: the head is the longest
prefix of ``run.order`` that no later FMU feeds and that holds the clock
(``run.crank_angle``, ``run.crank_speed``). The child ignores SIGINT and
SIGTERM (the master stops it through the pipe) and exits when the pipe closes,
also when the master's process is killed.
"""
from __future__ import annotations

import os
import signal
from typing import Sequence

from .clock import RunClock
from .errors import FMUError, ScenarioError
from .reaper import reap_later
from .scenario import VarRef
from .stage import Stage
from .system import System

__all__ = ["split", "HeadProcess", "head_main", "head_steps", "BATCH"]

#: Communication points sent to the master at once.
BATCH = 32


def split(system: System) -> tuple[list[str], list[str]] | None:
    """``(head, tail)`` instance names in ``run.order``, or None if the system cannot be pipelined."""
    run = system.scenario.run
    order = list(run.order)
    clock = {run.crank_angle.instance, run.crank_speed.instance}
    for k in range(len(order) - 1, 0, -1):
        head, tail = order[:k], order[k:]
        feeds_back = any(c.source is not None and c.source.instance in tail and c.target.instance in head
                         for c in system.connections)
        if not feeds_back and clock <= set(head):
            return head, tail
    return None


def _error(exc: BaseException) -> tuple:
    """A picklable description of an exception, rebuilt by :func:`_rebuild`."""
    if isinstance(exc, FMUError):
        return ("fmu", (exc.instance, exc.function, exc.status, exc.time, exc.messages))
    if isinstance(exc, ScenarioError):
        return ("scenario", str(exc))
    return ("other", f"{type(exc).__name__}: {exc}")


def _rebuild(kind: str, payload) -> BaseException:
    if kind == "fmu":
        return FMUError(*payload)
    if kind == "scenario":
        return ScenarioError(payload)
    return RuntimeError(f"in the head process: {payload}")


def head_steps(stage: Stage, clock: RunClock, values: dict):
    """Step ``stage`` (the head) from ``values`` to the end of the run; yield ``(n, values at t_n)`` after each step."""
    n = 0
    while not clock.done(n, values):
        t, h = clock.interval(n)
        new = {"load": clock.load(n, values)}
        stage.step(n, t, h, new, values)
        n += 1
        new["time"] = clock.t_ns(n) / 1e9
        values = new
        yield n, values


def head_main(conn, system: System, names: Sequence[str], wanted: dict[int, set[VarRef]], rounds: int,
              batch: int = BATCH) -> None:
    """Child-process main: initialise the head, report, then step and stream until done or the pipe closes."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    os.nice(10)                       # yield to the ring pack's process when both want a core
    stage = Stage(system, names, wanted)
    scenario = system.scenario
    try:
        try:
            stage.open()
            values, per_round = stage.initialise([{}] * rounds, {})
            clock = RunClock.start(scenario, values)
            conn.send(("init", per_round, values, stage.parameters(), stage.new_messages()))
        except Exception as exc:
            conn.send(("error", *_error(exc), stage.new_messages(), stage.dostep_s()))
            return
        if conn.recv() != "go":
            return
        out = []
        try:
            for _, new in head_steps(stage, clock, values):
                out.append((new, stage.new_messages()))
                if len(out) >= batch:
                    conn.send(("steps", out, stage.dostep_s()))
                    out = []
        except Exception as exc:
            conn.send(("steps", out, stage.dostep_s()))
            conn.send(("error", *_error(exc), stage.new_messages(), stage.dostep_s()))
            return
        conn.send(("steps", out, stage.dostep_s()))   # the last batch carries the final doStep times
        conn.send(("end",))
    except (BrokenPipeError, EOFError, OSError):
        pass          # the master is gone or stopped us: just free the FMUs
    finally:
        stage.close()
        conn.close()


class HeadProcess:
    """The master's end of a head process.

    Parameters
    ----------
    system, names, wanted, rounds
        As :func:`head_main` takes them (``rounds``: initialisation rounds, one per FMU of the system).
    """

    def __init__(self, system: System, names: Sequence[str], wanted: dict[int, set[VarRef]], rounds: int):
        import multiprocessing

        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=head_main, args=(child, system, list(names), wanted, rounds),
                                 name="twin-head", daemon=False)
        self._proc.start()
        child.close()
        self.names = list(names)
        self.dostep_s = {name: 0.0 for name in names}
        self._batch: list = []
        self._next = 0
        self._ended = False
        self.messages: list[tuple[str, list]] = []   # logged outside a step (initialisation, failure)

    def _recv(self):
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            code = self._proc.exitcode
            raise RuntimeError(f"the head process ({', '.join(self.names)}) ended without a word"
                               + (f" (exit status {code})" if code is not None else "")) from None

    def _raise(self, message) -> None:
        _, kind, payload, messages, dostep_s = message
        self.messages.extend(messages)
        self.dostep_s.update(dostep_s)
        self._ended = True
        raise _rebuild(kind, payload)

    def initial(self) -> tuple[list[dict], dict, dict]:
        """Wait for the head's initialisation: (what each round read, values after it, parameters)."""
        message = self._recv()
        if message[0] == "error":
            self._raise(message)
        _, per_round, values, parameters, messages = message
        self.messages.extend(messages)
        return per_round, values, parameters

    def go(self) -> None:
        """Let the head step."""
        self._conn.send("go")

    def next_step(self):
        """``(values, messages)`` of the next communication point, or None after the last one.

        Raises the head's error (FMUError, ScenarioError) at the point where it happened.
        """
        while self._next >= len(self._batch):
            if self._ended:
                return None
            message = self._recv()
            if message[0] == "steps":
                self._batch, self._next = message[1], 0
                self.dostep_s.update(message[2])
            elif message[0] == "end":
                self._ended = True
            else:
                self._raise(message)
        item = self._batch[self._next]
        self._next += 1
        return item

    def close(self) -> None:
        """Stop the head (if still stepping) and let it free its FMUs; never raises."""
        try:
            self._conn.close()
        except OSError:
            pass
        reap_later(self._proc, "twin-head-reaper")
