"""The flat colours of the scene: emission 1 and no specular light make a rendered pixel exactly its rgba, so the
colour thresholds of :mod:`replication.model.perception` are exact.  Plain data, so that perception can use them
without loading the simulator."""

COLOURS = {
    "red": (1.0, 0.0, 0.0, 1.0),
    "green": (0.0, 1.0, 0.0, 1.0),
    "blue": (0.0, 0.0, 1.0, 1.0),
    "palm": (1.0, 1.0, 0.0, 1.0),
}
