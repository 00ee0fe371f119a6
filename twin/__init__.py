"""The engine-lubricator-ring-pack digital twin: scenarios, co-simulation master, MCAP, replay.

The twin couples ``Engine.fmu``, ``Lubricator.fmu`` and ``RingPack.fmu``
through fmpy; it never computes physics itself. Main entry points:

- :func:`twin.scenario.load_scenario` / :func:`twin.system.resolve`: the
  system as data, checked against the FMUs;
- :class:`twin.master.Master`: the fixed-step master (Gauss-Seidel or Jacobi);
- :class:`twin.recorder.McapRecorder`, :class:`twin.observers.MemoryObserver`:
  observers;
- :func:`twin.mcapio.read_run`, :func:`twin.mcapio.recover`, :mod:`twin.replay`,
  :mod:`twin.plots`: reading and showing runs;
- :mod:`twin.cli`: the ``twin`` command.
"""
__all__ = ["__version__"]

__version__ = "0.1.0"
