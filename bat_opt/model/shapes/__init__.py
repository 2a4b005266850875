"""The flying object's outline: the :class:`Shape` protocol and the registry of shapes.

Sec. III-B: a shape is convex, given in its body frame about the centre of mass, with its
boundary gamma(s) running counter-clockwise so that (22) gives the *inward* normal n: the bat
pushes the object along +n (docs/model.md, sec. 1). The contact configuration space (22)-(23)
is sampled by :meth:`Shape.contacts` for the discretised planner and parametrised on CasADi
symbols by :meth:`Shape.nlp_contact` for the NLPs.

A new shape is one module that defines a class implementing :class:`Shape` and decorates it
with :func:`register`, plus its import in the list at the end of this file; the problem schema,
both planners, the plots and the simulation take everything they need from the protocol.
"""

from bat_opt.model.shapes.base import SHAPES, Shape, ShapeError, register, shape_class
# the shapes: each registers itself on import
from bat_opt.model.shapes.ellipse import Circle, Ellipse
from bat_opt.model.shapes.polygon import Polygon
from bat_opt.model.shapes.capsule import Capsule

__all__ = ["Shape", "ShapeError", "SHAPES", "register", "shape_class", "Ellipse", "Circle", "Polygon", "Capsule"]
