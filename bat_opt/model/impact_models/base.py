"""The impact's two strategies and their registries: the inverse mass at the contact (the
problem's ``[model] impact``) and the contact law (frictionless, or Coulomb friction when
``task.friction`` > 0).

An **impact model** gives the inverse mass at the contact, on numpy batches and on CasADi
symbols alike (bat_opt.model.backend): ``nWn`` is n^T W n [1/kg], the object's own part
n^T (I/m_o + r_perp r_perp^T / sigma_o) n (computed by :func:`bat_opt.model.impact.nWn_arm`)
plus the bat's, and, if the model has tangential terms, ``arm_K`` is
(K_nn, K_nt, K_tt) [1/kg] in the contact frame (n, t = n_perp), which Coulomb friction needs; a
model without them (``arm_K = None``) is frictionless only.

A **contact law** says what the impulse is made of: ``frictionless`` is the paper's (8) along n;
``coulomb`` is the frictional impact of bat_opt.model.friction, one closed-form case per impact
mode. ``nlp_modes`` lists the cases an NLP is solved in (an index into
bat_opt.model.friction.NLP_MODES, -1: the frictionless impulse), ``frictional`` whether the law
has a tangential impulse (and so needs an impact model with ``arm_K``), ``brakes`` whether the
follow-through check (``planner.brake``), which takes a normal impulse only, is available.

The planners' layers register what they do per law under the law's name (the discretised
candidates' families in bat_opt.candidates, the NLP task in formulations._nlp), and the
re-simulation (bat_opt.verify) keeps its own, separately written reference of each impact model
and law by name: an unknown name is an error there too.

A new impact model is one module that builds an :class:`ImpactModel` and passes it to
:func:`register_impact_model`, plus its import in this package's ``__init__``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from bat_opt.registry import Registry


@dataclass(frozen=True)
class ImpactModel:
    """One way to compute the bat's inverse mass at the contact (module docstring)."""

    name: str
    #: (arm, theta1, theta2, a, nx, ny, object_part) -> n^T W n [1/kg], the object's part plus the
    #: bat's; numpy or CasADi
    nWn: Callable
    #: (arm, theta1, theta2, a, nx, ny) -> (K_nn, K_nt, K_tt) [1/kg], or None: frictionless only
    arm_K: Callable | None = None
    #: one line for the docs and ``--help``
    summary: str = ""

    @property
    def frictional(self) -> bool:
        """Whether the model has the tangential terms Coulomb friction needs."""
        return self.arm_K is not None


@dataclass(frozen=True)
class ContactLaw:
    """What the impulse is made of (module docstring)."""

    name: str
    frictional: bool
    nlp_modes: tuple
    brakes: bool
    summary: str = ""


#: name -> ImpactModel, in registration order (the problem's ``[model] impact`` choices)
IMPACT_MODELS: Registry = Registry("impact model")
#: name -> ContactLaw
CONTACT_LAWS: Registry = Registry("contact law")


def register_impact_model(model: ImpactModel) -> ImpactModel:
    """Make ``model`` available under ``model.name`` (``[model] impact``, ``--impact``)."""
    return IMPACT_MODELS.register(model.name, model)


def register_contact_law(law: ContactLaw) -> ContactLaw:
    """Make ``law`` available under ``law.name``."""
    return CONTACT_LAWS.register(law.name, law)


def impact_model(name: str) -> ImpactModel:
    """The registered impact model ``name``; an unknown name is an InvalidArgument naming the known ones."""
    return IMPACT_MODELS.lookup(name)


def contact_law(friction: float) -> ContactLaw:
    """The contact law of a friction coefficient mu [-]: Coulomb's for mu > 0, else frictionless
    (the one place the choice is made from the number)."""
    return CONTACT_LAWS["coulomb" if friction > 0 else "frictionless"]


#: the paper's impulse (8) along the normal
FRICTIONLESS = register_contact_law(ContactLaw(
    "frictionless", frictional=False, nlp_modes=(-1,), brakes=True,
    summary="the paper's impulse (8) along the normal, I_r = -(1 + e) v_n / n^T W n"))
