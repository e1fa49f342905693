"""Typed vector layouts: every slice of an observation (or action) declares its representation.

Like escnn's ``FieldType``, a :class:`FieldLayout` makes a vector's transformation law part of
its type, so ρ(g) and ``mirror(x, g)`` are derived from the layout, never hand-indexed.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Sequence

import numpy as np
import scipy.linalg
import torch
from escnn import group as eg

from symslip.groups.representations import ReflectionGroup, representation


@dataclass(frozen=True)
class Field:
    """A named slice of a vector with its escnn representation."""

    name: str
    rep: eg.Representation

    @property
    def size(self) -> int:
        return self.rep.size


class FieldLayout:
    """An ordered direct sum of fields over one reflection group."""

    def __init__(self, group: ReflectionGroup, fields: Sequence[Field], name: str = "layout"):
        names = [f.name for f in fields]
        if len(set(names)) != len(names):
            raise ValueError(f"{name}: duplicate field names in {names}")
        for f in fields:
            if f.rep.group != group.group:
                raise ValueError(f"{name}: field {f.name!r} is a representation of {f.rep.group}, not {group.group}")
        self.group, self.fields, self.name = group, tuple(fields), name
        starts = np.cumsum([0] + [f.size for f in fields])
        self.slices = {f.name: slice(int(a), int(b)) for f, a, b in zip(fields, starts[:-1], starts[1:])}
        self.size = int(starts[-1])
        self._matrices = [scipy.linalg.block_diag(*(f.rep(g) for f in fields)) for g in group.elements]
        self._gathers = [as_signed_permutation(M) for M in self._matrices]
        self._torch: dict = {}

    @cached_property
    def representation(self) -> eg.Representation:
        """The whole vector's escnn representation (direct sum of the fields')."""
        reps = [f.rep for f in self.fields]
        name = f"{self.name}#" + "+".join(r.name.split("#")[1] for r in reps)
        return self.group.group.representations.get(name) or eg.directsum(reps, name=name)

    def matrix(self, g) -> np.ndarray:
        """ρ(g) as a dense numpy matrix."""
        return self._matrices[self.group.index(g)].copy()

    def abs(self, name: str | None = None) -> "FieldLayout":
        """The layout whose matrices are |ρ(g)| (signs dropped), e.g. the policy-std representation."""
        fields = [Field(f.name, representation(self.group, [np.abs(f.rep(g)) for g in self.group.elements],
                                               f"|{f.rep.name.split('#')[0]}|"))
                  for f in self.fields]
        return FieldLayout(self.group, fields, name or f"|{self.name}|")

    def mirror(self, x, g):
        """ρ(g) x over the last axis of a numpy array or torch tensor (batched)."""
        k = self.group.index(g)
        if x.shape[-1] != self.size:
            raise ValueError(f"{self.name}: expected last dimension {self.size}, got {tuple(x.shape)}")
        gather = self._gathers[k]
        if isinstance(x, torch.Tensor):
            key = (k, x.device, x.dtype)
            if key not in self._torch:
                if gather is None:
                    self._torch[key] = torch.as_tensor(self._matrices[k].T, dtype=x.dtype, device=x.device)
                else:
                    self._torch[key] = tuple(torch.as_tensor(a, device=x.device, dtype=t)
                                             for a, t in zip(gather, (torch.long, x.dtype)))
            cached = self._torch[key]
            return x @ cached if gather is None else x[..., cached[0]] * cached[1]
        x = np.asarray(x)
        return x @ self._matrices[k].T if gather is None else x[..., gather[0]] * gather[1]

    def split(self, x) -> dict:
        """Views of ``x`` per field name."""
        return {name: x[..., s] for name, s in self.slices.items()}

    def describe(self) -> list[dict]:
        return [{"field": f.name, "slice": [self.slices[f.name].start, self.slices[f.name].stop], "rep": f.rep.name.split("#")[0]}
                for f in self.fields]


def as_signed_permutation(M: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(src, sign) with (M x)[r] = sign[r] x[src[r]] when M is a signed permutation, else None."""
    src = np.argmax(np.abs(M), axis=1)
    sign = M[np.arange(len(M)), src]
    P = np.zeros_like(M)
    P[np.arange(len(M)), src] = sign
    if np.allclose(P, M) and np.allclose(np.abs(sign), 1) and len(set(src)) == len(src):
        return src, sign
    return None
