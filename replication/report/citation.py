"""How to cite the package and the paper: BibTeX and a line of text, generated from ``CITATION.cff``.

The package's entry is cffconvert's BibTeX of the file (with a key and the version added); the paper's is built
from the file's reference to it, since cffconvert writes only the root work, and only as ``@misc``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: The repository's CITATION.cff, shipped in the package (``assets/`` links to it, so a wheel carries a copy).
CITATION_FILE = Path(__file__).resolve().parent / "assets" / "CITATION.cff"


@dataclass(frozen=True)
class Citations:
    text: str  # one line, APA-like, for the package
    package_bibtex: str
    paper_bibtex: str
    version: str
    date_released: str
    doi: str | None


def _names(authors: list[dict]) -> str:
    return " and ".join(f"{a['family-names']}, {a['given-names']}" if "family-names" in a else "{" + a["name"] + "}"
                        for a in authors)


def _key(authors: list[dict], year: object, title: str) -> str:
    first = authors[0].get("family-names") or authors[0]["name"].split()[-1]
    word = next((w for w in title.lower().replace("'", " ").split() if len(w) > 3 and w.isalpha()), "work")
    return f"{first.lower()}{year}{word}"


def citations(path: Path = CITATION_FILE) -> Citations:
    """The citations of ``path`` (the repository's ``CITATION.cff`` by default)."""
    from cffconvert import Citation

    citation = Citation(path.read_text())
    cff = citation.cffobj
    year = str(cff["date-released"])[:4]
    bibtex = citation.as_bibtex().strip()
    package_key = "replication" + year + "takahashi"
    bibtex = bibtex.replace("@misc{YourReferenceHere,", "@misc{" + package_key + ",", 1)
    for author in cff["authors"]:  # an entity, not a person: brace it so BibTeX keeps the name whole
        if "name" in author:
            bibtex = bibtex.replace(f"{{{author['name']}}}", f"{{{{{author['name']}}}}}")
    if not bibtex.endswith("\n}"):
        raise ValueError(f"{path}: cffconvert wrote BibTeX of an unexpected shape: {bibtex!r}")
    bibtex = bibtex[:-2] + f",\nnote = {{Version {cff['version']}}}\n}}"
    paper = next(r for r in cff.get("references", []) if r.get("type") == "conference-paper")
    paper_bibtex = (f"@inproceedings{{{_key(paper['authors'], paper['year'], paper['title'])},\n"
                    f"author = {{{_names(paper['authors'])}}},\n"
                    f"title = {{{paper['title']}}},\n"
                    f"booktitle = {{{paper['collection-title']}}},\n"
                    f"year = {{{paper['year']}}}\n}}")
    return Citations(citation.as_apalike().strip(), bibtex, paper_bibtex, str(cff["version"]),
                     str(cff["date-released"]), cff.get("doi"))
