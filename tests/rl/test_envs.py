"""make_env: the one known MuJoCo deprecation warning is dropped, every other warning still prints."""
import mujoco

from wdail_np.rl.envs import QUIET_MUJOCO_WARNINGS, make_env, mujoco_warning_filter


def test_halfcheetah_is_made_without_the_settotalmass_warning(capfd):
    capfd.readouterr()
    make_env("HalfCheetah-v5", seed=0).close()
    out, err = capfd.readouterr()
    assert "settotalmass" not in out + err
    assert mujoco.get_mju_user_warning() is None  # MuJoCo's own handler is back


def test_the_filter_passes_other_warnings_on(capfd):
    seen = []
    warn = mujoco_warning_filter(seen.append)
    warn(QUIET_MUJOCO_WARNINGS[0] + " and will be removed")
    warn("Nan, Inf or huge value in QACC at DOF 0")
    assert seen == ["Nan, Inf or huge value in QACC at DOF 0"]
    mujoco_warning_filter(None)("Nan, Inf or huge value in QACC at DOF 0")
    assert "WARNING: Nan, Inf or huge value in QACC" in capfd.readouterr().err


def test_a_handler_set_before_is_restored():
    def handler(message):
        pass
    mujoco.set_mju_user_warning(handler)
    try:
        make_env("HalfCheetah-v5", seed=0).close()
        assert mujoco.get_mju_user_warning() is handler
    finally:
        mujoco.set_mju_user_warning(None)
