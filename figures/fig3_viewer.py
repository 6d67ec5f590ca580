"""Fig. 3: the simulator's viewer, rendered from the real scene.

Five panels as in the paper: the demonstrator's view and its detections
(left), an overview of both robots at the table (centre), the observer's view
and its detections (right).  The observer stands at the Fig. 5(a) placement.
"""

from fractions import Fraction

from style import OBJECT_COLOURS, SMALL, WIDTH, place_labels, plt, standalone

from replication.studies.simulator import observer_detected

SCRIPT = "figures/fig3_viewer.py"
SECTION = "simulator"
NEEDS = ("viewer-frames", "write-simulator")


def _detections(ax, frame, title):
    ax.imshow(frame.mask_image)
    seen = [(name, det) for name, det in frame.detections.items() if det.visible]
    for _, det in seen:
        ax.plot(*det.uv, marker="+", markersize=12, mew=1.5, color="white")
    place_labels(ax, [(name, det.uv, OBJECT_COLOURS.get(name, "#ffd700")) for name, det in seen], fontsize=SMALL,
                 bbox={"boxstyle": "round,pad=0.15", "fc": "black", "ec": "none", "alpha": 0.6})
    ax.set_title(title)
    ax.axis("off")


def make(ctx):
    frames = ctx.result("viewer-frames")
    fig = plt.figure(figsize=(WIDTH * 1.4, WIDTH * 0.55))
    grid = fig.add_gridspec(2, 4, width_ratios=[1, 1, 1, 1])
    ax = fig.add_subplot(grid[0, 0])
    ax.imshow(frames.demonstrator.image)
    ax.set_title("view of the demonstrator")
    ax.axis("off")
    _detections(fig.add_subplot(grid[1, 0]), frames.demonstrator, "detection (demonstrator)")
    ax = fig.add_subplot(grid[:, 1:3])
    ax.imshow(frames.overview)
    scale = Fraction(ctx.config.scene.observer_scale).limit_denominator(12)
    ax.set_title(f"overview: demonstrator and observer ({scale})")
    ax.axis("off")
    ax = fig.add_subplot(grid[0, 3])
    ax.imshow(frames.observer.image)
    ax.set_title("view of the observer")
    ax.axis("off")
    _detections(fig.add_subplot(grid[1, 3]), frames.observer, "detection (observer)")
    fig.tight_layout()
    ctx.out.figure(fig, "fig3_viewer", section=SECTION, script=SCRIPT, tables=("fig3_detections",),
                   seeds="none drawn (a fixed arm pose)", perception="rendered colour processing",
                   caption="The observer's colour processing finds {{ detected }} of the {{ targets }} coloured "
                           "targets (palm and objects) in its own view from the Fig. 5(a) placement. Left: demonstrator's head-camera view and the colour detections "
                           "(palm yellow, objects red, green, blue; crosses mark centroids). Centre: overview of both robots, the observer smaller. "
                           "Right: the observer's view from the Fig. 5(a) placement and its detections. "
                           "Perception mode: rendered colour thresholding at {{ size[0] }} x {{ size[1] }}.",
                   values={"size": frames.size, "detected": observer_detected(frames),
                           "targets": len(frames.observer.detections)},
                   alt="The simulated scene: the demonstrator's and the observer's head-camera views with their colour "
                       "detections ({{ detected }} found in the observer's view), and an overview of both robots at the "
                       "table.")
    plt.close(fig)


if __name__ == "__main__":
    standalone(make)
