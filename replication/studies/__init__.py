"""The studies: one module per study, each holding its stages (its loops over placements, seeds and readings), its
summary tables and its findings, and naming the section of the report it fills.  The stage graph and the report's
section list are assembled here, from the modules, and nowhere else: a module of this package that declares
``STAGES`` is a study.

A study module declares

``SECTION``
    the key of its report section (:data:`SECTIONS`; None for the stages every study calls);
``STAGES``
    its :class:`replication.engine.pipeline.Stage` s, in the order data flows; a stage named ``findings-<name>``
    gives the section its sentences through the template ``report/templates/sections/<name>.html.j2``.

:mod:`~replication.studies.runs` holds the cached stages that every study calls (the values, the demonstrations,
one view-estimation run, J, the imitation episodes); :mod:`~replication.studies.stats` the statistics they share;
:mod:`~replication.studies.claims` the paper's claims as data and the rules that judge them.
"""

from __future__ import annotations

import importlib
import pkgutil

from replication.engine.pipeline import Stage

#: The report's sections, in the paper's order, then what goes beyond it: (key, title).
SECTIONS = (
    ("method", "The method as implemented (Sec. II)"),
    ("simulator", "Humanoid simulator (Sec. III-A, Fig. 3)"),
    ("values", "State values learned by TD (Sec. II-B, III-B, Fig. 4)"),
    ("readings", "What the paper leaves open: the readings, and the rules that chose the default"),
    ("view", "View estimation (Sec. II-C to II-E, III-B, Figs. 5-6)"),
    ("sweeps", "Placements around the table (Figs. 7-8)"),
    ("validity", "Beyond the paper: criteria checked on the baselines, and imitation that sees the view"),
    ("budget", "Beyond the paper: what the footnote-3 view watches, and an error budget of the crosses"),
    ("map", "Beyond the paper: success over a grid of placements"),
    ("mechanism", "Beyond the paper: why TD view estimation falls short, and under which reading it works"),
    ("purpose", "Beyond the paper: recognising and imitating the observed behaviour, and robustness to perception"),
    ("multiverse", "Beyond the paper: the multiverse of silent choices"),
    ("scenes", "Beyond the paper: the scene's part in the verdict"),
)
SECTION_KEYS = tuple(key for key, _ in SECTIONS)

def _studies() -> tuple:
    """Every module of this package that declares ``STAGES``, by name: adding a study is adding its module."""
    modules = [importlib.import_module(f"{__name__}.{info.name}") for info in pkgutil.iter_modules(__path__)]
    studies = tuple(module for module in modules if hasattr(module, "STAGES"))
    for study in studies:
        if study.SECTION is not None and study.SECTION not in SECTION_KEYS:
            raise ValueError(f"{study.__name__}.SECTION={study.SECTION!r} is not allowed: expected a key of "
                             f"SECTIONS ({', '.join(SECTION_KEYS)})")
    return studies


#: Every study, by module name; the findings of a section are stated in this order.
STUDIES = _studies()


def _graph() -> dict[str, Stage]:
    stages: dict[str, Stage] = {}
    for study in STUDIES:
        for stage in study.STAGES:
            if stage.name in stages:
                raise ValueError(f"stage {stage.name!r} is declared twice ({study.__name__})")
            stages[stage.name] = stage
    return stages


#: The stage graph, assembled from the studies.
STAGES: dict[str, Stage] = _graph()


def findings_sections() -> dict[str, str]:
    """Each findings stage and the section its template fills, in the order the studies declare them."""
    return {stage.name: getattr(study, "SECTION_OF", {}).get(stage.name, study.SECTION) for study in STUDIES
            for stage in study.STAGES if stage.name.startswith("findings-")}


def figure_stage(module) -> Stage:
    """A figure script (``figures/*.py``) as a stage: it needs its ``NEEDS`` and runs its ``make(ctx)``."""
    name = module.__name__.rsplit(".", 1)[-1]
    return Stage(name, module.make, needs=tuple(module.NEEDS))


def graph_markdown(stages: dict[str, Stage] | None = None) -> str:
    """The stage graph as ``docs/architecture.md`` lists it (a test holds the two together): one line per stage,
    cached or not, what it needs and which configuration fields it reads."""
    lines = []
    for stage in (stages or STAGES).values():
        kind = "cached, per call" if stage.cached else "once per build"
        needs = ", ".join(f"`{n}`" for n in stage.needs) or "nothing"
        reads = ", ".join(f"`{r}`" for r in stage.reads) or "no field"
        lines.append(f"- `{stage.name}` ({kind}): needs {needs}; reads {reads}.")
    return "\n".join(lines)
