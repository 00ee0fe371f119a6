"""Ring running-face profiles f(x) (physics.md §2).

The film is ``h(x) = h0 + f(x)`` with ``f >= 0`` and ``min f = 0``; ``x`` runs
from the ring's top edge (0) to its bottom edge (``width`` = l0).

Two profile kinds:

* :class:`BarrelProfile` -- circular arc ``f = r - sqrt(r² - d²)`` (default) or
  its parabolic approximation ``f = d²/(2r)``, ``d = x - xh0*width``.
* :class:`TabulatedProfile` -- a measured profile, linearly interpolated.

The compiled core does not see these objects: it calls :func:`profile_height`
and :func:`profile_slope` with the flat tuple from ``kernel_args()``
``(kind, width, radius, xh0, tx, tf)``, kind 0 = circular, 1 = parabolic,
2 = table.  Outside ``[0, width]`` a barrel continues its formula and a table
holds its end values (slope 0), like ``numpy.interp``.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np

from ringpack._jit import njit
from ringpack.errors import InputError, check_finite
from ringpack.filelimits import MAX_PROFILE_BYTES, read_text

__all__ = ["BarrelProfile", "TabulatedProfile", "profile_height", "profile_slope",
           "KIND_CIRCULAR", "KIND_PARABOLIC", "KIND_TABLE", "SHAPES"]

KIND_CIRCULAR = 0
KIND_PARABOLIC = 1
KIND_TABLE = 2
SHAPES = {"circular": KIND_CIRCULAR, "parabolic": KIND_PARABOLIC}
_DUMMY = np.zeros(1)


@dataclass(frozen=True)
class BarrelProfile:
    """Barrel-shaped running face with its minimum at ``x = xh0*width``.

    Parameters
    ----------
    width : float
        Axial width of the running face l0. [m]
    radius : float
        Radius of curvature r of the barrel. [m]
    xh0 : float
        Position of the minimum as a fraction of the width, 0.5 symmetric. [-]
    shape : str
        ``"circular"`` (exact arc, default) or ``"parabolic"`` (approximation).

    Notes
    -----
    .. math:: f = r - \\sqrt{r^2 - d^2} = \\frac{d^2}{r + \\sqrt{r^2 - d^2}}
              \\ \\text{(circular)}, \\qquad f = \\frac{d^2}{2r}\\ \\text{(parabolic)},
              \\qquad d = x - X_{h0} l_0

    The circular form is evaluated in its cancellation-free second form.

    References
    ----------
    H. T. Overgaard, PhD thesis, DTU (2018), §1.9.
    """

    width: float
    radius: float
    xh0: float = 0.5
    shape: str = "circular"

    def __post_init__(self):
        width = check_finite("profile width", self.width, "m")
        radius = check_finite("profile radius", self.radius, "m")
        xh0 = check_finite("profile xh0", self.xh0)
        if width <= 0.0:
            raise InputError(f"profile width must be > 0 m, got {width!r} m")
        if not 0.0 <= xh0 <= 1.0:
            raise InputError(f"profile xh0 must be in [0, 1], got {xh0!r}")
        reach = max(xh0, 1.0 - xh0) * width
        if radius < 0.5 * width or radius <= reach:
            raise InputError(
                f"profile radius must be >= width/2 and > max(xh0, 1-xh0)*width = {reach!r} m "
                f"(width {width!r} m, xh0 {xh0!r}), got radius {radius!r} m"
            )
        if self.shape not in SHAPES:
            raise InputError(f"profile shape must be one of {sorted(SHAPES)}, got {self.shape!r}")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "xh0", xh0)

    def f(self, x):
        """Profile height above the minimum. [m]

        Parameters
        ----------
        x : float or array_like
            Position from the top edge. [m]
        """
        d = np.asarray(x, dtype=float) - self.xh0 * self.width
        if self.shape == "parabolic":
            return d * d / (2.0 * self.radius)
        root = np.sqrt(np.maximum(self.radius * self.radius - d * d, 0.0))
        return d * d / (self.radius + root)

    def kernel_args(self):
        """``(kind, width, radius, xh0, tx, tf)`` for :func:`profile_height`."""
        return (SHAPES[self.shape], self.width, self.radius, self.xh0, _DUMMY, _DUMMY)


@dataclass(frozen=True, init=False, eq=False)
class TabulatedProfile:
    """Measured running face, linearly interpolated between nodes.

    Parameters
    ----------
    x : array_like
        Node positions from the top edge, strictly increasing, ``x[0] = 0``;
        the width is ``x[-1]``. [m]
    f : array_like
        Heights at the nodes; stored shifted so that their minimum is 0. [m]

    Notes
    -----
    The nodes are kept as read-only arrays ``x_nodes`` and ``f_nodes`` (the name
    ``f`` is the evaluation method, as for :class:`BarrelProfile`).  Equality
    is identity (arrays do not compare as booleans).
    """

    x_nodes: np.ndarray
    f_nodes: np.ndarray

    def __init__(self, x, f):
        try:
            xs = np.array(x, dtype=float).ravel()
            fs = np.array(f, dtype=float).ravel()
        except (TypeError, ValueError):
            raise InputError("tabulated profile x and f must be numeric arrays") from None
        if xs.size < 2 or xs.size != fs.size:
            raise InputError(f"tabulated profile needs >= 2 (x, f) pairs of equal length, "
                             f"got {xs.size} x and {fs.size} f values")
        if not (np.all(np.isfinite(xs)) and np.all(np.isfinite(fs))):
            raise InputError("tabulated profile x and f must be finite")
        steps = np.diff(xs)
        if np.any(steps <= 0.0):
            i = int(np.argmax(steps <= 0.0))
            raise InputError(f"tabulated profile x must be strictly increasing, "
                             f"got x[{i}] = {xs[i]!r} m, x[{i + 1}] = {xs[i + 1]!r} m")
        if xs[0] != 0.0:
            raise InputError(f"tabulated profile x must start at 0 (the top edge), got x[0] = {xs[0]!r} m")
        fs = fs - fs.min()
        xs.setflags(write=False)
        fs.setflags(write=False)
        object.__setattr__(self, "x_nodes", xs)
        object.__setattr__(self, "f_nodes", fs)

    def __reduce__(self):
        # re-validate (and make the arrays read-only again) when unpickled
        return (TabulatedProfile, (self.x_nodes, self.f_nodes))

    @classmethod
    def from_file(cls, path):
        """Read a two-column text/CSV file: x [mm], height [µm]; ``#`` starts a comment.

        Parameters
        ----------
        path : str or os.PathLike
            File to read. Columns may be separated by commas, semicolons or blanks.

        Raises
        ------
        InputError
            Missing/unreadable file or a bad line; the message names the file
            (and the line).
        """
        name = os.fspath(path)
        try:
            lines = read_text(name, MAX_PROFILE_BYTES).splitlines()
        except OSError as exc:
            raise InputError(f"profile file {name!r} cannot be read: {exc.strerror or exc}") from None
        except ValueError as exc:
            raise InputError(f"profile file {name!r} cannot be read: {exc}") from None
        xs, fs = [], []
        for number, line in enumerate(lines, start=1):
            text = line.split("#", 1)[0].replace(",", " ").replace(";", " ").split()
            if not text:
                continue
            try:
                if len(text) != 2:
                    raise ValueError
                x_mm, f_um = float(text[0]), float(text[1])
            except ValueError:
                raise InputError(f"profile file {name!r} line {number}: expected two numbers "
                                 f"'x_mm height_um', got {line.strip()!r}") from None
            xs.append(x_mm * 1e-3)
            fs.append(f_um * 1e-6)
        try:
            return cls(xs, fs)
        except InputError as exc:
            raise InputError(f"profile file {name!r}: {exc}") from None

    @property
    def width(self) -> float:
        """Axial width of the running face l0 = x[-1]. [m]"""
        return float(self.x_nodes[-1])

    @property
    def xh0(self) -> float:
        """Position of the (first) minimum as a fraction of the width. [-]"""
        return float(self.x_nodes[int(np.argmin(self.f_nodes))]) / self.width

    def f(self, x):
        """Profile height above the minimum, linear interpolation. [m]"""
        return np.interp(np.asarray(x, dtype=float), self.x_nodes, self.f_nodes)

    def kernel_args(self):
        """``(kind, width, radius, xh0, tx, tf)`` for :func:`profile_height` (radius 0)."""
        return (KIND_TABLE, self.width, 0.0, self.xh0, self.x_nodes, self.f_nodes)


@njit
def _segment(x, tx):
    """Index i of the table segment [tx[i], tx[i+1]] used for x (clipped)."""
    i = np.searchsorted(tx, x, side="right") - 1
    if i < 0:
        i = 0
    if i > tx.size - 2:
        i = tx.size - 2
    return i


@njit(inline="always")
def profile_height(x, kind, width, radius, xh0, tx, tf):
    """Profile height f(x) at one point, for compiled code. [m]

    Parameters
    ----------
    x : float
        Position from the top edge. [m]
    kind : int
        0 circular barrel, 1 parabolic barrel, 2 table.
    width, radius, xh0 : float
        Barrel width [m], radius [m] and minimum position [-] (radius unused for tables).
    tx, tf : ndarray
        Table nodes [m] and heights [m] (dummies for barrels).
    """
    if kind == 2:
        if x <= tx[0]:
            return tf[0]
        if x >= tx[tx.size - 1]:
            return tf[tf.size - 1]
        i = _segment(x, tx)
        w = (x - tx[i]) / (tx[i + 1] - tx[i])
        return tf[i] + w * (tf[i + 1] - tf[i])
    d = x - xh0 * width
    if kind == 1:
        return d * d / (2.0 * radius)
    return d * d / (radius + math.sqrt(max(radius * radius - d * d, 0.0)))


@njit
def profile_slope(x, kind, width, radius, xh0, tx, tf):
    """Profile slope df/dx at one point, for compiled code. [-]

    Same arguments as :func:`profile_height`.  For a table the slope is that of
    the segment containing x (the right-hand one at a node, the last one at the
    end node) and 0 outside the table.  For a circular barrel the slope is
    ``d / sqrt(r² - d²)``, undefined where ``|d| >= r`` (outside the face;
    validation keeps ``|d| < r`` on ``[0, width]``).
    """
    if kind == 2:
        if x < tx[0] or x > tx[tx.size - 1]:
            return 0.0
        i = _segment(x, tx)
        return (tf[i + 1] - tf[i]) / (tx[i + 1] - tx[i])
    d = x - xh0 * width
    if kind == 1:
        return d / radius
    return d / math.sqrt(radius * radius - d * d)
