"""The human-at-the-wheel session and panel."""

import gymnasium as gym
import numpy as np
import pytest

import mergelab  # noqa: F401
from mergelab.core import actions as A
from mergelab.sim.human_driver import DriveSession, drive
from mergelab.agents.policies import GapMergePolicy
from mergelab.ui.widgets.drive_panel import DrivePanel


def test_panel_step_gives_the_same_trajectory_as_stepping_the_env():
    actions = [A.FASTER, A.IDLE, A.IDLE, A.FASTER, A.IDLE, A.IDLE, A.IDLE, A.LEFT, A.IDLE, A.SLOWER, A.IDLE]
    panel = DrivePanel(density="low", seed=3)
    infos = [panel.press(a) for a in actions]
    env = gym.make("mergelab/OnRampMerge-v0", config={"density": "low"})
    env.reset(seed=3)
    direct = []
    for a in actions:
        obs, r, te, tr, info = env.step(a)
        direct.append((obs, info))
        if te or tr:
            break
    assert len(panel.session.actions) == len(direct)  # the panel stops deciding where the episode ends
    assert all(info == infos[len(direct) - 1] for info in infos[len(direct):])  # later presses: the last info
    for (obs, info), pinfo in zip(direct, infos):
        assert info["time"] == pinfo["time"] and info["cost"] == pinfo["cost"]
    np.testing.assert_array_equal(panel.session.obs, direct[len(panel.session.actions) - 1][0])
    tr = panel.session.trajectory()
    # ten simulation steps per second: five per decision
    assert len(tr.t) == 5 * len(panel.session.actions)
    np.testing.assert_allclose(tr.x[-1], env.unwrapped.vehicle.position[0], atol=3.0)
    assert np.all(np.abs(tr.acceleration) <= 0.5 * 9.81 + 1e-9)
    assert np.all(np.abs(tr.steering) <= np.pi / 8 + 1e-9)


def test_drive_records_the_merge_time_of_a_scripted_human():
    tr = drive(GapMergePolicy(), seed=0, density="low")
    assert tr.success and tr.merge_time is not None and 0 < tr.merge_time < tr.duration
    assert tr.actions and len(tr.t) == 5 * len(tr.actions)


def test_stepping_after_the_end_is_refused():
    s = DriveSession(density="low")
    with pytest.raises(RuntimeError, match="reset"):
        s.step(A.IDLE)
    s.reset(1)
    while not s.done:
        s.step(A.IDLE)
    with pytest.raises(RuntimeError, match="reset"):
        s.step(A.IDLE)
    s.reset(2)
    with pytest.raises(ValueError, match="UPWARD"):
        s.step("UPWARD")
