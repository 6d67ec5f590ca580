"""Findings of the sweeps section (Figs. 7-8): the two series' placements, and the seed Fig. 7 draws at each."""

from __future__ import annotations

from dataclasses import dataclass

from replication.experiments.sweeps import Sweep, parallel_offsets
from replication.report.summaries import median_run


@dataclass(frozen=True)
class Drawn:
    where: str
    seed: int
    rms: float  # the drawn run's TD error [cells]


@dataclass(frozen=True)
class SweepsFindings:
    parallel_back: float
    first_right: float
    last_right: float
    demonstrator_torso: float
    observer_torso: float
    first_angle: float
    last_angle: float
    drawn: dict[str, tuple[Drawn, ...]]  # by reading: the seed Fig. 7 draws at each placement


def placement_label(series: str, placement) -> str:
    return f"{placement.right:.2f} m" if series == "parallel" else f"{placement.angle_deg:g} deg"


def _drawn(series: str, placement, run) -> Drawn:
    return Drawn(placement_label(series, placement), run.spec.seed, float(run.scores["td"].rms_cells))


def sweeps_findings(config, sweep: Sweep) -> SweepsFindings:
    offsets = parallel_offsets(config)
    drawn = {reading: tuple(_drawn(series, placement, median_run(group))
                            for (series, placement), group in zip(sweep.placements, runs, strict=True))
             for reading, runs in sweep.runs.items()}
    return SweepsFindings(config.evaluation.parallel_back, offsets[0], offsets[-1], config.scene.torso_radius,
                          config.scene.torso_radius * config.scene.observer_scale, config.evaluation.angles[0],
                          config.evaluation.angles[-1], drawn)
