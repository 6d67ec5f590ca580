"""Fig. 4: the observer's three state-value functions for reaching each object (Sec. III-B).

Top: 3-D surfaces over the observer's own image plane (self view), drawn only where the palm can be (the
unreachable cells are masked, so the surface does not drop to zero in vertical "curtains" at the edge), with the
edge of the reachable area drawn once on the floor; bottom: shaded height maps with the reachable area outlined
and the objects marked.  Also writes ``reports/tables/values.csv`` and a comparison with DP.
"""

import contourpy
import numpy as np
from style import OBJECT_COLOURS, WIDTH, image_axes, plt, standalone

from replication.sim.geometry import Scene

SCRIPT = "figures/fig4_values.py"
SECTION = "values"
NEEDS = ("values", "values-summary", "write-values")
FINDINGS = ("findings-values",)


def make(ctx):
    config = ctx.config
    values_result, summary = ctx.result("values"), ctx.result("values-summary")
    mdp, values = values_result.observer.mdp, values_result.observer.learned
    scene = Scene(config.scene)
    grid = mdp.grid
    w, h = grid.width, grid.height
    obj_uv, _ = scene.self_view.camera.project_points(
        np.array([o.position + [0, 0, o.height] for o in scene.objects]))
    fig = plt.figure(figsize=(WIDTH * 1.3, WIDTH * 0.85))
    centres = grid.centres_px().reshape(grid.grid, grid.grid, 2)
    reachable = mdp.reachable.reshape(grid.grid, grid.grid)
    edge = contourpy.contour_generator(centres[..., 0], centres[..., 1], reachable.astype(float)).lines(0.5)
    for k, name in enumerate(mdp.object_names):
        v = values.values[k].reshape(grid.grid, grid.grid)
        ax = fig.add_subplot(2, 3, k + 1, projection="3d")
        ax.plot_surface(centres[..., 0], centres[..., 1], np.where(reachable, v, np.nan), cmap="viridis",
                        vmin=0, vmax=1, linewidth=0, antialiased=True, rstride=1, cstride=1, rasterized=True)
        for line in edge:
            ax.plot(line[:, 0], line[:, 1], np.zeros(len(line)), color="black", lw=0.8)
        ax.set_xlim(0, w)
        ax.set_ylim(h, 0)
        ax.set_zlim(0, 1)
        ax.set_xlabel("u [px]")
        ax.set_ylabel("v [px]")
        ax.set_zlabel("V")
        ax.view_init(elev=35, azim=-60)
        ax.set_title(f"reach {name}")
        ax2 = fig.add_subplot(2, 3, k + 4)
        image = ax2.imshow(v, extent=(0, w, h, 0), cmap="viridis", vmin=0, vmax=1, interpolation="nearest")
        for line in edge:
            ax2.plot(line[:, 0], line[:, 1], color="white", lw=0.8)
        for j, other in enumerate(mdp.object_names):
            # a white ring under each coloured one, so every object shows on dark and light values alike
            ax2.plot(*obj_uv[j], "o", mfc="none", mec="white", mew=3.2 if j == k else 2.2, ms=9)
            ax2.plot(*obj_uv[j], "o", mfc="none", mec=OBJECT_COLOURS[other], mew=2.0 if j == k else 1.1, ms=9)
        image_axes(ax2, w, h)
    fig.tight_layout(rect=(0, 0, 0.94, 1))
    fig.colorbar(image, cax=fig.add_axes((0.95, 0.08, 0.012, 0.38)), label="V")
    ctx.out.figure(fig, "fig4_values", section=SECTION, script=SCRIPT, tables=("values", "values_summary"),
                   seeds=f"value learning from seed {config.seed}", perception="none (values in the self view)",
                   values={"peak": summary.peak},
                   alt="The observer's three value functions over its own image grid, as surfaces and as maps, each "
                       "highest at its own object; the largest value is {{ peak | fmt('.2f') }}.",
                   caption="Each of the observer's three state values is highest at the object it reaches "
                           "(largest value {{ peak | fmt('.2f') }}): its values for reaching the red, green and blue "
                           "objects over its own {{ config.value.grid }} x {{ config.value.grid }} image grid (self "
                           "view). Top: the surfaces "
                           "where the palm can be; black on the floor, the edge of the reachable area. Bottom: "
                           "white outline, the reachable area; circles, the objects (thick: the one reached); the colour bar gives V.")
    plt.close(fig)

if __name__ == "__main__":
    standalone(make)
