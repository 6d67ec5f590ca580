"""``python -m replication``: the command line (:mod:`replication.cli`)."""

from replication.cli import console

console()
