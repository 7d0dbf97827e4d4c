"""Maneuver-to-maneuver connections of eq. 1 (paper Sec. III.A): the data model.

A connection (a, i) -> (b, j) says that sample i of maneuver a and sample j of maneuver b have
near-identical non-invariant states (t_ab below a threshold), so the aircraft flying a may switch
to b at that point. The splice places b's frame in a's frame so position and heading are
continuous: yaw = heading_a[i] - heading_b[j], translation = position_a[i] - Rz(yaw) position_b[j]
(NED, metres, radians).
"""

from dataclasses import dataclass

import numpy as np

from mi_planner.library import Library, rotate_z


@dataclass(frozen=True)
class ConnectionLibrary:
    """Connections as parallel arrays, sorted by (from_maneuver, from_sample, t_ab).

    from_maneuver, from_sample, to_maneuver, to_sample: int arrays (K,); t_ab: (K,) [s];
    translation: (K, 3) [m] and yaw: (K,) [rad], the splice of b's frame in a's frame;
    utility: (K,) Monte Carlo tally (0 before pruning).
    """

    library_id: str
    from_maneuver: np.ndarray
    from_sample: np.ndarray
    to_maneuver: np.ndarray
    to_sample: np.ndarray
    t_ab: np.ndarray
    translation: np.ndarray
    yaw: np.ndarray
    utility: np.ndarray

    def __len__(self) -> int:
        return len(self.t_ab)

    def leaving(self, maneuver: int, from_sample: int = 0) -> np.ndarray:
        """Row indices of connections out of `maneuver` at samples >= `from_sample`, in order."""
        lo = np.searchsorted(self.from_maneuver, maneuver, side='left')
        hi = np.searchsorted(self.from_maneuver, maneuver, side='right')
        rows = np.arange(lo, hi)
        return rows[self.from_sample[lo:hi] >= from_sample]


def splice(library: Library, a: int, i: int, b: int, j: int) -> tuple[np.ndarray, float]:
    """Translation (3,) [m] and yaw [rad] placing maneuver b's frame so that b[j] meets a[i]."""
    ma, mb = library.maneuvers[a], library.maneuvers[b]
    yaw = float(ma.heading[i] - mb.heading[j])
    translation = np.empty(3)
    translation[:2] = ma.position[i, :2] - rotate_z(yaw, mb.position[j, :2])
    translation[2] = ma.position[i, 2] - mb.position[j, 2]
    return translation, yaw
