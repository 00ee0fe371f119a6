"""The engine-lubricator-ring-pack digital twin: scenarios, co-simulation master, MCAP, replay.

The twin couples ``Engine.fmu``, ``Lubricator.fmu`` and ``RingPack.fmu``
through fmpy; it never computes physics itself. Main entry points:

- :func:`twin.scenario.load_scenario` / :func:`twin.system.resolve`: the
  system as data, checked against the FMUs;
- :class:`twin.master.Master`: the fixed-step master (Gauss-Seidel or Jacobi);
- :class:`twin.recorder.McapRecorder`, :class:`twin.observers.MemoryObserver`:
  observers;
- :func:`twin.replay.replay_file` (one pass over a recording: :func:`twin.mcapio.scan`,
  :mod:`twin.replaypass`, :mod:`twin.plotdata`, :mod:`twin.plots`), :func:`twin.mcapio.recover`,
  :func:`twin.mcapio.read_run` (every message held: tests, small files): reading and showing runs;
- :mod:`twin.cli`: the ``twin`` command.
"""
__all__ = ["__version__"]

__version__ = "0.1.0"
