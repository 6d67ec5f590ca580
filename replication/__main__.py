from replication.cli import console

console()
