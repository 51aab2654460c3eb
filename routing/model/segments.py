"""Legs that bend: each leg's straight segments, so wind prices every one on its heading.

A leg around a no-fly zone is a polyline. Its energy is the sum over its segments of the
energy per metre along that segment's track times its length, and its time the sum of the
lengths over their ground speeds: in wind the headings differ, so the leg is not one
straight flight. :class:`LegSegments` stores the segments of the bent legs only (a straight
leg is its own one segment, read from the problem's distance and track matrices), in flat
arrays so that pricing stays vectorised and a sub-problem shares them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from routing.model.visibility import expand_legs


@dataclass(frozen=True)
class LegSegments:
    """The straight segments of the problem's bent legs.

    Attributes
    ----------
    index
        ``(n, n)`` integers: the bent leg ``i -> j``'s row in ``offsets``, or -1 where the
        leg is straight (priced on ``distance_m[i, j]`` and ``track_deg[i, j]``).
    offsets
        ``(B + 1,)``: bent leg ``b``'s segments are ``offsets[b]:offsets[b + 1]``.
    length_m, track_deg
        Every segment's length (m) and ground track (degrees clockwise from north).
    """

    index: np.ndarray
    offsets: np.ndarray
    length_m: np.ndarray
    track_deg: np.ndarray

    def __post_init__(self) -> None:
        for name, kind in (("index", np.int64), ("offsets", np.int64), ("length_m", float),
                           ("track_deg", float)):  # fmt: skip
            arr = np.array(getattr(self, name), dtype=kind)  # one kernel signature
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if len(self.length_m) != self.offsets[-1] or len(self.track_deg) != len(self.length_m):
            raise ValueError("leg_segments: offsets must end at the number of segments")
        if not (np.all(np.isfinite(self.length_m)) and np.all(self.length_m >= 0)
                and np.all(np.isfinite(self.track_deg))):  # fmt: skip
            raise ValueError("leg_segments: lengths and tracks must be finite, lengths >= 0")

    @property
    def count(self) -> int:
        """Number of bent legs."""
        return len(self.offsets) - 1

    def restricted(self, idx: list[int]) -> LegSegments:
        """The segments of the sub-problem of places ``idx`` (the arrays are shared)."""
        return LegSegments(self.index[np.ix_(idx, idx)], self.offsets, self.length_m,
                           self.track_deg)  # fmt: skip

    def expand(self, a, b, distance_m: np.ndarray, track_deg: np.ndarray):
        """Every segment of legs ``a[k] -> b[k]`` (flat arrays of places).

        Returns
        -------
        owner, length_m, track_deg
            The leg ``k`` each segment belongs to (non-decreasing), its length and track;
            a straight leg is the one segment ``distance_m[a, b]`` along ``track_deg[a, b]``.
        """
        # Fresh writable int64 copies: the compiled kernel then sees one signature.
        a = np.array(a, dtype=np.int64).ravel()
        b = np.array(b, dtype=np.int64).ravel()
        owner, seg = expand_legs(self.index, self.offsets, a, b)
        is_bent = seg >= 0
        pick = np.maximum(seg, 0)
        length = np.where(is_bent, self.length_m[pick] if len(self.length_m) else 0.0,
                          distance_m[a, b][owner])  # fmt: skip
        track = np.where(is_bent, self.track_deg[pick] if len(self.track_deg) else 0.0,
                         track_deg[a, b][owner])  # fmt: skip
        return owner, length, track

    def of_leg(self, i: int, j: int, distance_m: float, track_deg: float):
        """(lengths, tracks) of the one leg ``i -> j`` given its straight length and track."""
        b = int(self.index[i, j])
        if b < 0:
            return np.array([distance_m]), np.array([track_deg])
        s = slice(int(self.offsets[b]), int(self.offsets[b + 1]))
        return self.length_m[s], self.track_deg[s]
