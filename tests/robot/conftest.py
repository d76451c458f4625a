"""Fixtures for the robot tests: one headless world and one recorded descriptor library.

The robot tests skip, with the reason, where the ``.[robot]`` extra is not installed
or a system library open3d links is missing (open3d then raises ImportError or
OSError, which ``pytest.importorskip`` would let stop the whole collection).
"""

import pytest

from robot.libraries import import_open3d, import_pybullet


def _unavailable_reason() -> str | None:
    """Why the robot's libraries cannot load here, or None when they can."""
    for load, what in ((import_pybullet, "pybullet"), (import_open3d, "open3d")):
        try:
            load()
        except ModuleNotFoundError as err:
            return f"the robot tests need the '.[robot]' extra ({what}: {err})"
        except (ImportError, OSError) as err:
            return f"the robot tests cannot load {what}: {err}"
    return None


UNAVAILABLE = _unavailable_reason()


class _SkippedModule(pytest.Module):
    """A test module reported as skipped, with the reason, without being imported.

    ``pytest.skip(allow_module_level=True)`` raised in this conftest works when the
    whole suite runs but is an error when ``pytest tests/robot`` loads the conftest
    first; replacing each module's collector works in both cases.
    """

    def collect(self):
        pytest.skip(UNAVAILABLE, allow_module_level=True)


def pytest_pycollect_makemodule(module_path, parent):
    if UNAVAILABLE is not None:
        return _SkippedModule.from_parent(parent, path=module_path)
    return None


@pytest.fixture(scope="session")
def sim():
    from robot.sim import RobotSim

    world = RobotSim()
    yield world
    world.close()


@pytest.fixture(scope="session")
def recogniser(sim):
    from robot.env import shared_library
    from robot.perception import Recogniser

    return Recogniser(shared_library(sim))
