"""The impact's strategies: impact models (the bat's inverse mass at the contact, the problem's
``[model] impact``) and contact laws (frictionless, Coulomb), each a registry (see ``base``).

A new impact model is one module that registers an :class:`ImpactModel`, plus its import in the
list below; the schema, the CLI's ``--impact``, both planners and the re-simulation's lookup find
it (the re-simulation also needs its own reference, bat_opt.verify: docs/architecture.md).
"""

from bat_opt.model.impact_models.base import (CONTACT_LAWS, IMPACT_MODELS, ContactLaw, ImpactModel, contact_law,
                                              impact_model, register_contact_law, register_impact_model)
# the models and laws: each registers itself on import
from bat_opt.model.impact_models import rigid, paper, coulomb  # noqa: F401

__all__ = ["IMPACT_MODELS", "CONTACT_LAWS", "ImpactModel", "ContactLaw", "impact_model", "contact_law",
           "register_impact_model", "register_contact_law"]
