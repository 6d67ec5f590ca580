"""The report: the paper's claims beside ours, figures, tables, decisions and provenance, in one HTML file.

It assembles what this build's figure stages made, held in memory, and the
claims computed from this build's results; it reads no file that another
build could have left behind.  Figures are embedded as data URIs and the
decisions (``docs/decisions.md``) and figure scripts are shipped inside it,
so ``reports/index.html`` opens offline; its only links out of the page are
to the CSV files this build wrote beside it.  A reader meets the verdicts
and Fig. 8 first, then a table of contents and the sections in the paper's
order.  Every "decision N" links to its entry.
"""

from __future__ import annotations

import base64
import html
import inspect
import json
import math
import re
from pathlib import Path

import jinja2
import markdown
import markupsafe
import pandas as pd

import replication.model.value as value_module
import replication.model.view as view_module
from replication.config import REPLICATION_FIELDS, Config, describe
from replication.engine.cache import atomic_write_text
from replication.engine.output import Output, svg_size
from replication.engine.pipeline import StageContext
from replication.report.citation import citations
from replication.report.prose import (
    discussion,
    imitation_check,
    pattern_sentences,
    plain_summary,
    readings_definition,
    rules_text,
    summary_sentences,
    verdict_lines,
)
from replication.studies import SECTIONS, findings_sections, simulator
from replication.studies.claims import SCRIPT as CLAIMS_SCRIPT
from replication.studies.claims import SECTION as CLAIMS_SECTION
from replication.studies.claims import Evidence, claims, claims_table, criteria_text, paper_limits

#: The method as implemented: each equation of the paper and the function that computes it.
EQUATIONS = [
    ("eq. (4)", "TD error of the state value: Delta V(s_t) = r_t + gamma V(s_{t+1}) - V(s_t)", value_module.td_error),
    ("eq. (3)", "state-value update: V(s_t) <- V(s_t) + alpha Delta V(s_t)", value_module.td_update),
    ("Sec. II-D, F_hash", "image position to one of the {grid} x {grid} states", value_module.StateGrid.hash),
    ("eq. (5), Sec. II-E", "view estimation: d_x = T o_x with the affine T", view_module.apply_affine),
    ("eq. (8)", "state value interpolated linearly between cell centres", value_module.StateGrid.interpolate),
    ("eq. (6)", "estimated TD error along an observed demonstration", view_module.td_errors),
    ("eq. (9)", "central differences of |TD error| over the twelve perturbed phi_ij", view_module.step_gradients),
    ("eq. (7)", "phi_ij <- phi_ij - beta d|Delta V|/d phi_ij", view_module.update),
]


def _equations(config: Config) -> list[dict]:
    rows = []
    for ref, text, function in EQUATIONS:
        rows.append({"ref": ref, "text": text.replace("{grid}", str(config.value.grid)),
                     "name": f"{function.__module__}.{function.__qualname__}", "source": inspect.getsource(function)})
    return rows


#: Each findings stage, and the section whose text its template (``templates/sections/<name>.html.j2``, the stage's
#: name less ``findings-``) gives, in the order the section states them.
FINDINGS_SECTIONS = findings_sections()


def environment() -> jinja2.Environment:
    """The report's templates, with ``fmt`` formatting a number by a Python format spec (as an f-string would) and
    the test ``finite`` (a number that is neither NaN nor infinite)."""
    env = jinja2.Environment(loader=jinja2.PackageLoader("replication.report", "templates"),
                             autoescape=jinja2.select_autoescape(["html", "j2"]))
    env.filters["fmt"] = lambda value, spec: format(value, spec)
    env.tests["finite"] = lambda value: isinstance(value, int | float) and math.isfinite(value)
    return env


def findings_texts(env: jinja2.Environment, section: str, findings: dict) -> list[str]:
    """A section's findings in sentences, by their templates (``findings``: by stage, those this build made)."""
    return [env.get_template(f"sections/{stage.removeprefix('findings-')}.html.j2").render(f=findings[stage])
            for stage, key in FINDINGS_SECTIONS.items() if key == section and findings.get(stage) is not None]


#: The figure that carries the result, shown beside the claims at the top.
HEADLINE = "fig8_success"
#: Fig. 8 (a, b) drawn small for the verdict box on the first screen; linked to the headline, not numbered.
THUMBNAIL = "fig8_marks"
#: The sections that follow the paper (shown open); every section beyond the paper is folded, with a summary line,
#: and opens from the contents, the figure index or any link into it.
OPEN_SECTIONS = ("method", "simulator", "values", "readings", "view", "sweeps")
#: Figures of an open section shown folded, with a summary line: the readings of Fig. 7 beside the default's.
FOLDED_FIGURES = ("fig7_trajectories_literal", "fig7_trajectories_footnote")
#: Tables longer than this are folded, with a link to their CSV.
FOLD_ROWS = 15
#: docs/decisions.md, shipped in the package (``assets/`` links to it, so a wheel carries a copy).
DECISIONS = Path(__file__).resolve().parent / "assets" / "decisions.md"


def natural_width(data: bytes, fmt: str) -> int:
    """A figure's natural width [CSS px]: an SVG's width in pt at 96 px to 72 pt; a PNG's pixels."""
    if fmt == "svg":
        return round(svg_size(data)[0] * 4 / 3)
    return int.from_bytes(data[16:20], "big")  # the PNG's IHDR width


def element_id(kind: str, name: str) -> str:
    """The page's id of a figure or table: a table's is ``table-<name>``; a figure's is its name, or
    ``figure-<name>`` where a section has that key, so that no two elements share an id."""
    if kind == "table":
        return f"table-{name}"
    return f"figure-{name}" if name in dict(SECTIONS) else name


def _figure_item(out: Output, artifact, caption, alt, numbers: dict[str, str]) -> dict:
    fmt = artifact.path.suffix.lstrip(".")
    return {"kind": "figure", "name": artifact.name, "id": element_id("figure", artifact.name),
            "caption": caption(artifact), "number": numbers.get(artifact.name, ""), "alt": alt(artifact),
            "src": _data_uri(artifact.data, fmt), "natural": natural_width(artifact.data, fmt),
            "made": _made_by(out, artifact), "folded": artifact.name in FOLDED_FIGURES,
            "what": alt(artifact).split(";")[0].rstrip(".")}


def _data_uri(data: bytes, fmt: str) -> str:
    mime = {"svg": "image/svg+xml", "png": "image/png"}[fmt]
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def _table_html(table: pd.DataFrame) -> str:
    return table.to_html(index=False, border=0, classes="data", float_format=lambda v: f"{v:.4g}", na_rep="")


def _entries(out: Output, key: str, caption, alt, numbers: dict[str, str]) -> list[dict]:
    items = []
    for artifact in out.artifacts:
        if artifact.section != key or artifact.name in (HEADLINE, THUMBNAIL):
            continue
        csv = artifact.path.relative_to(out.out_dir).as_posix() if artifact.kind == "table" else None
        if artifact.kind == "figure":
            items.append(_figure_item(out, artifact, caption, alt, numbers))
        elif artifact.show:
            items.append({"kind": "table", "name": artifact.name, "id": element_id("table", artifact.name),
                          "caption": caption(artifact), "csv": csv,
                          "rows": len(artifact.data), "folded": len(artifact.data) > FOLD_ROWS,
                          "html": _table_html(artifact.data), "script": artifact.script})
    # the figures first, each table after them: a study writes its tables before the figures that draw them
    return sorted(items, key=lambda item: item["kind"] != "figure")


def _made_by(out: Output, artifact) -> dict:
    """What made a figure: script, perception, seeds, configuration, the tables it draws on, its file, and the
    command that rebuilds it alone."""
    tables = {a.name: a.path.relative_to(out.out_dir).as_posix() for a in out.artifacts if a.kind == "table"}
    return {"script": artifact.script, "anchor": _script_anchor(artifact.script), "perception": artifact.perception,
            "seeds": artifact.seeds, "config": out.config_hash,
            "tables": [(name, tables[name]) for name in artifact.tables if name in tables],
            "file": artifact.path.relative_to(out.out_dir).as_posix(),
            "rebuild": f"python -m replication figures --only {Path(artifact.script).stem}"}


#: The paper's figures, by the name of the file a script writes; every other figure is numbered S1, S2, ... in the
#: order the report shows it.
PAPER_FIGURES = {"fig3_viewer": "Fig. 3", "fig4_values": "Fig. 4", "fig5_view": "Fig. 5", "fig6_view": "Fig. 6",
                 "fig7_trajectories": "Fig. 7", "fig7_trajectories_literal": "Fig. 7, paper-literal",
                 "fig7_trajectories_footnote": "Fig. 7, footnote-3 view", "fig8_success": "Fig. 8",
                 "fig8_thresholds": "Fig. 8, every threshold"}


def _figure_order(number: str) -> tuple:
    """The paper's figures first, by number, then S1, S2, ..."""
    digits = re.search(r"\d+", number)
    return ("S" in number, int(digits.group(0)) if digits else 0, number)


def figure_numbers(out: Output) -> dict[str, str]:
    """Every figure's number: the paper's by name, the others S1, S2, ... in the order of the report's sections."""
    numbers, extra = {}, 0
    figures = [a for a in out.artifacts if a.kind == "figure" and a.name != THUMBNAIL]
    for key, _ in SECTIONS:
        for artifact in (a for a in figures if a.section == key):
            if artifact.name in PAPER_FIGURES:
                numbers[artifact.name] = PAPER_FIGURES[artifact.name]
            else:
                extra += 1
                numbers[artifact.name] = f"Fig. S{extra}"
    return numbers


def figure_index(out: Output, numbers: dict[str, str], alt) -> list[dict]:
    """Every figure by number, the paper's first: its anchor, number, and what it shows (its alt text up to the
    first semicolon, without the headline number that follows)."""
    figures = {a.name: a for a in out.artifacts if a.kind == "figure"}
    return [{"name": element_id("figure", name), "number": number,
             "what": alt(figures[name]).split(";")[0].rstrip(".")}
            for name, number in sorted(numbers.items(), key=lambda kv: _figure_order(kv[1]))]


def section_tables(out: Output, key: str) -> list[str]:
    """Every table file a section's scripts wrote, shown or not, and its other data files (scene.json), relative
    to the report."""
    paths = [a.path for a in out.artifacts if a.kind == "table" and a.section == key] + out.files.get(key, [])
    return [path.relative_to(out.out_dir).as_posix() for path in paths]


def commits_line(verification, build_commit: str | None) -> str:
    """Which commit made the archive and which made this build, in one sentence (HTML): the two differ whenever
    commits since the archive changed code but no archived table."""
    build = f"this build is commit <code>{html.escape((build_commit or 'unknown')[:12])}</code>"
    archived = str(verification.manifest.get("git_commit") or "")[:12]
    if not archived:
        return f"No archive compares with this build; {build}."
    same = archived == (build_commit or "")[:12]
    tail = ("" if same or not verification.ok else
            ": the commits between them changed none of the archived tables")
    return f"Archive made at commit <code>{html.escape(archived)}</code>; {build}{tail}."


def _script_anchor(script: str) -> str:
    return "script-" + Path(script).stem


def headline(out: Output, caption, alt, numbers: dict[str, str], name: str = HEADLINE) -> dict | None:
    """The figure ``name`` (the headline by default, or its thumbnail) as the page shows it, if this build made it."""
    for artifact in out.artifacts:
        if artifact.name == name and artifact.kind == "figure":
            return _figure_item(out, artifact, caption, alt, numbers)
    return None


def _fold_summary(entries: list[dict]) -> str:
    """The one line a folded section shows: what opening it shows."""
    figures = [e["number"] for e in entries if e["kind"] == "figure"]
    tables = sum(e["kind"] == "table" for e in entries)
    parts = ([f"{'Figs.' if len(figures) > 1 else 'Fig.'} {', '.join(f.removeprefix('Fig. ') for f in figures)}"]
             if figures else []) + ([f"{tables} table{'s' if tables != 1 else ''}"] if tables else [])
    return "Open the section" + (f": {' and '.join(parts)}, with its findings" if parts else "")


def deviations(config: Config) -> list[dict]:
    """One row per configuration field that departs from or adds to the paper: a numbered decision, or an open
    choice whose effect the report shows; with its current value and its evidence."""
    rows = []
    for row in describe(config):
        if "decision" in row["source"] or row.get("evidence"):
            rows.append({"field": f"{row['section']}.{row['name']}", "value": _value(row["value"]),
                         "source": row["source"], "what": row["reason"], "evidence": row.get("evidence") or ""})
    return rows


def _value(value) -> str:
    return json.dumps(value) if isinstance(value, tuple) else str(value)


_DECISION = re.compile(r"\b(decisions?)\s+(\d+(?:(?:\s*,\s*|\s+and\s+)\d+)*)")


def link_decisions(page: str) -> str:
    """Make every "decision N" (and "decisions N, M and K") in the page's text link to its entry; leaves tags,
    links, code and listings alone."""
    out, skip = [], 0
    for part in re.split(r"(<[^>]+>)", page):
        if part.startswith("<"):
            tag = re.match(r"</?\s*(\w+)", part)
            if tag and tag.group(1).lower() in ("a", "pre", "code", "script", "style", "title", "summary"):
                skip += -1 if part.startswith("</") else (0 if part.endswith("/>") else 1)
            out.append(part)
        elif skip > 0:
            out.append(part)
        else:
            out.append(_DECISION.sub(_decision_links, part))
    return "".join(out)


def _decision_links(match: re.Match) -> str:
    word, numbers = match.group(1), match.group(2)
    linked = re.sub(r"\d+", lambda m: f'<a href="#decision-{m.group(0)}">{m.group(0)}</a>', numbers)
    return f"{word} {linked}"


def decisions_html() -> str:
    return markdown.markdown(DECISIONS.read_text(), extensions=["attr_list"])


def render(config: Config, out: Output, provenance: dict, claim_rows: list[dict], paragraphs: list[str],
           scripts: dict[str, str] | None = None, verification=None,
           patterns: list[str] | None = None, findings: dict | None = None) -> str:
    """The page; ``findings`` are the findings this build computed, by stage; ``verification`` is the build's
    :class:`replication.archive.verify.Verification`, which the build (not the report) computes."""
    env, findings = environment(), findings or {}

    plain = plain_summary(claim_rows, paper_limits(config))
    short = {stage.removeprefix("findings-"): value for stage, value in findings.items() if value is not None}

    def caption(artifact) -> str:
        """A caption is a template that begins with what the figure shows, its numbers from the configuration, the
        script's values, the findings this build made (``f``) and the claims' counts (``plain``), rendered as plain
        text: the page escapes it once, where it is placed (escaped here as well, an apostrophe showed as &#39;)."""
        template = env.from_string("{% autoescape false %}" + artifact.caption + "{% endautoescape %}")
        return template.render(config=config, f=short, plain=plain, **artifact.values)

    def alt(artifact) -> str:
        """What a figure shows, in a sentence with its headline number: the script's ``alt`` template, rendered
        with the configuration, the script's values, the findings this build made (``f``, by section name) and
        the claims' counts (``plain``)."""
        if not artifact.alt:
            return ""
        # rendered escaped (a string template autoescapes), so marked safe for the attribute it goes into
        return markupsafe.Markup(env.from_string(artifact.alt).render(config=config, f=short, plain=plain,
                                                                      **artifact.values))

    numbers = figure_numbers(out)
    sections = [{"key": key, "title": title, "entries": _entries(out, key, caption, alt, numbers),
                 "texts": [*out.texts.get(key, []), *findings_texts(env, key, findings)],
                 "tables": section_tables(out, key)}
                for key, title in SECTIONS]
    sections = [s for s in sections if s["entries"] or s["texts"] or s["tables"] or s["key"] == "method"]
    top = headline(out, caption, alt, numbers)
    for section in sections:
        section["open"] = section["key"] in OPEN_SECTIONS
        section["summary"] = _fold_summary(section["entries"])
        if top and section["key"] == "sweeps":
            section["texts"] = [f"<p>Fig. 8, the figure that carries the result, is at the <a href='#{HEADLINE}'>top "
                                "of the report</a>.</p>", *section["texts"]]
    parameters = [{**row, "value": _value(row["value"])} for row in describe(config)]
    page = env.get_template("report.html.j2").render(
        config=config, provenance=provenance, sections=sections, parameters=parameters, claims=claim_rows,
        figure_index=figure_index(out, numbers, alt),
        plain=plain,
        sentences=summary_sentences(config, claim_rows), claim_rules=rules_text(config), criteria=criteria_text(config), patterns=patterns or [],
        discussion=paragraphs, deviations=deviations(config), equations=_equations(config), citation=citations(),
        verification=verification, rules=verification.rules() if verification else [], replication_fields=REPLICATION_FIELDS,
        commits=commits_line(verification, provenance.get("git_commit")) if verification else "",
        config_json=config.to_json(), headline=top, decisions=decisions_html(), fold_rows=FOLD_ROWS,
        thumbnail=headline(out, caption, alt, numbers, THUMBNAIL),
        verdict=verdict_lines(claim_rows, paper_limits(config)), readings=readings_definition(config),
        scripts=[{"name": name, "anchor": _script_anchor(name), "source": source}
                 for name, source in (scripts or {}).items()])
    return link_decisions(page)


def _evidence(config: Config, sweep, imitation, validity=None) -> Evidence | None:
    """The per-seed results the claims' noise is computed from (decision 26), where this build made them."""
    if sweep is None or imitation is None:
        return None
    from replication.seeding import stage_rng

    functional = None if validity is None else validity.episodes.assign(success=validity.episodes.functional)
    return Evidence(sweep.table(), imitation.episodes, config.evaluation.bootstrap,
                    lambda *names: stage_rng(config, "bootstrap", *names), functional)


def write_report(ctx: StageContext, provenance, check, scripts: dict[str, str] | None = None) -> str:
    """The report stage: scene.json, provenance.json, verification.json and index.html from this build's results
    and figures.  ``check(config_hash, tables, written, archived)`` is the verification the build hands in: it
    compares the tables this build wrote with the archive of its kind and returns the typed verdict the page
    shows.  Last, the build's files are swapped into the output folder (:meth:`Output.publish`)."""
    out = ctx.out
    scene = out.json(ctx.result("scene"), "scene", section=simulator.SECTION)
    values, sweep, view = (ctx.available(name) for name in ("values-summary", "sweep-summary", "view-summary"))
    imitation, thresholds = ctx.available("imitation-tables"), ctx.available("threshold-tables")
    mechanism = ctx.available("mechanism-summaries")
    minima, terms = (None, None) if mechanism is None else (mechanism.minima, mechanism.terms)
    info = provenance()
    atomic_write_text(out.out_dir / "provenance.json", json.dumps(info, indent=2, sort_keys=True))
    validity = ctx.available("validity-tables")
    claim_rows = claims(values, sweep, None if imitation is None else imitation.summary,
                        _evidence(ctx.config, ctx.available("sweep"), imitation, validity),
                        ctx.config.evaluation.imitation_bound, paper_limits(ctx.config),
                        None if validity is None else validity.validity, None if validity is None else validity.summary)
    if sweep is not None:
        out.table(claims_table(claim_rows), "claims", section=CLAIMS_SECTION, script=CLAIMS_SCRIPT,
                  show=False, caption="Every claim's answer under every reading and question, with its margin and "
                                      "the share of seed resamples that give another answer (decision 26).")
    written = [a.path.name for a in out.artifacts if a.kind == "table"] + [scene.name]
    archived = [a.path.name for a in out.artifacts if a.kind == "table" and a.archived]
    checked = check(info["config_hash"], out.out_dir / "tables", written, archived)
    atomic_write_text(out.out_dir / "verification.json", checked.to_json())
    index = out.out_dir / "index.html"
    patterns = [] if thresholds is None else pattern_sentences(ctx.config, thresholds.pattern)
    if imitation is not None:
        patterns = [imitation_check(ctx.config, imitation.policies, imitation.summary, sweep), *patterns]
    findings = {stage: ctx.available(stage) for stage in FINDINGS_SECTIONS}
    out.drawn()  # the figures drawn aside while the build went on (Output.draw_aside), before the page shows them
    atomic_write_text(index, render(ctx.config, out, info, claim_rows, discussion(sweep, view, minima, terms),
                                    scripts, checked, patterns, findings))
    return str(out.publish() / index.name)  # the build's files, swapped into the output folder together
