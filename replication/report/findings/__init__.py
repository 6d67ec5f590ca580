"""The findings layer: for each section of the report, a typed object of what the results say (numbers, verdicts,
named reasons), computed in a stage from the build's tables and results.  The section's template
(``replication/report/templates/sections/<section>.html.j2``) turns it into sentences; figure scripts only draw.

A section's findings stage is ``findings-<section>`` (:data:`replication.engine.stages.STAGES`); a figure script
names the one its section needs in ``FINDINGS``, so that a build that makes the figure also states its findings.
"""
