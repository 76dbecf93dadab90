"""burst pack: the XML alone compiles without meshes, the clips round-trip at float32, the manifest says what is there."""

import json

import mujoco
import numpy as np
import torch

from teleopit_agents import burst
from teleopit_envs.motion.clip import load_clip
from teleopit_envs.motion.dataset import load_split
from teleopit_envs.robots.g1_model import drop_visual_meshes


def test_pack_without_wheels(tmp_path, data_root):
    spec = tmp_path / "spec.toml"
    spec.write_text(
        '[splits.train]\nclips = [\n  { file = "motions/g1_twist2_pico_pkl/0807_yanjie_walk_001.pkl", range = [0.0, 0.5] },\n'
        '  { file = "motions/g1_kimodo_csv/output_wave.csv" },\n]\n'
    )
    ckpt = tmp_path / "ck.pt"
    torch.save({"iteration": 7}, ckpt)
    out = tmp_path / "burst"
    assert burst.main([str(ckpt), "--out", str(out), "--spec", str(spec), "--no-wheels"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["clips"] == 2 and manifest["wheels"] == [] and torch.load(out / "checkpoint.pt")["iteration"] == 7

    originals = load_split("train", spec=spec)
    packed = sorted((out / "data" / "motions").glob("*.npz"))
    assert len(packed) == 2
    for clip, path in zip(originals, packed):
        back = load_clip(path)
        assert back.name == clip.name and back.fps == clip.fps and back.num_frames == clip.num_frames
        np.testing.assert_allclose(back.joint_pos, clip.joint_pos, atol=1e-6)
        np.testing.assert_allclose(back.root_pos, clip.root_pos, atol=1e-5)

    # The XML travels alone (no assets_mjlab/ beside it): it compiles once the visual meshes are dropped, to the
    # same masses as the full model.
    xml = out / "data" / "menagerie" / "unitree_g1" / "g1_mjlab.xml"
    assert not (xml.parent / "assets_mjlab").exists()
    spec_bare = mujoco.MjSpec.from_file(str(xml))
    drop_visual_meshes(spec_bare)
    bare = spec_bare.compile()
    full = mujoco.MjSpec.from_file(str(data_root / "menagerie" / "unitree_g1" / "g1_mjlab.xml")).compile()
    assert bare.nmesh == 0 and full.nmesh > 0
    np.testing.assert_allclose(bare.body_mass, full.body_mass)


def test_missing_checkpoint_is_one_line(tmp_path, capsys):
    assert burst.main([str(tmp_path / "nope.pt"), "--out", str(tmp_path / "b"), "--no-wheels"]) == 2
    assert "nope.pt: no such checkpoint" in capsys.readouterr().err
