"""The optimal planner's vectors read by name: a state, its controls, an interval's demand and a
problem's data.

Each is a view on the one vector it wraps, casadi (SX, MX, DM) or numpy, and indexes it: a part
of one entry is that entry, a longer part a slice (of a numpy array with more than one axis, its
last axis: a state's column of every node). Where the vector is a casadi symbol the stage
functions see the same symbol's entries, so a view changes nothing of the compiled code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar, Self, TypeVar, overload

import casadi as ca
import numpy as np

Vector = ca.SX | ca.MX | ca.DM | np.ndarray
Element = Vector | float  # one entry of a vector (numpy: a float, or a column of every row)
T = TypeVar("T")


class Part:
    """A named part of a view's vector: one entry (size None) or a slice of size entries. Its
    offset is the sizes of the parts declared before it."""

    def __init__(self, size: int | None = None) -> None:
        self.size, self.start = size, 0

    @property
    def width(self) -> int:
        return 1 if self.size is None else self.size

    @overload
    def __get__(self, view: None, owner: type | None = None) -> Part: ...

    @overload
    def __get__(self, view: View, owner: type | None = None) -> Element: ...

    def __get__(self, view: View | None, owner: type | None = None) -> Part | Element:
        if view is None:
            return self
        v = view.v
        at: int | slice = self.start if self.size is None else slice(self.start, self.start + self.size)
        return v[..., at] if isinstance(v, np.ndarray) and v.ndim > 1 else v[at]


@dataclass(frozen=True)
class View:
    """Named parts (class attributes of type Part, in the vector's order) of the vector v."""

    v: Vector
    PARTS: ClassVar[tuple[tuple[str, Part], ...]] = ()
    SIZE: ClassVar[int] = 0

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        parts = tuple((name, p) for name, p in vars(cls).items() if isinstance(p, Part))
        start = 0
        for _, p in parts:
            p.start, start = start, start + p.width
        cls.PARTS, cls.SIZE = parts, start

    @classmethod
    def of(cls, v: Vector) -> Self:
        """The view of v (its parts read v, nothing is copied)."""
        return cls(v)

    @classmethod
    def _ordered(cls, parts: Mapping[str, T]) -> list[T]:
        names = [name for name, _ in cls.PARTS]
        if sorted(parts) != sorted(names):
            raise TypeError(f"{cls.__name__} takes the parts {names}, not {sorted(parts)}")
        return [parts[name] for name in names]

    @classmethod
    def pack(cls, **parts: float | Sequence[float] | np.ndarray) -> np.ndarray:
        """The vector (SIZE,) of numbers given by name."""
        return np.concatenate([np.atleast_1d(np.asarray(p, dtype=float)) for p in cls._ordered(parts)])

    @classmethod
    def stack(cls, **parts: np.ndarray) -> np.ndarray:
        """Rows of vectors (n, SIZE) from their parts' columns (n,) or (n, size), given by name."""
        return np.column_stack(cls._ordered(parts))


class State(View):
    """x = (ψ̇, ψ̈, φ, φ̇, φ̈, θ, θ̇, θ̈): the arm's speed and acceleration (ψ itself enters nothing),
    roll's and pitch's angle, rate and acceleration (rad, s)."""

    psi_d = Part()
    psi_dd = Part()
    phi = Part()
    phi_d = Part()
    phi_dd = Part()
    theta = Part()
    theta_d = Part()
    theta_dd = Part()

    @property
    def roll(self) -> tuple[Element, Element, Element]:
        """φ, φ̇, φ̈."""
        return self.phi, self.phi_d, self.phi_dd

    @property
    def pitch(self) -> tuple[Element, Element, Element]:
        """θ, θ̇, θ̈."""
        return self.theta, self.theta_d, self.theta_dd


class Controls(View):
    """u = (ψ⃛, φ⃛, θ⃛): the three jerks (rad/s³), constant on an interval."""

    psi_ddd = Part()
    phi_ddd = Part()
    theta_ddd = Part()


class Reference(View):
    """An interval's stage parameters: the demand G_ref (g) at its start, midpoint and end."""

    start = Part(3)
    mid = Part(3)
    end = Part(3)


class Data(View):
    """The numbers of one problem that the stage terms use, as named parts of one vector (casadi
    symbols when the stage functions are built, floats when packed from a Machine)."""

    h = Part()  # control interval (s)
    weights = Part(3)  # weights of the squared G error per axis
    reg = Part()  # regularisation ρ of the controls
    arm_length_m = Part()
    gravity_m_per_s2 = Part()
    onset = Part(3)  # onset limits (g/s)
    g_low = Part(3)  # G ranges (g)
    g_high = Part(3)
    arm_speed = Part()  # rad/s (inf: no limit)
    arm_acceleration = Part()  # rad/s²
    roll_acceleration = Part()
    pitch_acceleration = Part()
    arm_jerk = Part()  # rad/s³ (inf: no limit)
    roll_jerk = Part()
    pitch_jerk = Part()
    roll_range = Part(2)  # rad (±inf: no limit)
    pitch_range = Part(2)
    x_scale = Part(State.SIZE)  # physical state = scale × scaled state
    u_scale = Part(Controls.SIZE)
    point = Part(3)  # the cabin point the demand is for (m)
    rate_weight = Part()
    coupled_weight = Part()
    cone_chord2 = Part()  # 2·(1 − cos cone): the squared chord of the cone's half-angle
    max_rate = Part()  # rad/s (inf: no limit)
    max_coupled = Part()  # rad/s²
    rest_weight = Part()  # on the squared distance from rest (a stop's: arm stopped, cabin upright)
    steady_weight = Part()  # on the squared distance from a steady spin (the follower's tracking)


NX, NU, NPAR, NDATA = State.SIZE, Controls.SIZE, Reference.SIZE, Data.SIZE
