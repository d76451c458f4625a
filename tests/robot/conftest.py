"""Fixtures for the robot tests: one headless world and one recorded descriptor library.

The robot tests skip, with the reason, where the ``.[robot]`` extra is not installed
or a system library open3d links is missing (open3d then raises ImportError or
OSError, which ``pytest.importorskip`` would let stop the whole collection).
"""

import pytest

from robot.libraries import import_open3d, import_pybullet


def _require(load, what: str) -> None:
    try:
        load()
    except ModuleNotFoundError as err:
        pytest.skip(
            f"the robot tests need the '.[robot]' extra ({what}: {err})", allow_module_level=True
        )
    except (ImportError, OSError) as err:
        pytest.skip(f"the robot tests cannot load {what}: {err}", allow_module_level=True)


_require(import_pybullet, "pybullet")
_require(import_open3d, "open3d")

from robot.env import shared_library  # noqa: E402
from robot.perception import Recogniser  # noqa: E402
from robot.sim import RobotSim  # noqa: E402


@pytest.fixture(scope="session")
def sim():
    world = RobotSim()
    yield world
    world.close()


@pytest.fixture(scope="session")
def recogniser(sim):
    return Recogniser(shared_library(sim))
