"""Model registries: one per model family, the one source of each model's name, code, parameters.

A family (drag laws, numerical fluxes, deposition kernels, ...) is a :class:`Registry` of
:class:`Model` entries. Each entry names the model as case files spell it, gives the integer
code the numba kernels branch on (a module-level constant next to the registry, so that the
kernels compare against a name, never a bare literal), its parameters with units and
default, and, for models implemented by a Python class or function, where that lives
(``"module:attribute"``, imported only when the model is built).

This module and the ``models`` modules that hold the registries import neither numba nor
any kernel: the case schema takes its allowed values from them, and reading a case file
must not pay for compilation.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Param:
    """A model parameter: its case-file key, units (SI), default (``None``: required when the
    model is chosen), lower bound and one-line description."""

    key: str
    units: str
    default: float | None
    description: str
    gt: float | None = None
    ge: float | None = None


@dataclass(frozen=True)
class Model:
    """One model of a family."""

    name: str
    code: int
    description: str
    params: tuple[Param, ...] = ()
    impl: str | None = None
    """``"module:attribute"`` of the class or function that implements it, if any."""
    flags: frozenset[str] = field(default_factory=frozenset)
    """Properties other code asks about (e.g. ``"film"`` for evaporation models that solve
    the Spalding film), so that no code infers them from the order of the codes."""
    data: tuple[Any, ...] = ()
    """Constants of the model that are data rather than code (e.g. an integrator's stage
    coefficients)."""

    def load(self) -> Any:
        """The implementing object named by ``impl``."""
        if self.impl is None:
            raise LookupError(f"model {self.name!r} has no implementation to load")
        module, _, attribute = self.impl.partition(":")
        return getattr(importlib.import_module(module), attribute)


class Registry:
    """The models of one family, in the order the documentation lists them."""

    def __init__(self, family: str, models: tuple[Model, ...]) -> None:
        names = [m.name for m in models]
        codes = [m.code for m in models]
        if len(set(names)) != len(names) or len(set(codes)) != len(codes):
            raise ValueError(f"registry {family!r}: names and codes must be unique")
        self.family = family
        self._models = {m.name: m for m in models}

    @property
    def names(self) -> tuple[str, ...]:
        """The case-file names, in order (``Literal[REGISTRY.names]`` in the schema)."""
        return tuple(self._models)

    def __getitem__(self, name: str) -> Model:
        return self._models[name]

    def __contains__(self, name: object) -> bool:
        return name in self._models

    def __iter__(self) -> Iterator[Model]:
        return iter(self._models.values())

    def __len__(self) -> int:
        return len(self._models)

    def code(self, name: str) -> int:
        """The kernel code of ``name``; ``ValueError`` naming the allowed values otherwise."""
        try:
            return self._models[name].code
        except KeyError:
            allowed = ", ".join(self.names)
            raise ValueError(f"{self.family} {name!r}: allowed are {allowed}") from None

    def with_flag(self, flag: str) -> tuple[Model, ...]:
        """The models that carry ``flag``."""
        return tuple(m for m in self if flag in m.flags)

    def params(self) -> tuple[Param, ...]:
        """Every parameter of the family, once each, in model order."""
        seen: dict[str, Param] = {}
        for model in self:
            for param in model.params:
                seen.setdefault(param.key, param)
        return tuple(seen.values())
