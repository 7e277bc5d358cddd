"""Where each error parameter of the self-calibration sits in the parameter vector x (eq. 19, 25, 27)."""
from __future__ import annotations

import functools
import itertools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from modular_pkm.model.kinematic_model import anchor_pair_names, anchor_pairs
from modular_pkm.support.arrays import BoolArray


@dataclass(frozen=True)
class ParameterLayout:
    """Where each error parameter sits in x (eq. 27).

    ``x = (dt_1, dt_2, dt_3, da*)`` with ``dt_i = (dt_i1, ..., dt_in, dp'_i)``
    (eq. 19): per leg six per joint frame (dv then dw, frame j-1) and three for
    the leg end, then one per anchor distance (a_12, a_23, a_31).

    The paper robot's three 3-joint legs: 21 parameters a leg (eq. 25), 66 in all (eq. 27):

    >>> layout = ParameterLayout((3, 3, 3))
    >>> layout.leg_counts, layout.n_frame, layout.n, layout.leg_slice(1), layout.distance_slice
    ((21, 21, 21), 63, 66, slice(21, 42, None), slice(63, 66, None))
    """

    leg_sizes: tuple[int, ...]

    @property
    def n_legs(self) -> int:
        return len(self.leg_sizes)

    @functools.cached_property
    def leg_counts(self) -> tuple[int, ...]:
        return tuple(6 * n + 3 for n in self.leg_sizes)

    @functools.cached_property
    def leg_offsets(self) -> tuple[int, ...]:
        return (0, *itertools.accumulate(self.leg_counts[:-1]))

    @functools.cached_property
    def n_frame(self) -> int:
        """Parameters of the legs (63 for the paper robot, eq. 25)."""
        return sum(self.leg_counts)

    @functools.cached_property
    def n_pairs(self) -> int:
        return len(anchor_pairs(self.n_legs))

    @functools.cached_property
    def n(self) -> int:
        """All parameters (66 for the paper robot, eq. 27)."""
        return self.n_frame + self.n_pairs

    @functools.cached_property
    def distance_slice(self) -> slice:
        return slice(self.n_frame, self.n)

    def leg_slice(self, i: int) -> slice:
        return slice(self.leg_offsets[i], self.leg_offsets[i] + self.leg_counts[i])

    def rotation_mask(self) -> BoolArray:
        """True where a parameter is a rotation dw (rad); the rest are metres.

        >>> ParameterLayout((1,)).rotation_mask().astype(int).tolist()      # dv, dw, dp', a12
        [0, 0, 0, 1, 1, 1, 0, 0, 0]
        """
        mask = np.zeros(self.n, dtype=bool)
        for i, n in enumerate(self.leg_sizes):
            o = self.leg_offsets[i]
            mask[o:o + 6 * n].reshape(n, 6)[:, 3:] = True
        return mask

    def labels(self, leg_names: Sequence[str], joint_names: Sequence[Sequence[str]]) -> list[dict[str, Any]]:
        """One dict per parameter: leg, dyad ('0-1', ... as the paper's Table II), joint, component.

        >>> labels = ParameterLayout((1, 1)).labels(["L1", "L2"], [["q1"], ["q2"]])
        >>> labels[3], labels[-1]["component"]
        ({'leg': 'L1', 'dyad': '0-1', 'joint': 'q1', 'component': 'dw_x', 'unit': 'rad'}, 'a12')
        """
        out: list[dict[str, Any]] = []
        for i, n in enumerate(self.leg_sizes):
            for j in range(n):
                for c in ("dv_x", "dv_y", "dv_z", "dw_x", "dw_y", "dw_z"):
                    out.append({"leg": leg_names[i], "dyad": f"{j}-{j + 1}", "joint": joint_names[i][j],
                                "component": c, "unit": "rad" if c.startswith("dw") else "m"})
            for c in ("dp_x", "dp_y", "dp_z"):
                out.append({"leg": leg_names[i], "dyad": "end", "joint": None, "component": c, "unit": "m"})
        for name in anchor_pair_names(self.n_legs):
            out.append({"leg": None, "dyad": None, "joint": None, "component": name, "unit": "m"})
        return out
