"""The recorded rollout and its offline replay page."""

from __future__ import annotations

import base64
import re

import numpy as np
import pytest
import umsgpack

from backend.simulation._replay import NAMESPACE_URLS, Recorder, Recording, write_replay_html
from backend.simulation._vecenv import TaskVecEnv
from tests.simulation.learn_tiny_task import TinyTask


@pytest.fixture(scope="module")
def recording():
    env = TaskVecEnv(TinyTask(), num_envs=2, nthread=1, auto_reset=False)
    rec = Recorder(env)
    for t in range(20):
        env.step(np.tile([np.sin(t / 3), np.cos(t / 3)], (2, 1)))
        rec.capture()
    return rec.finish(), env


def test_frames_follow_the_simulation(recording):
    rec, env = recording
    assert rec.num_frames == 21 and rec.dt_s == pytest.approx(8 / 240)
    np.testing.assert_array_equal(rec.qpos[-1], env.qpos[0])
    cube = env.task.model.body("cube").id
    np.testing.assert_allclose(rec.body_pos[-1, cube], env.qpos[0, 2:5], atol=1e-12)
    np.testing.assert_allclose(rec.body_quat[-1, cube], env.qpos[0, 5:9], atol=1e-12)


def test_save_load_and_an_offline_page(recording, tmp_path):
    rec, _ = recording
    rec.save(tmp_path)
    back = Recording.load(tmp_path)
    np.testing.assert_array_equal(back.qpos, rec.qpos)
    out = write_replay_html(tmp_path, tmp_path / "replay.html")
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>") and "new MeshCat.Viewer" in page
    blobs = re.search(r"var commands = \[(.*?)\];", page).group(1).split(",")
    cmds = [umsgpack.unpackb(base64.b64decode(b.strip('"'))) for b in blobs]
    (anim,) = [c for c in cmds if c["type"] == "set_animation"]
    cube = rec.model.body("cube").id
    (clip,) = [a["clip"] for a in anim["animations"] if a["path"] == f"/meshcat/replay/body{cube}"]
    tracks = {t["name"]: t["keys"] for t in clip["tracks"]}
    assert len(tracks[".position"]) == rec.num_frames
    q = rec.body_quat[5, cube]  # three.js x y z w
    assert tracks[".quaternion"][5]["value"] == pytest.approx([q[1], q[2], q[3], q[0]])
    assert sum(c["type"] == "set_object" for c in cmds) == rec.model.ngeom
    # every URL-like string is an XML namespace name inside three.js, never a resource to fetch
    assert set(re.findall(r"https?://[^\s\"'<>)]*", page)) <= NAMESPACE_URLS
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    assert len(page) < 5_000_000


def test_a_missing_recording_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="has no replay.npz"):
        Recording.load(tmp_path)
    (tmp_path / "replay.npz").write_bytes(b"not a zip")
    (tmp_path / "scene.mjb").write_bytes(b"nope")
    with pytest.raises(ValueError, match="cannot read the recording"):
        Recording.load(tmp_path)
