"""find_assets: every file a scene references, with its dependencies, by manifest name (no server)."""
import hashlib
import json

import pytest
from fixtures import obj_folder, split_glb

from lucent_client import AssetError, find_assets, sha256_file


def test_gltf_with_bin_and_images_in_a_subfolder(tmp_path, blender_quad_glb):
    images = split_glb(blender_quad_glb, tmp_path / "models", name="quad.gltf", bin_name="quad.bin")
    scene = {"shapes": [{"type": "gltf", "file": "models/quad.gltf"}]}
    files = find_assets(scene, tmp_path)
    assert sorted(files) == sorted(["models/quad.gltf", "models/quad.bin"] + ["models/" + i for i in images])
    assert files["models/quad.bin"] == (tmp_path / "models" / "quad.bin").resolve()


def test_obj_mtl_textures_and_options(tmp_path, blender_quad_glb):
    split_glb(blender_quad_glb, tmp_path / "g")
    obj_folder(tmp_path / "objs", tmp_path / "g" / "textures" / "image 0.png")
    scene = {"shapes": [{"type": "obj", "file": "objs/quad.obj", "material": "m"}],
             "materials": {"m": {"type": "diffuse", "albedo": {"file": "g/textures/image 0.png"}}}}
    files = find_assets(scene, tmp_path)
    # map_Ka is a statement Lucent ignores: its (absent) file is not asked for.
    assert sorted(files) == ["g/textures/image 0.png", "objs/quad.mtl", "objs/quad.obj", "objs/tex/wood.png"]


def test_glb_data_uris_and_dotted_names(tmp_path, blender_quad_glb):
    (tmp_path / "a.glb").write_bytes(blender_quad_glb.read_bytes())
    doc = {"asset": {"version": "2.0"}, "buffers": [{"uri": "data:application/octet-stream;base64,AAAA",
                                                      "byteLength": 3}]}
    (tmp_path / "d.gltf").write_text(json.dumps(doc))
    files = find_assets({"shapes": [{"file": "./a.glb"}, {"file": "sub/../d.gltf"}]}, tmp_path)
    # The GLB's images are buffer views and the glTF's buffer a data: URI: nothing else to send. The
    # scene's own spelling "./a.glb" is listed beside the normalized name.
    assert sorted(files) == ["./a.glb", "a.glb", "d.gltf"]


def test_assets_already_in_the_manifest_are_not_looked_for(tmp_path):
    scene = {"shapes": [{"file": "remote.glb"}], "assets": {"remote.glb": "sha256:" + "0" * 64}}
    assert find_assets(scene, tmp_path) == {}


@pytest.mark.parametrize("value, words", [
    ("missing.png", "not found"),
    ("../outside.png", "outside the scene's folder"),
    ("/etc/passwd", "absolute path"),
    ("C:/x.png", "absolute path"),
])
def test_bad_references_name_their_pointer(tmp_path, value, words):
    scene = {"materials": {"m": {"albedo": {"file": value}}}}
    with pytest.raises(AssetError) as e:
        find_assets(scene, tmp_path)
    assert e.value.pointer == "/materials/m/albedo/file"
    assert words in e.value.message


def test_gltf_reference_errors(tmp_path):
    (tmp_path / "a.gltf").write_text(json.dumps({"images": [{"uri": "file:///etc/passwd"}]}))
    (tmp_path / "b.gltf").write_text(json.dumps({"buffers": [{"uri": "gone.bin"}]}))
    (tmp_path / "c.gltf").write_text("{not json")
    with pytest.raises(AssetError, match="only data: URIs"):
        find_assets({"shapes": [{"file": "a.gltf"}]}, tmp_path)
    with pytest.raises(AssetError) as e:
        find_assets({"shapes": [{"file": "b.gltf"}]}, tmp_path)
    assert e.value.pointer == "b.gltf: /buffers/0/uri" and "gone.bin" in e.value.message
    with pytest.raises(AssetError, match="not a glTF JSON"):
        find_assets({"shapes": [{"file": "c.gltf"}]}, tmp_path)


def test_symlink_out_of_the_root_is_refused(tmp_path):
    outside = tmp_path / "outside.png"
    outside.write_bytes(b"x")
    (tmp_path / "root").mkdir()
    (tmp_path / "root" / "link.png").symlink_to(outside)
    with pytest.raises(AssetError, match="leads outside"):
        find_assets({"materials": {"m": {"albedo": {"file": "link.png"}}}}, tmp_path / "root")


def test_sha256_file_streams(tmp_path):
    data = bytes(range(256)) * 9000  # 2.3 MB: more than one read
    (tmp_path / "f").write_bytes(data)
    assert sha256_file(tmp_path / "f") == hashlib.sha256(data).hexdigest()
