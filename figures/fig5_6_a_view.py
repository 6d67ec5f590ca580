"""Figs. 5 and 6: view estimation at the paper's two placements (Sec. III-B).

For each: (a) the configuration from above, to scale; (b) the final
trajectories, observation red, estimation green, imitation (true self view)
blue; (c) the estimated triangle's transit during learning, and the learning
curve with the baselines, from ``fig5_learning.csv`` and ``fig6_learning.csv``.
"""

import numpy as np
from matplotlib import patches
from style import (
    ESTIMATION,
    IMITATION,
    METHOD_COLOURS,
    OBJECT_COLOURS,
    OBSERVATION,
    SMALL,
    WIDTH,
    image_axes,
    plt,
    standalone,
)

from replication.sim.geometry import FIGURE_PLACEMENTS, Scene
from replication.studies.view import figure_title

SCRIPT = "figures/fig5_6_a_view.py"
SECTION = "view"
NEEDS = ("view-runs", "rendered-checks", "write-view")


def draw_top_view(ax, scene: Scene) -> None:
    """Table, both robots (torso, arm reach, camera and its gaze), objects; metres, to scale."""
    cfg = scene.config
    ax.add_patch(patches.Circle((0, 0), cfg.table_radius, fc="#e8dccb", ec="#8c6d4f"))
    for obj in scene.objects:
        ax.add_patch(patches.Circle(obj.position[:2], obj.radius, color=OBJECT_COLOURS[obj.name]))
    robots = ((scene.demonstrator, "#555555", "demonstrator"), (scene.observer, "#1f77b4", "observer"))
    for (robot, colour, label), (other, _, _) in zip(robots, robots[::-1], strict=True):
        ax.add_patch(patches.Circle(robot.base_xy, robot.torso_radius, fc="white", ec=colour, lw=1.5))
        ax.add_patch(patches.Circle(robot.shoulder[:2], robot.upper_arm + robot.forearm, fill=False, ec=colour,
                                    ls=":", lw=0.8))
        cam = robot.camera
        view = -cam.rotation[:, 2]
        ax.annotate("", xy=cam.position[:2] + 0.25 * view[:2] / np.linalg.norm(view[:2]), xytext=cam.position[:2],
                    arrowprops={"arrowstyle": "->", "color": colour})
        ax.plot(*cam.position[:2], "^", color=colour, ms=5)
        # each label on the side away from the other robot, so that the two never overlap
        away = np.asarray(robot.base_xy, float) - np.asarray(other.base_xy, float)
        away = away / np.linalg.norm(away) if np.linalg.norm(away) > 1e-6 else np.array([0.0, -1.0 if robot is scene.demonstrator else 1.0])
        ax.annotate(label, robot.base_xy, xytext=tuple(30 * away + (0, -12)), textcoords="offset points",
                    ha="center", va="center", fontsize=SMALL, color=colour,
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    ax.set_aspect("equal")
    ax.set_xlim(-0.8, 0.9)
    ax.set_ylim(-1.0, 0.8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def make(ctx):
    config = ctx.config
    runs, checks = ctx.result("view-runs"), ctx.result("rendered-checks")
    for key, placement in FIGURE_PLACEMENTS:
        result, check, title = runs[key], checks[key], figure_title(key, placement)
        tri = result.triangle
        w, h = config.scene.image_width, config.scene.image_height
        fig, axes = plt.subplots(2, 2, figsize=(WIDTH * 1.2, WIDTH * 0.95))
        axes = axes.ravel()
        draw_top_view(axes[0], Scene(config.scene, placement))
        axes[0].set_title("(a) configuration")
        ax = axes[1]
        seen = tri.visible
        ax.plot(*tri.observed[seen].T, "-", color=OBSERVATION, label="observation")
        ax.plot(*tri.estimates["td"][seen].T, "-", color=ESTIMATION, label="estimation (TD)")
        ax.plot(*tri.truth.T, "-", color=IMITATION, label="imitation (true self view)")
        image_axes(ax, w, h)
        ax.set_title("(b) final trajectories")
        ax = axes[2]
        transit = result.transit
        for i, est in enumerate(transit):
            ax.plot(*est[seen].T, "-", color=ESTIMATION, alpha=0.15 + 0.85 * i / max(len(transit) - 1, 1), lw=0.8)
        ax.plot(*tri.truth.T, "-", color=IMITATION, lw=1.2)
        image_axes(ax, w, h)
        ax.set_title(f"(c) transit, every {config.view.eval_every} demos")
        ax = axes[3]
        curve = result.curve.table()
        ax.plot(curve["demos"], curve["rms_cells"], color=ESTIMATION, label="estimation (TD)")
        for method in ("identity", "oracle_affine", "three_touch"):
            ax.axhline(result.scores[method].rms_cells, color=METHOD_COLOURS[method], ls="--", lw=0.8,
                       label=method.replace("_", " "))
        ax.axhline(config.evaluation.success_rms_cells, color="black", ls=":", lw=0.8, label="success bound")
        ax.set_xlabel("demonstrations")
        ax.set_ylabel("triangle RMS error [cells]")
        ax.set_title("(d) learning curve")
        fig.suptitle(title)
        # the legends below the panels, where they cover no data
        handles = list({h.get_label(): h for a in (axes[1], axes[3]) for h in a.get_legend_handles_labels()[0]}.values())
        fig.legend(handles, [h.get_label() for h in handles], loc="lower center", ncol=4, frameon=False)
        fig.tight_layout(rect=(0, 0.09, 1, 1))
        score = result.scores["td"]
        ctx.out.figure(fig, f"{key}_view", section=SECTION, script=SCRIPT, tables=(f"{key}_learning", "view_summary"),
                       seeds=f"demonstration set {result.spec.seed}", values={
                           "title": title, "seed": result.spec.seed, "perception": result.perception, "score": score,
                           "rendered": check.td_rms_cells_rendered},
                       alt="The scene from above, the final estimated, observed and true trajectories and the learning "
                           "curve ({{ title }}); the estimate ends {{ score.rms_cells | fmt('.2f') }} cells from the "
                           "truth.",
                       caption=(
            "The estimate ends {{ score.rms_cells | fmt('.2f') }} cells from the true trajectory, {{ "
            "score.vertices_in_goal }}/3 corners in their goal regions: {{ 'success' if score.success else 'failure' "
            "}} ({{ title }}, seed {{ seed }}, perception: {{ perception }} of the demonstrations). (a) The scene from above, "
            "to scale: the table, the objects, each robot's torso (circle), the reach of its arm (dotted circle) and "
            "its camera and gaze (triangle and arrow). (b) The final trajectories: red observation, green estimation, "
            "blue imitation (the true view of self). (c) The estimate along the learning, fainter earlier. (d) The "
            "triangle's error along the learning, beside the baselines. With the triangle seen through colour processing of "
            "rendered images, the same T scores {{ rendered | fmt('.2f') }} cells."))
        plt.close(fig)


if __name__ == "__main__":
    standalone(make)
