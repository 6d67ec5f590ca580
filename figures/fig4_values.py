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
NEEDS = ("values", "values-summary")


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
                        vmin=0, vmax=1, linewidth=0, antialiased=True, rstride=1, cstride=1)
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
        ax2.imshow(v, extent=(0, w, h, 0), cmap="viridis", vmin=0, vmax=1, interpolation="nearest")
        for line in edge:
            ax2.plot(line[:, 0], line[:, 1], color="white", lw=0.8)
        for j, other in enumerate(mdp.object_names):
            ax2.plot(*obj_uv[j], "o", mfc="none", mec=OBJECT_COLOURS[other], mew=1.5 if j == k else 0.8, ms=8)
        image_axes(ax2, w, h)
    fig.tight_layout()
    ctx.out.table(summary.values, "values", section="values", script=SCRIPT, show=False,
                  caption="The observer's learned values: object, grid row i, column j, V, reachable.")
    ctx.out.figure(fig, "fig4_values", fmt="png", section="values", script=SCRIPT, tables=("values", "values_summary"),
                   seeds=f"value learning from seed {config.seed}", perception="none (values in the self view)",
                   caption=f"Fig. 4 regenerated: the observer's state values for reaching the red, green and blue "
                           f"objects over its own {grid.grid} x {grid.grid} image grid (self view). Top: the surfaces "
                           "where the palm can be; black on the floor, the edge of the reachable area. Bottom: "
                           "white outline, the reachable area; circles, the objects (thick: the one reached).")
    plt.close(fig)
    table = summary.table
    ctx.out.table(table, "values_summary", section="values", script=SCRIPT,
                  caption="Value learning per object: cells, sweeps, TD updates, largest difference from exact "
                          "dynamic programming, and the gentlest and steepest mean slope around the goal.")
    demo_mdp = values_result.demonstrator.mdp
    ratio = table["steepest_slope_per_cell"] / table["gentlest_slope_per_cell"]
    ctx.out.text("values", (
        f"<p>Values are learned by TD(0), eqs. (3)-(4), with gamma = {config.value.gamma}, alpha = "
        f"{config.value.alpha}, joint increments of {np.rad2deg(mdp.step_rad):.2f} deg (about "
        f"{config.value.step_cells:g} cell per step), epsilon-greedy look-ahead decaying from "
        f"{config.value.epsilon} to 0 over {config.value.explore_sweeps} sweeps, then greedy sweeps until no value "
        f"changes by more than {config.value.tolerance:g}. Episodes start from every one of the "
        f"{int(mdp.reachable.sum())} reachable cells each sweep. The 30 x 30 grid spans the whole image; the reachable "
        f"area covers {mdp.reachable.mean():.0%} of it. Largest difference from exact dynamic programming: "
        f"{table['max_abs_diff_from_DP'].max():.1e}. The demonstrator learns the same way in its own view "
        f"({int(demo_mdp.reachable.sum())} reachable cells; largest DP difference "
        f"{summary.demonstrator_dp_diff:.1e}).</p>"
        f"<p>Shape (paper: \"like a mountain with gentle and steep slopes\", limited by the reachable area): each "
        f"value function peaks at 1 on its object and falls to 0 at the edge of the reachable area; the steepest "
        f"mean slope around the peak is {ratio.min():.1f} to {ratio.max():.1f} times the gentlest.</p>"))


if __name__ == "__main__":
    standalone(make)
