"""A trained policy in the studio: finding its jobs, playing a recording, the kit zip."""

from __future__ import annotations

import io
import threading
import zipfile

import mujoco
import numpy as np
import viser

from backend.jobs import JobStore, register_kind
from backend.simulation._replay import Recording
from frontend.studio._rollout import RolloutView, kit_with_policy_zip, trained_policies
from tests.factories import design, segment

ARM = """
<mujoco>
  <worldbody>
    <geom type="plane" size="0.5 0.5 0.01"/>
    <body name="arm" pos="0 0 0.1">
      <joint type="hinge" axis="0 0 1"/>
      <geom type="box" size="0.05 0.01 0.01" pos="0.05 0 0" rgba="1 0 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""


def _recording(frames: int = 4) -> Recording:
    model = mujoco.MjModel.from_xml_string(ARM)
    pos = np.zeros((frames, model.nbody, 3))
    pos[:, 1] = [0.0, 0.0, 0.1]
    angle = np.linspace(0.0, np.pi / 2, frames)
    quat = np.zeros((frames, model.nbody, 4))
    quat[:, 0, 0] = 1.0
    quat[:, 1, 0], quat[:, 1, 3] = np.cos(angle / 2), np.sin(angle / 2)  # about z
    return Recording(
        dt_s=0.01, qpos=angle[:, None], body_pos=pos, body_quat=quat, object_body=-1, model=model
    )


def test_trained_policies_are_the_design_s_jobs_with_a_recording(tmp_path):
    register_kind("policy.train", "backend.simulation._policy_train:_policy_train_job")
    store = JobStore(tmp_path / "jobs.sqlite")
    mine, other = design([[segment()]]), design([[segment(), segment()]])
    with_rec = store.submit("policy.train", {"design": mine.to_dict(), "task": "pick"})
    store.submit("policy.train", {"design": mine.to_dict(), "task": "rotate"})  # no recording yet
    store.submit("policy.train", {"design": other.to_dict(), "task": "pick"})
    _recording().save(with_rec.run_dir)
    assert [j.id for j in trained_policies(store, mine)] == [with_rec.id]
    assert trained_policies(store, design([[segment(length_m=0.05)]])) == []
    assert trained_policies(None, mine) == []


def test_rollout_view_moves_each_body_through_the_recording():
    rec = _recording()
    server = viser.ViserServer(port=0, verbose=False)
    try:
        view = RolloutView(server.scene)
        view.show(rec)
        assert view.bodies == (0, 1)  # the floor's world body and the arm
        np.testing.assert_allclose(view._frames[1].wxyz, rec.body_quat[0, 1])
        view.play(rec, stop=threading.Event(), atomic=server.atomic, speed=100.0)
        assert view.shown_frame == rec.num_frames - 1
        np.testing.assert_allclose(view._frames[1].wxyz, rec.body_quat[-1, 1], atol=1e-12)
        np.testing.assert_allclose(view._frames[1].position, [0.0, 0.0, 0.1])
        view.set_frame(rec, 1)
        stopped = threading.Event()
        stopped.set()
        view.play(rec, stop=stopped, atomic=server.atomic)  # a stopped play moves nothing
        assert view.shown_frame == 1
        np.testing.assert_allclose(view._frames[1].wxyz, rec.body_quat[1, 1], atol=1e-12)
        view.clear()
        assert view.bodies == () and view.shown_frame == -1
    finally:
        server.stop()


def test_kit_with_policy_zip_adds_the_policy_files(tmp_path):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        zf.writestr("robot.xml", "<mujoco/>")
    (tmp_path / "policy.pt").write_bytes(b"torchscript")
    (tmp_path / "fitness.json").write_text('{"fitness": 0.5}')
    out = zipfile.ZipFile(io.BytesIO(kit_with_policy_zip(buf.getvalue(), tmp_path)))
    assert sorted(out.namelist()) == ["policy/fitness.json", "policy/policy.pt", "robot.xml"]
    assert out.read("policy/policy.pt") == b"torchscript" and out.read("robot.xml") == b"<mujoco/>"
