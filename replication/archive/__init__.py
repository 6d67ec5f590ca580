"""The archive: this version's results in ``results/`` with their manifests (``store``), and the check that a
build reproduces them (``verify``)."""
