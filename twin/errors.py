"""Typed errors of the twin.

The twin never prints on failure: it raises one of these and the CLI turns it
into a one-line message and an exit status.
"""
from __future__ import annotations

__all__ = ["ScenarioError", "FMUError", "RecordingError"]


class ScenarioError(ValueError):
    """A scenario file is missing, malformed, or does not fit the built FMUs.

    (A ``ValueError`` like the solver's ``ModelFileError``; the twin does not
    import the solver package, so that the FMUs run their own bundled copy.)

    The message names the file and the key (``run.step_deg``,
    ``connection[3].to``, ...) and, where there is one, the allowed range.
    """


class FMUError(RuntimeError):
    """An FMU call failed during a run.

    Attributes
    ----------
    instance : str
        Instance name of the FMU in the scenario (``RingPack``).
    function : str
        The FMI function that failed (``fmi2DoStep``).
    status : str
        FMI status name (``error``, ``discard``, ``fatal``).
    time : float
        Communication point at the start of the failed call. [s]
    messages : tuple of str
        The messages the FMU logged for the failed call, oldest first.
    """

    def __init__(self, instance: str, function: str, status: str, time: float,
                 messages: tuple[str, ...] = ()):
        self.instance = instance
        self.function = function
        self.status = status
        self.time = float(time)
        self.messages = tuple(messages)
        told = "; ".join(messages) if messages else "no message logged by the FMU"
        super().__init__(f"{instance}: {function} returned {status} at t = {self.time:.9g} s: {told}")


class RecordingError(ValueError):
    """An MCAP file cannot be read (not MCAP, or nothing readable in it)."""
