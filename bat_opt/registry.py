"""The one registry type behind the names a user can give (impact models, contact laws, energy
models, selections, and what each layer keeps per strategy: the candidate families, the
searches, the re-simulation's references).

A :class:`Registry` is a dict from name to item, in registration order, that refuses a taken
name (a bug in the code, so a ValueError) and turns an unknown name into an
:class:`bat_opt.errors.InvalidArgument` that names it and the known ones (the user's input),
never a default. Like ``errors``, this module is a bottom layer: every layer may import it.
"""

from __future__ import annotations

from bat_opt.errors import InvalidArgument

__all__ = ["Registry"]


class Registry(dict):
    """name -> item. ``what`` names the kind in messages ("impact model"); ``unknown`` is what an
    unknown name's message says after "WHAT 'NAME': ", with ``{known}`` the registered names."""

    def __init__(self, what: str, unknown: str = "expected one of {known}"):
        super().__init__()
        self.what, self.unknown = what, unknown

    def register(self, name: str, item):
        """Add ``item`` under ``name`` and return it; a taken name is a ValueError."""
        if name in self:
            raise ValueError(f"{self.what} {name!r} is already registered")
        self[name] = item
        return item

    def lookup(self, name):
        """The item registered as ``name``; an unknown name (or one that is not a string) is an
        InvalidArgument naming it and the registered ones."""
        try:
            return self[name]
        except (KeyError, TypeError):
            raise InvalidArgument(f"{self.what} {name!r}: " + self.unknown.format(known=", ".join(self))) from None
