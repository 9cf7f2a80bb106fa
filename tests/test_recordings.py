"""Push recordings: argument checks, frame counts and shapes, the GIF writer, and the rollout they replay."""
import math
import os
from pathlib import Path

import jax
import numpy as np
import pytest
from PIL import Image

from vs_paper import evaluate, go2, pipeline, ppo, protocol_jobs, recordings, worker_pool

POLICIES = Path(__file__).resolve().parent.parent / "data" / "policies"

GL = recordings.gl_problem()
needs_gl = pytest.mark.skipif(GL is not None, reason=f"no offscreen GL context here: {GL}")


def _still(T=6, push_at=(2, 3)):
    """A standing robot for ``T`` steps with a 200 N push toward +y during steps ``push_at``."""
    qpos = np.tile(go2.DEFAULT_QPOS, (T, 1)).astype(np.float64)
    push = np.zeros((T, 2))
    push[list(push_at), 1] = 200.0
    return {"qpos": qpos, "push": push, "fell": False, "fall_time": math.nan}


def test_bad_modes_and_push_are_refused_before_any_work():
    with pytest.raises(ValueError, match="unknown mode.*'P30'.*valid"):
        recordings.check_modes(["PLS", "P30"])
    with pytest.raises(ValueError, match="no modes"):
        recordings.check_modes([])
    assert recordings.check_modes("PLS_blind") == ("PLS_blind",)
    with pytest.raises(ValueError, match="unknown mode"):
        pipeline.record_push(modes=("XYZ",))
    for bad in (0.0, -200.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="force"):
            pipeline.record_push(force=bad)
    with pytest.raises(ValueError, match="angle"):
        pipeline.record_push(angle_deg=math.nan)
    with pytest.raises(ValueError, match="before"):
        pipeline.record_push(before=4.0, push_time=3.0)


def test_a_grouping_of_ones_own_is_a_mode_where_its_policy_folder_is(tmp_path, capsys, monkeypatch):
    """A mode only a policy's meta.json defines (not registered here) passes the check where its folder
    exists under the policy root; the recording step then goes on to look for its policies (none here)."""
    monkeypatch.setattr(recordings, "gl_problem", lambda: None)  # as where GL exists: on to the policies
    with pytest.raises(ValueError, match=f"unknown mode.*'FRONT_REAR'.*or a policy folder under {tmp_path}"):
        recordings.check_modes(["PLS", "FRONT_REAR"], tmp_path)
    (tmp_path / "FRONT_REAR").mkdir()
    assert recordings.check_modes(["PLS", "FRONT_REAR"], tmp_path) == ("PLS", "FRONT_REAR")
    with pytest.raises(ValueError, match="unknown mode"):
        recordings.check_modes(["FRONT_REAR"])  # no policy root: registered modes only
    assert pipeline.record_push(tmp_path, tmp_path / "out", modes=("FRONT_REAR",)) is None
    assert "No trained policy for ['FRONT_REAR']" in capsys.readouterr().out
    assert not (tmp_path / "out").exists()


def test_outcome_text():
    assert recordings.outcome_text(False, math.nan, 3.0) == "recovered"
    assert recordings.outcome_text(True, 3.64, 3.0) == "fell at 3.64 s"
    assert recordings.outcome_text(True, 1.2, 3.0) == "fell at 1.20 s, before the push"


def test_grid_and_gif_without_gl(tmp_path):
    rng = np.random.default_rng(0)
    panels = [rng.integers(0, 255, (4, 30, 40, 3), dtype=np.uint8) for _ in range(5)]
    g = recordings.grid(panels, [f"t = {i}" for i in range(4)])
    assert g.shape == (4, recordings.HEADER + 2 * 30, 3 * 40, 3)  # 5 panels -> 3 columns, 2 rows
    np.testing.assert_array_equal(g[:, recordings.HEADER + 30:, 80:], 0)  # the empty sixth cell
    with pytest.raises(ValueError, match="captions"):
        recordings.grid(panels, ["only one"])
    # few colours: the palette holds them all, so the decoded GIF must equal the frames exactly, which
    # checks that "unchanged pixels transparent" composes back into the full frames
    frames = np.zeros((5, 20, 24, 3), np.uint8)
    for i in range(5):
        frames[i, :, : 4 * (i + 1)] = (200, 30, 30)
    p = recordings.save_gif(frames, tmp_path / "x.gif", [40, 40, 160, 40, 40], colors=8)
    im = Image.open(p)
    assert im.n_frames == 5
    for i in range(5):
        im.seek(i)
        assert im.info["duration"] == (160 if i == 2 else 40)
        np.testing.assert_array_equal(np.asarray(im.convert("RGB")), frames[i])
    with pytest.raises(ValueError, match="durations"):
        recordings.save_gif(frames, tmp_path / "y.gif", [40])


@needs_gl
def test_render_panel_frames_and_push_arrow():
    r = _still()
    f = recordings.render_panel(r["qpos"], r["push"], [0, 2, 4], size=(64, 48))
    assert f.shape == (3, 48, 64, 3) and f.dtype == np.uint8
    def red(x):
        return ((x[..., 0] > 150) & (x[..., 1] < 80) & (x[..., 2] < 80)).sum()
    assert red(f[1]) > 5 and red(f[0]) == 0 and red(f[2]) == 0  # the arrow only while the force acts
    with pytest.raises(ValueError, match="outside"):
        recordings.render_panel(r["qpos"], r["push"], [6], size=(64, 48))
    with pytest.raises(ValueError, match="push"):
        recordings.render_panel(r["qpos"], r["push"][:3], [0], size=(64, 48))


@needs_gl
def test_push_recording_frame_count_and_timing(tmp_path):
    rolls = {"PLS": _still(T=10, push_at=(4, 5)), "IJS": _still(T=10, push_at=(4, 5))}
    p = recordings.push_recording(rolls, tmp_path / "c.gif", push_time=0.1, caption="test", start_time=0.04, every=2,
                        size=(48, 36))
    im = Image.open(p)
    assert im.n_frames == 4 and im.size == (2 * 48, recordings.HEADER + 36)  # steps 2, 4, 6, 8 side by side
    durations = []
    for i in range(im.n_frames):
        im.seek(i)
        durations.append(im.info["duration"])
    assert durations == [40, 40 * recordings.PUSH_SLOWDOWN, 40, 40]
    with pytest.raises(ValueError, match="every"):
        recordings.push_recording(rolls, tmp_path / "d.gif", 0.1, "test", every=0)


@needs_gl
def test_the_recording_rendered_beside_the_trials_has_the_bytes_of_one_rendered_here(tmp_path):
    """The push step renders its recording in a worker beside the trials, on one llvmpipe thread
    (push_recording_beside): the GIF has the bytes of the one rendered in this process."""
    args = pipeline._push_recording_args(POLICIES, tmp_path / "here", ("PLS", "IJS"), push_time=0.2, before=0.2,
                                         after=0.2)
    assert list(args[0]) == ["PLS", "IJS"] and args[1] == tmp_path / "here" / "push_clips.gif"
    here = protocol_jobs.push_recording(*args)
    there, pid = worker_pool.run_jobs([(protocol_jobs.push_recording_beside, args[0], tmp_path / "there.gif", *args[2:]),
                                     (os.getpid,)], workers=2)
    assert pid != os.getpid() and "LP_NUM_THREADS" not in os.environ
    assert there.read_bytes() == here.read_bytes() and Image.open(here).n_frames == 10


def test_push_rollout_records_the_push_and_holds_the_fall():
    standing = ppo.init_params(jax.random.PRNGKey(0), 52, 63, 16, actor_out_scale=0.0)
    r = evaluate.push_rollout("PLS", standing, force=3000.0, angle_deg=90.0, push_step=5, seconds=1.0)
    assert r["qpos"].shape == (50, 19) and r["push"].shape == (50, 2) and r["t"][0] == pytest.approx(0.02)
    acting = np.nonzero(np.linalg.norm(r["push"], axis=1))[0]
    np.testing.assert_array_equal(acting, np.arange(5, 10))  # 0.1 s from step 5
    np.testing.assert_allclose(r["push"][5], [0.0, 3000.0], atol=1e-3)  # 90 deg = +y
    assert r["fell"] and 0.1 < r["fall_time"] < 1.0
    i = int(np.argmax(r["t"] >= r["fall_time"]))
    np.testing.assert_array_equal(r["qpos"][i:], np.broadcast_to(r["qpos"][i], r["qpos"][i:].shape))
    with pytest.raises(ValueError, match="push_step"):
        evaluate.push_rollout("PLS", standing, push_step=100, seconds=1.0)
    with pytest.raises(ValueError, match="force"):
        evaluate.push_rollout("PLS", standing, force=-1.0)
