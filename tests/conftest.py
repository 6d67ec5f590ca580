import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture(scope="session")
def gl():
    """Skip rendering tests only where no GL backend exists at all, and say so."""
    from replication.sim import GLUnavailableError, check_gl

    try:
        check_gl()
    except GLUnavailableError as error:
        pytest.skip(f"no OpenGL backend on this machine: {error}")
