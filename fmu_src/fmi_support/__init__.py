"""Support shared by the project's pythonfmu slaves (RingPack, Engine, Lubricator).

Modules
-------
units      unit table and ``<UnitDefinitions>``
interface  the interface listing (:class:`Variable`), listed once per FMU
xmldesc    completes pythonfmu's modelDescription (units, ranges, ModelStructure, GUID)
slave      :class:`SupportSlave`, the guarded base class of the slaves
state      FMU state with the solver's full state, and its serialization
substep    sub-stepping of a communication step
guard      exception -> one log line
embed      finding numpy & co. in non-Python hosts (imported before numpy)

This package must not import numpy at import time: :mod:`fmi_support.embed`
runs before numpy is importable in non-Python hosts.
"""
