"""The report: the HTML page that puts the paper's claims beside ours, its prose, templates, provenance and
citation.  It receives the studies' results and the build's verification as values."""
