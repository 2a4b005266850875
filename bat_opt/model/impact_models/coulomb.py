"""Coulomb friction at the bat (the contact law for ``task.friction`` > 0): the impact's cases.

The impulse itself is bat_opt.model.friction's (Stronge's integration in the normal impulse,
closed form per case); this module names the cases, which the NLPs solve one at a time, and
registers the law. A planar impact changes its slip at most once, so it is one of :data:`MODES`.
"""

from __future__ import annotations

from typing import NamedTuple

from bat_opt.model.impact_models.base import ContactLaw, register_contact_law

#: the mode sequences of a planar impact with one slip change at most
MODES = ("slide", "stick", "slide-stick", "slide-reverse")


class Mode(NamedTuple):
    """One closed-form case of the impact: its sequence (a :data:`MODES` entry), the initial slip
    direction s = +-1 of the object's contact point relative to the bat's along t, and for a
    sequence with a slip change, whether it happens during "compression" or "restitution"."""

    sequence: str
    s: int
    switch: str | None = None

    @property
    def label(self) -> str:
        """The sequence name used in output."""
        return self.sequence


#: the modes an NLP solves, one per solve (stick from rest, u_t^- = 0 exactly, is the limit of
#: the slide-stick modes and has no open set of its own)
NLP_MODES = tuple([Mode("slide", s) for s in (1, -1)]
                  + [Mode(q, s, w) for q in ("slide-stick", "slide-reverse") for s in (1, -1)
                     for w in ("compression", "restitution")])

COULOMB = register_contact_law(ContactLaw(
    "coulomb", frictional=True, nlp_modes=tuple(range(len(NLP_MODES))), brakes=False,
    summary="Coulomb friction with energetic restitution, one closed form per impact mode"))
