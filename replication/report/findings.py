"""What the results say about why Fig. 8's crosses fall where they fall, in sentences computed from the tables.

Visibility (footnote 3, decision 19): which reading of "0.2 m away" the rule chose, the head it derived, and
where that head watches the triangle; the error budget (decision 20): which part of the error dominates at each
placement; and the traps: where the learned T stops, along J's straight segments from it.  Every number is read
from the tables the build wrote; nothing here is computed twice.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from replication.experiments.visibility import LIMIT_M
from replication.report.summaries import BUDGET_PARTS

#: The placements of the traps the budget looks at (decision 20): the rotations where the learned error stays
#: high, and those where the learned triangles flatten.
TRAPS = {"30-45 degrees": (30.0, 45.0), "90 degrees and beyond": (90.0, 180.0)}
PART_WORDS = {"oracle_affine": "the model class", "region_affine": "what the demonstrations teach",
              "minimiser": "the objective's bias", "learned": "the learning's gap"}


def _where(row) -> str:
    return f"{row.right_m:g} m" if row.series == "parallel" else f"{row.angle_deg:g} deg"


def visibility_sentences(table: pd.DataFrame, summary: pd.DataFrame, reading: str) -> list[str]:
    """Decision 19's derivation and what the derived head watches (HTML)."""
    chosen = table[table.chosen].iloc[0]
    readings = "; ".join(f"<em>{r.reading}</em>: Fig. 5 is {r.fig5_distance_m:.3f} m away, "
                         f"{'within' if r.fig5_within_limit else 'beyond'} the limit, which falls at "
                         f"{r.limit_right_m:.3f} m right" for r in table.itertuples())
    consistent = ("the first of them consistent with Fig. 5" if chosen.statements_consistent else
                  "none is consistent with Fig. 5, so the statements contradict each other and the footnote's own "
                  "words are kept")
    here = summary[summary.reading == reading]
    whole = here[here.triangle_whole == here.seeds]
    unseen = here[here.triangle_whole < here.seeds]
    parallel = whole[whole.series == "parallel"]
    rotation = here[here.series == "rotation"].sort_values("angle_deg")
    lost = rotation[rotation.triangle_whole < rotation.seeds]
    out = [f"<p><strong>Footnote 3 as a reading (decision 19).</strong> The parallel series stands "
           f"{chosen.parallel_back_m:g} m back, as Fig. 5 does. Three readings of \"{LIMIT_M:g} m away\": {readings}. "
           f"The rule takes <em>{chosen.reading}</em>, {consistent}. With the head fixed in the body while it "
           f"watches, the field of view of decision 14 and the yaw derived by the rule, {chosen.head_yaw_deg:.2f} "
           f"degrees to the left, the observer watches the whole triangle up to {chosen.watched_to_right_m:.3f} m "
           "right and not beyond.</p>"]
    rows = ", ".join(f"{_where(r)}: triangle {r.triangle_visible:.0%}, demonstrations {r.demos_visible:.0%}"
                     for r in here.itertuples())
    figure6 = rotation[np.isclose(rotation.angle_deg, 105)]
    fig6 = (f" At the Fig. 6 placement it sees {figure6.triangle_visible.iloc[0]:.0%} of the triangle, so under this "
            "reading the paper's Fig. 6 could not have been watched: footnote 3 and Fig. 6 contradict each other for "
            "a head fixed in the body." if len(figure6) and figure6.triangle_whole.iloc[0] < figure6.seeds.iloc[0]
            else "")
    out.append(f"<p>Under the {reading} reading, it watches the whole triangle at {len(whole)} of the {len(here)} "
               f"sweep placements (parallel offsets up to {parallel.right_m.max():g} m; "
               + (f"around the table it loses part of it from {lost.angle_deg.min():g} degrees on" if len(lost)
                  else "around the table at every angle") + f").{fig6} Median shares seen: {rows}. A triangle not "
               "watched whole fails the triangle test; its error is taken over the frames seen, and not at all "
               f"where fewer than half are ({len(unseen)} placements have a frame unseen in some seed).</p>")
    return out


def budget_sentences(summary: pd.DataFrame) -> list[str]:
    """Per reading: which part of decision 20's budget dominates at how many placements, and where (HTML)."""
    out = []
    for reading, part in summary.groupby("reading", sort=False):
        judged = part[part.dominant != ""]
        counts = judged.dominant.value_counts()
        words = "; ".join(
            f"{PART_WORDS[name]} at {counts[name]} ({', '.join(_where(r) for r in judged[judged.dominant == name].itertuples())})"
            for name in BUDGET_PARTS if name in counts)
        biased = judged[judged.step_minimiser > 0]
        trapped = judged[judged.trapped_seeds * 2 > judged.seeds]
        out.append(f"<p><strong>Error budget, {reading} reading.</strong> The largest step of the median triangle "
                   f"error from one part of the budget to the next is {words}"
                   + (f". At {len(biased)} of the {len(judged)} placements J's minimiser lies farther from the truth "
                      "than the region affine, so the objective itself is biased there; at "
                      f"{len(trapped)} ({', '.join(_where(r) for r in trapped.itertuples()) or 'none'}) the learned T "
                      "sits in a worse local minimum of J in most seeds" if len(judged) else "")
                   + (f"; {len(part) - len(judged)} placements have no budget, their triangle unseen"
                      if len(part) > len(judged) else "") + ".</p>")
    return out


def trap_sentences(summary: pd.DataFrame, shapes: pd.DataFrame, reading: str = "default") -> list[str]:
    """Why the two failures fail, measured: the learned T's shape relative to the oracle, J along the straight
    segments from it, J at the two searches' ends, and the budget's steps there (HTML)."""
    out = []
    for name, (low, high) in TRAPS.items():
        here, shape = (t[(t.reading == reading) & (t.series == "rotation") & t.angle_deg.between(low, high)]
                       for t in (summary, shapes))
        if here.empty or shape.empty:
            continue
        med = shape.median(numeric_only=True)
        barrier_region, barrier_oracle = shape.barrier_to_region.median(), shape.barrier_to_oracle.median()
        share_barrier = float((shape.barrier_to_oracle > 1e-6).mean())
        out.append(
            f"<p><strong>The trap at {name} ({reading} reading).</strong> The learned T there, relative to the "
            f"oracle, is turned by a median {med.rotation:.1f} degrees, stretched by {med.stretch_major:.2f} along "
            f"one axis and {med.stretch_minor:.2f} along the other (area scale {med.scale:.2f}), sheared "
            f"{med.shear:.2f}, and shifted ({med.tx:.1f}, {med.ty:.1f}) cells; its triangle's median area ratio is "
            f"{here.learned_area_ratio.median():.2f}. Along the straight segment from it to the oracle, J rises above "
            f"both ends by a median {barrier_oracle:.2g} (in {share_barrier:.0%} of the seeds by more than 1e-6), and "
            f"towards the region affine by {barrier_region:.2g}. Median triangle errors: the learned T "
            f"{here.learned_rms_cells.median():.2f} cells, J's minimiser searched from it "
            f"{here.minimiser_from_learned_rms_cells.median():.2f}, searched from the region affine "
            f"{here.minimiser_from_region_rms_cells.median():.2f}, the region affine "
            f"{here.region_affine_rms_cells.median():.2f}. Median J: the learned T {here.learned_j.median():.4f}, the "
            f"two searches' ends {here.minimiser_from_learned_j.median():.4f} and "
            f"{here.minimiser_from_region_j.median():.4f}, the region affine {here.region_affine_j.median():.4f}. "
            + _trap_verdict(here) + "</p>")
    return out


def _trap_verdict(here: pd.DataFrame) -> str:
    """The measured reason, in one sentence, from the budget's searches and steps."""
    trapped, seeds = int(here.trapped_seeds.sum()), int(here.seeds.sum())
    learning, objective = here.step_learned.median(), here.step_minimiser.median()
    if trapped * 2 > seeds:
        return (f"Measured, the learned T sits in a worse local minimum of J in {trapped} of {seeds} runs: from the "
                "region affine the search finds a lower J nearer the truth, so descent from the identity ends in the "
                "wrong valley.")
    if learning > objective:
        return (f"Measured, the failure is the learning: in {seeds - trapped} of {seeds} runs no markedly lower "
                f"minimum lies near the region affine, and per-step descent stops a median {learning:.2f} cells "
                "short of J's minimum, with J still above it.")
    return (f"Measured, the failure is the objective: J's minimum itself lies a median {objective:.2f} cells farther "
            "from the truth than the region affine, with J lower there than at the region affine.")


def convergence_sentences(flat: pd.DataFrame, medians: pd.DataFrame, manifest: dict) -> list[str]:
    """Where the archived convergence study plateaus, per beta, and what made it (HTML)."""
    from replication.experiments.convergence import COMMAND, PLATEAU_CELLS

    parts = []
    for beta, rows in flat.groupby("beta", sort=True):
        listed = ", ".join(f"{_where(r)} at {r.plateau_demos:,} ({r.final_median_rms_cells:.2f} cells)"
                           for r in rows.itertuples())
        parts.append(f"beta = {beta:g}: {listed}")
    return [f"<p><strong>Convergence.</strong> Made by <code>{COMMAND}</code> at commit "
            f"<code>{str(manifest.get('git_commit'))[:12]}</code> on {manifest.get('generated_utc')}, in "
            f"{manifest.get('seconds')} s; not rebuilt by this build. The median error over the seeds reaches its "
            f"plateau (stays within {PLATEAU_CELLS:g} cells of its value after "
            f"{int(medians.demos.max()):,} demonstrations) at: " + "; ".join(parts) + ".</p>"]
