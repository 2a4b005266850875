"""The :class:`Shape` protocol and the registry of shapes (Sec. III-B, eqs. (22)-(23)).

Shapes are convex, in the body frame about the centre of mass, with the boundary gamma(s)
running counter-clockwise so that (22) gives the *inward* normal n: the bat pushes the object
along +n (docs/model.md, sec. 1).
"""

from __future__ import annotations

from typing import ClassVar, Protocol, runtime_checkable

from bat_opt.errors import BatOptError
from bat_opt.model.constants import MAX_SIZE
from bat_opt.schema import Key


class ShapeError(BatOptError, ValueError):
    """A shape's parameters are invalid: ``key`` names the parameter, the message says why."""

    def __init__(self, key: str, why: str):
        super().__init__(why)
        self.key, self.why = key, why


@runtime_checkable
class Shape(Protocol):
    """What the planners, the verification, the simulation and the plots need of a shape.

    Class attributes
    ----------------
    kind : str
        The name of the shape in a problem file (``[object] shape = "..."``).
    keys : dict[str, bat_opt.schema.Key]
        The problem-file keys of its parameters (in ``[object]``), each declared with
        :func:`size_key`; :meth:`from_keys` receives them as keyword arguments, in SI units.
    sampling : str
        The ``[planner]`` setting that sets the density of its contact samples: ``"samples"``
        (smooth boundaries) or ``"vertex_normals"`` (normals per vertex).
    extrusion : str
        The three-dimensional body the outline stands for, for air drag: ``"sphere"`` (a ball of
        the outline's radius) or ``"plate"`` (a thin plate flying edge-on in its own plane).
    orientation_observable : bool
        Whether a camera can measure its rotation (False for a disc).
    """

    kind: ClassVar[str]
    keys: ClassVar[dict[str, Key]]
    sampling: ClassVar[str]
    extrusion: ClassVar[str]
    orientation_observable: ClassVar[bool]

    @classmethod
    def from_keys(cls, **values) -> "Shape":
        """The shape from its problem-file keys; raises :class:`ShapeError` naming the key."""

    @property
    def bounding_radius(self) -> float:
        """Largest distance of the boundary from the centre of mass [m]."""

    @property
    def area(self) -> float:
        """Area of the outline [m^2]."""

    @property
    def perimeter(self) -> float:
        """Length of the outline [m]."""

    def parameters(self) -> dict:
        """The problem-file keys and values that rebuild this shape (for JSON and messages)."""

    def contacts(self, angle, samples: int, vertex_normals: int):
        """Contact offsets r_o = R gamma and inward unit normals n = R n_b in the world frame.

        Parameters
        ----------
        angle : array_like
            Body rotation(s) phi [rad], any shape.
        samples, vertex_normals : int
            The planner's sampling settings; a shape uses the one its ``sampling`` names.

        Returns
        -------
        rx, ry, nx, ny, s : ndarray
            Each of shape ``angle.shape + (K,)``: offsets [m], normals, and the contact
            parameter s (what :meth:`contact_group` and :meth:`nlp_choice` read). Normals with
            n_x <= 0 may be included; the planner removes them.
        """

    def support(self, angle, nx, ny):
        """World offset (rx, ry) [m] of the boundary point a bat with inward normal (nx, ny)
        touches: the point extreme along -n."""

    def outline(self, n: int = 200):
        """Closed outline in the body frame, an (N, 2) array [m], for plots."""

    def contact_group(self, s):
        """The discrete contact choice of each contact parameter s (an int array): contacts of
        different groups cannot be joined by a smooth NLP (a polygon's vertices)."""

    def nlp_choice(self, s: float):
        """For a start at contact parameter ``s``: ((p1, p2), (s_lo, s_hi), s0), the two numbers
        of :meth:`nlp_contact`, the bounds of the NLP's contact variable and its start."""

    @staticmethod
    def nlp_contact(s, p1, p2):
        """Body-frame contact point and inward unit normal (gx, gy, nbx, nby) at the NLP's
        contact variable ``s`` with parameters (p1, p2); numpy or CasADi."""


def size_key(kind: str, help: str, example) -> Key:
    """A shape parameter's key: a length, or lengths (``kind`` "float", "vec2" or "vertices")
    [m], every number at most MAX_SIZE in magnitude (the shape's :meth:`Shape.from_keys` checks
    the rest: positive, convex...); ``example`` is the value the problem-file reference shows."""
    return Key(kind, help, unit="m", limit=MAX_SIZE, magnitude=True, why="(a larger object is not batted)",
               example=example)


#: kind -> shape class, in registration order
SHAPES: dict[str, type] = {}


def register(cls: type) -> type:
    """Class decorator: make a shape available to problem files under ``cls.kind``."""
    for attr in ("kind", "keys", "sampling", "extrusion", "orientation_observable"):
        if not hasattr(cls, attr):
            raise TypeError(f"shape {cls.__name__} has no class attribute {attr!r}")
    if cls.kind in SHAPES:
        raise ValueError(f"shape kind {cls.kind!r} is already registered ({SHAPES[cls.kind].__name__})")
    SHAPES[cls.kind] = cls
    return cls


def shape_class(kind: str) -> type:
    """The registered shape class of ``kind`` (a problem file's ``[object] shape``); raises
    ShapeError (a ValueError) listing the known kinds."""
    try:
        return SHAPES[kind]
    except KeyError:
        raise ShapeError("shape", f"shape {kind!r}: expected one of {', '.join(SHAPES)}") from None
