"""The report: figures, tables, the paper's claims beside ours, decisions and provenance, in one HTML file.

It assembles what this build's figure stages made, held in memory, and the
claims computed from this build's results; it reads no file that another
build could have left behind.  Figures are embedded as data URIs, so
``reports/index.html`` opens offline and nothing in it points outside the file.
"""

from __future__ import annotations

import base64
import html
import inspect
import json

import jinja2
import pandas as pd

import replication.value as value_module
import replication.view as view_module
from replication.cache import atomic_write_text
from replication.claims import claims, deviations, discussion
from replication.config import Config, describe
from replication.pipeline import Output, StageContext
from replication.summaries import minimiser_summary, terms_summary

#: The report's sections, in the paper's order, then what goes beyond it.
SECTIONS = [
    ("method", "The method as implemented (Sec. II)"),
    ("simulator", "Humanoid simulator (Sec. III-A, Fig. 3)"),
    ("values", "State values learned by TD (Sec. II-B, III-B, Fig. 4)"),
    ("readings", "What the paper leaves open: two readings, and the rules that chose the default"),
    ("view", "View estimation (Sec. II-C to II-E, III-B, Figs. 5-6)"),
    ("sweeps", "Placements around the table (Figs. 7-8)"),
    ("map", "Beyond the paper: success over a grid of placements"),
    ("mechanism", "Beyond the paper: why TD view estimation falls short, and under which reading it works"),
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


def _data_uri(data: bytes, fmt: str) -> str:
    mime = {"svg": "image/svg+xml", "png": "image/png"}[fmt]
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def _table_html(table: pd.DataFrame, path: str, max_rows: int = 40) -> str:
    note = ""
    if len(table) > max_rows:
        note = f"<p class='note'>First {max_rows} of {len(table)} rows; all rows in <code>{html.escape(path)}</code>.</p>"
        table = table.head(max_rows)
    return table.to_html(index=False, border=0, classes="data", float_format=lambda v: f"{v:.4g}", na_rep="") + note


def render(config: Config, out: Output, provenance: dict, claim_rows: list[dict], paragraphs: list[str]) -> str:
    env = jinja2.Environment(loader=jinja2.PackageLoader("replication", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]))
    sections = []
    for key, title in SECTIONS:
        items = []
        for artifact in out.artifacts:
            if artifact.section != key:
                continue
            if artifact.kind == "figure":
                items.append({"kind": "figure", "name": artifact.name,
                              "src": _data_uri(artifact.data, artifact.path.suffix.lstrip(".")),
                              "caption": artifact.caption, "script": artifact.script})
            elif artifact.show:
                items.append({"kind": "table", "name": artifact.name, "html": _table_html(artifact.data, str(artifact.path)),
                              "caption": artifact.caption, "script": artifact.script, "path": str(artifact.path)})
        sections.append({"key": key, "title": title, "entries": items, "texts": out.texts.get(key, [])})
    decisions = [{**row, "value": json.dumps(row["value"]) if isinstance(row["value"], tuple) else row["value"]}
                 for row in describe(config)]
    return env.get_template("report.html.j2").render(
        config=config, provenance=provenance, sections=sections, decisions=decisions, claims=claim_rows,
        discussion=paragraphs, deviations=deviations(config), equations=_equations(), citation=CITATION,
        config_json=config.to_json())


def write_report(ctx: StageContext, provenance) -> str:
    """The report stage: scene.json, provenance.json and index.html from this build's results and figures."""
    out = ctx.out
    out.json(ctx.result("scene"), "scene")
    values, sweep, view = (ctx.available(name) for name in ("values-summary", "sweep-summary", "view-summary"))
    tables = ctx.available("mechanism-tables")
    minima, terms = (None, None) if tables is None else (minimiser_summary(tables), terms_summary(tables))
    info = provenance()
    atomic_write_text(out.out_dir / "provenance.json", json.dumps(info, indent=2, sort_keys=True))
    index = out.out_dir / "index.html"
    atomic_write_text(index, render(ctx.config, out, info, claims(values, sweep),
                                    discussion(sweep, view, minima, terms)))
    return str(index)
