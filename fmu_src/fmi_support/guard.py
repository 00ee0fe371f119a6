"""Turn an exception into one log line for the FMU logger.

Errors the project raises on purpose (``ringpack.errors``, ``enginemodel``,
``ValueError`` from the slave's own checks) already name the quantity, its
value and the place; they are shown as ``Type: message``.  Anything else is a
bug: its message is followed by the innermost frames of the traceback so that
the log alone locates it.
"""
from __future__ import annotations

import traceback

__all__ = ["describe_exception"]

_OWN_PACKAGES = ("ringpack", "enginemodel", "fmi_support")
_FRAMES = 3


def describe_exception(exc: BaseException) -> str:
    """One-line description of ``exc``; with traceback frames if it is unexpected.

    Parameters
    ----------
    exc : BaseException
        The exception caught in an FMI callback.
    """
    name = type(exc).__name__
    text = f"{name}: {exc}" if str(exc) else name
    module = type(exc).__module__ or ""
    expected = module.split(".")[0] in _OWN_PACKAGES or type(exc) is ValueError
    if expected:
        return text
    frames = traceback.extract_tb(exc.__traceback__)[-_FRAMES:]
    where = "; ".join(f"{f.filename.rsplit('/', 1)[-1]}:{f.lineno} in {f.name}" for f in frames)
    return f"{text} (at {where})" if where else text
