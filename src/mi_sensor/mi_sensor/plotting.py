"""Drawing obstacle fields and flights on matplotlib axes, as maps: east right, north up [m].

One home for the field and flight pictures every PNG of the project starts from (`mi field
show`, `mi plan fly`, `mi run`, `mi experiment fields`, `mi montecarlo experiment`). Imports
matplotlib lazily: callers choose the backend.
"""

from mi_sensor.field import Field
from mi_sensor.geometry import Circle


def draw_field(axes, field: Field, color: str = 'tab:red', alpha: float = 0.5,
               corridor_color: str = '0.5', label: bool = True) -> None:
    """Corridor outline and obstacles (filled circles, thick walls) of `field` on `axes`."""
    from matplotlib.patches import Circle as CirclePatch

    x_min, y_min, x_max, y_max = field.corridor
    axes.plot([y_min, y_max, y_max, y_min, y_min], [x_min, x_min, x_max, x_max, x_min],
              color=corridor_color, lw=0.8, label='corridor' if label else None)
    for obstacle in field.obstacles:
        if isinstance(obstacle, Circle):
            axes.add_patch(CirclePatch((obstacle.cy, obstacle.cx), obstacle.radius,
                                       color=color, alpha=alpha))
        else:
            axes.plot([obstacle.y0, obstacle.y1], [obstacle.x0, obstacle.x1], color=color,
                      lw=2.5)


def draw_flight(axes, field: Field, plans, flown, switches=(), flown_label: str = 'flown',
                margin: float = 50.0) -> None:
    """A flight over `field` as a map: plans (each (N, 3) NED [m]) orange, the flown path (N, 3)
    blue, interruption switch points (k, 3) as squares; axes equal, `margin` [m] around the
    corridor. Callers add their title and legend."""
    import numpy as np

    draw_field(axes, field)
    for k, plan in enumerate(plans):
        axes.plot(plan[:, 1], plan[:, 0], color='tab:orange', lw=0.8, alpha=0.6,
                  label='plans (Hybrid A*)' if k == 0 else None)
    flown = np.asarray(flown).reshape(-1, 3)
    axes.plot(flown[:, 1], flown[:, 0], color='tab:blue', lw=1.5, label=flown_label)
    switches = np.asarray(switches, float).reshape(-1, 3)
    if len(switches):
        axes.plot(switches[:, 1], switches[:, 0], 's', mfc='none', mec='tab:purple', ms=10,
                  label='interruption')
    x_min, y_min, x_max, y_max = field.corridor
    axes.set_xlabel('east y [m]')
    axes.set_ylabel('north x [m]')
    axes.set_aspect('equal')
    axes.set_xlim(y_min - margin, y_max + margin)
    axes.set_ylim(x_min - margin, x_max + margin)
