"""The report: figures, tables, the paper's claims beside ours, decisions and provenance, in one HTML file.

It only assembles what the figure scripts saved; it computes nothing.
Figures are embedded as data URIs, so ``reports/index.html`` opens offline
and nothing in it points outside the file.
"""

from __future__ import annotations

import base64
import html
import inspect
import json
import time
from pathlib import Path

import jinja2
import pandas as pd

import replication.value as value_module
import replication.view as view_module
from replication.cache import Cache, atomic_write_text
from replication.claims import DEVIATIONS, claims, discussion
from replication.config import Config, describe
from replication.pipeline import REPO_ROOT, Run, figure_scripts, load_script
from replication.provenance import collect
from replication.scene_views import scene_table

#: The report's sections, in the paper's order.
SECTIONS = [
    ("method", "The method as implemented (Sec. II)"),
    ("simulator", "Humanoid simulator (Sec. III-A, Fig. 3)"),
    ("values", "State values learned by TD (Sec. II-B, III-B, Fig. 4)"),
    ("view", "View estimation (Sec. II-C to II-E, III-B, Figs. 5-6)"),
    ("sweeps", "Placements around the table (Figs. 7-8)"),
]

CITATION = ("The view-estimation replication team (2026). Replication of Takahashi, Shimada and Asada, "
            "\"View Estimation Learning based on Value System\", FUZZ-IEEE 2009 (version 0.1.0). "
            "See CITATION.cff in the repository.")


#: The method as implemented: each equation of the paper and the function that computes it.
EQUATIONS = [
    ("eq. (4)", "TD error of the state value: Delta V(s_t) = r_t + gamma V(s_{t+1}) - V(s_t)", value_module.td_error),
    ("eq. (3)", "state-value update: V(s_t) <- V(s_t) + alpha Delta V(s_t)", value_module.td_update),
    ("Sec. II-D, F_hash", "image position to one of 30 x 30 states", value_module.StateGrid.hash),
    ("eq. (5), Sec. II-E", "view estimation: d_x = T o_x with the affine T", view_module.apply_affine),
    ("eq. (8)", "state value interpolated linearly between cell centres", value_module.StateGrid.interpolate),
    ("eq. (6)", "estimated TD error along an observed demonstration", view_module.td_errors),
    ("eq. (9)", "central differences of |TD error| over the twelve perturbed phi_ij", view_module.step_gradients),
    ("eq. (7)", "phi_ij <- phi_ij - beta d|Delta V|/d phi_ij", view_module.update),
]


def _equations() -> list[dict]:
    rows = []
    for ref, text, function in EQUATIONS:
        rows.append({"ref": ref, "text": text, "name": f"{function.__module__}.{function.__qualname__}",
                     "source": inspect.getsource(function)})
    return rows


def _data_uri(path: Path) -> str:
    mime = {"svg": "image/svg+xml", "png": "image/png"}[path.suffix.lstrip(".")]
    return f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"


def _table_html(path: Path, max_rows: int = 40) -> str:
    table = pd.read_csv(path)
    note = ""
    if len(table) > max_rows:
        note = f"<p class='note'>First {max_rows} of {len(table)} rows; all rows in <code>{html.escape(str(path))}</code>.</p>"
        table = table.head(max_rows)
    return table.to_html(index=False, border=0, classes="data", float_format=lambda v: f"{v:.4g}", na_rep="") + note


def render(run: Run, provenance: dict) -> str:
    env = jinja2.Environment(loader=jinja2.PackageLoader("replication", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]))
    sections = []
    for key, title in SECTIONS:
        items = []
        for artifact in run.artifacts:
            if artifact.section != key:
                continue
            if artifact.kind == "figure":
                items.append({"kind": "figure", "name": artifact.name, "src": _data_uri(artifact.path),
                              "caption": artifact.caption, "script": artifact.script})
            elif artifact.extra.get("show", True):
                items.append({"kind": "table", "name": artifact.name, "html": _table_html(artifact.path),
                              "caption": artifact.caption, "script": artifact.script,
                              "path": str(artifact.path)})
        sections.append({"key": key, "title": title, "entries": items,
                         "texts": run.notes.get(f"text:{key}", [])})
    decisions = [{**row, "value": json.dumps(row["value"]) if isinstance(row["value"], tuple) else row["value"]}
                 for row in describe(run.config)]
    return env.get_template("report.html.j2").render(
        config=run.config, provenance=provenance, sections=sections, decisions=decisions,
        claims=claims(run.config, run.tables_dir), discussion=discussion(run.tables_dir), deviations=DEVIATIONS,
        equations=_equations(),
        citation=CITATION, config_json=run.config.to_json())


def build(config: Config, out_dir: Path | str = "reports", cache: Cache | None = None, jobs: int = 1,
          only: list[str] | None = None) -> Path:
    """Run every figure script (or the ``only`` ones), then write the tables, provenance and report."""
    run = Run(config, out_dir, cache, jobs)
    start = time.perf_counter()
    run.save_json(scene_table(config), "scene")
    run.timings["scene"] = time.perf_counter() - start
    for path in figure_scripts():
        if only and not any(path.stem.startswith(name) for name in only):
            continue
        start = time.perf_counter()
        load_script(path).make(run)
        run.timings[f"figure:{path.stem}"] = time.perf_counter() - start
    provenance = collect(config, run.timings, REPO_ROOT)
    atomic_write_text(run.out_dir / "provenance.json", json.dumps(provenance, indent=2, sort_keys=True))
    index = run.out_dir / "index.html"
    atomic_write_text(index, render(run, provenance))
    return index
