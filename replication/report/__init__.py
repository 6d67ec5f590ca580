"""The report: summaries of the results, the claims and their verdict rules, the findings that say in sentences
what the tables show, provenance, the citation, and the HTML page."""
