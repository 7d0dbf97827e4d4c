"""Drawing an obstacle field on matplotlib axes, as a map: east to the right, north up [m].

One home for the field picture every PNG of the project starts from (`mi field show`, `mi plan
fly`, `mi run`, `mi experiment fields`). Imports matplotlib lazily: callers choose the backend.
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
