"""``ccfg figure``: every figure command is there; a bad simulator is refused before any work."""

from typer.testing import CliRunner

from ccfg.service.cli import app


def test_figure_commands_and_a_bad_simulator():
    res = CliRunner().invoke(app, ["figure", "--help"])
    assert res.exit_code == 0 and all(c in res.output for c in ("grasps", "pregrasps", "simulation"))
    res = CliRunner().invoke(app, ["figure", "simulation", "--simulator", "gazebo"])
    assert res.exit_code == 2 and "must be pybullet or mujoco" in res.output
