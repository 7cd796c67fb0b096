"""dyntex's glTF and USD exports checked by the formats' reference tools.

- Khronos glTF-Validator: 0 errors, 0 warnings (.gltf with .bin/PNGs, and .glb).
- Pixar usd-core: every .usda and .usdz opens in Usd.Stage and the USD validators (UsdValidation,
  the successor of UsdUtils.ComplianceChecker / usdchecker in usd-core >= 25; for packages its
  usdUtilsValidators check storage, 64-byte alignment, file types, encapsulation) report no errors;
  Sdf.ZipFile and Python's zipfile agree on the package layout; textures resolve inside it.
- The motion itself: at several keys of the loop, UsdSkel's skinned points == the pointcache
  export's points == dyntex's own deformed mesh (dumped by dyntex) within 1e-4 m, and the glTF's
  skinning computed here from the file's own accessors matches too.

Exports come from the synthetic scene of tests/formats (test_formats --gtest_filter=ExportFixture.*)
and from every bundled pipeline example (dyntex bake + dyntex export). Missing tools fail loudly.
"""
import json
import os
import pathlib
import shutil
import struct
import subprocess

import numpy as np
import pytest

SRC = pathlib.Path(os.environ.get("DYNTEX_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
BIN = pathlib.Path(os.environ.get("DYNTEX_BINARY_DIR", SRC / "build"))
TOL = 1e-4  # m


def _require(path, what):
    if not pathlib.Path(path).exists():
        pytest.fail(f"{what} not found at {path}: run scripts/install-deps.sh --tests and build first")
    return pathlib.Path(path)


@pytest.fixture(scope="session")
def synthetic(tmp_path_factory):
    """Synthetic exports + dyntex's own deformed points from the C++ fixture."""
    exe = _require(os.environ.get("DYNTEX_EXPORT_FIXTURE_BIN", BIN / "tests" / "test_formats"), "test_formats")
    out = tmp_path_factory.mktemp("synthetic")
    env = dict(os.environ, DYNTEX_EXPORT_FIXTURE_DIR=str(out))
    r = subprocess.run([str(exe), "--gtest_filter=ExportFixture.*"], env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    return {
        "glb": out / "synthetic.glb", "gltf": out / "synthetic.gltf", "rest_glb": out / "synthetic_rest.glb",
        "usda": out / "synthetic.usda", "pointcache": out / "synthetic_pointcache.usda",
        "rest_usda": out / "synthetic_rest.usda", "points": out / "synthetic.points.json",
        "usdz": out / "synthetic.usdz", "pointcache_usdz": out / "synthetic_pointcache.usdz",
    }


def _examples():
    # One shot per example (<dir>/<dir>.shot.json); the *_manifest variants only change the layer source.
    return sorted(p for p in (SRC / "pipeline_examples").glob("*/*.shot.json") if p.name == p.parent.name + ".shot.json")


@pytest.fixture(scope="session")
def examples(tmp_path_factory):
    """Per bundled example: bake its motion and export every format with the dyntex tool."""
    shots = _examples()
    if not shots:
        return []
    tool = _require(os.environ.get("DYNTEX_TOOL", BIN / "tool" / "dyntex"), "the dyntex tool")
    h = subprocess.run([str(tool), "export", "--help"], capture_output=True, text=True)
    if "(not built yet)" in h.stdout:
        return "dyntex export is not built yet"
    have_bake = "(not built yet)" not in subprocess.run([str(tool), "bake", "--help"], capture_output=True, text=True).stdout
    results = []
    for shot in shots:
        name = shot.name[: -len(".shot.json")]
        out = tmp_path_factory.mktemp(name)
        motion = out / f"{name}.motion.json"
        if have_bake:
            r = subprocess.run([str(tool), "-q", "bake", str(shot), "-o", str(motion)], capture_output=True, text=True)
            assert r.returncode == 0, f"dyntex bake {shot}: {r.stderr}"
        else:
            _handmade_motion(shot, motion)
        files = {"glb": out / f"{name}.glb", "gltf": out / f"{name}.gltf", "usda": out / f"{name}.usda",
                 "pointcache": out / f"{name}_pointcache.usda", "points": out / f"{name}.points.json",
                 "usdz": out / f"{name}.usdz", "pointcache_usdz": out / f"{name}_pointcache.usdz",
                 "periodic": json.loads(motion.read_text()).get("periodic", True)}
        for key, extra in [("glb", ["--dump-points", str(files["points"])]), ("gltf", []), ("usda", []),
                           ("pointcache", ["--usd-mode", "pointcache"]), ("usdz", []),
                           ("pointcache_usdz", ["--usd-mode", "pointcache"])]:
            r = subprocess.run([str(tool), "-q", "export", str(shot), "--motion", str(motion), "-o", str(files[key])] + extra,
                               capture_output=True, text=True)
            assert r.returncode == 0, f"dyntex export {shot} -> {files[key].name}: {r.stderr}"
        results.append(files)
    return results


def _handmade_motion(shot, motion):
    """Until `dyntex bake` exists: a small Fourier motion of every bone (schemas/motion.schema.json)."""
    doc = json.loads(shot.read_text())
    rig = doc["rig"] if isinstance(doc["rig"], dict) else json.loads((shot.parent / doc["rig"]).read_text())
    loop = doc.get("loop", {})
    channels = [{"kind": "bone_angle", "index": b, "mean": 0.01,
                 "harmonics": [[0.04 * np.cos(b), 0.04 * np.sin(b)], [0.01, -0.02]]} for b in range(len(rig["bones"]))]
    motion.write_text(json.dumps({"schema": "dyntex.motion", "version": 1, "source": "plant",
                                  "period": loop.get("period", 10), "fps": loop.get("fps", 24), "periodic": True,
                                  "channels": channels}))


# ---------------------------------------------------------------- glTF-Validator

def _validate_gltf(path):
    node = shutil.which("node")
    if not node:
        pytest.fail("node (Node.js) is not on PATH: needed to run the glTF-Validator")
    validator = _require(SRC / ".tools" / "node_modules" / "gltf-validator", "npm package gltf-validator")
    r = subprocess.run([node, str(pathlib.Path(__file__).with_name("validate_gltf.js")), str(path)],
                       env=dict(os.environ, GLTF_VALIDATOR=str(validator)), capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    report = json.loads(r.stdout)
    issues = report["issues"]
    bad = [m for m in issues["messages"] if m["severity"] <= 1]
    assert issues["numErrors"] == 0 and issues["numWarnings"] == 0, f"{path.name}: {bad}"
    return report


@pytest.mark.parametrize("key", ["glb", "gltf", "rest_glb"])
def test_gltf_validator_clean_synthetic(synthetic, key):
    report = _validate_gltf(synthetic[key])
    assert report["info"]["animationCount"] == (0 if key == "rest_glb" else 1)
    assert report["info"]["resources"], "images and buffers must be checked, not skipped"


def test_examples_exported(examples):
    if not _examples():
        pytest.skip("no pipeline_examples/*/*.shot.json bundled yet (synthetic exports are still checked)")
    if isinstance(examples, str):
        pytest.skip(examples + " (synthetic exports are still checked)")
    for files in examples:
        for key in ("glb", "gltf"):
            _validate_gltf(files[key])
        for key in ("usda", "pointcache", "usdz", "pointcache_usdz"):
            _usd_validate(files[key])
        for key in ("usdz", "pointcache_usdz"):
            _check_usdz_layout(files[key])
        _check_usdskel_matches(files)
        _check_usdskel_matches(files, "usdz", "pointcache_usdz")
        _check_gltf_skinning(files["glb"], files["points"], files["periodic"])
        _check_gltf_skinning(files["gltf"], files["points"], files["periodic"])


# ---------------------------------------------------------------- USD

def _pxr():
    try:
        from pxr import Ar, Sdf, Usd, UsdGeom, UsdShade, UsdSkel, UsdValidation, Vt  # noqa: F401
    except ImportError as e:
        pytest.fail(f"usd-core (pxr) is not importable from {os.sys.executable}: {e}")
    import pxr
    return pxr


def _usd_validate(path):
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(path))
    assert stage, f"{path} does not open"
    for key in ("defaultPrim", "upAxis", "metersPerUnit", "startTimeCode", "endTimeCode", "timeCodesPerSecond",
                "framesPerSecond"):
        assert stage.GetRootLayer().pseudoRoot.GetInfo(key) is not None or stage.HasAuthoredMetadata(key), key
    reg = pxr.UsdValidation.ValidationRegistry()
    validators = reg.GetOrLoadAllValidators()
    assert len(validators) > 10
    errors = pxr.UsdValidation.ValidationContext(validators).Validate(stage)
    bad = [(e.GetName(), e.GetMessage()) for e in errors if e.GetType() == pxr.UsdValidation.ValidationErrorType.Error]
    assert not bad, f"{path.name}: {bad}"
    return stage


@pytest.mark.parametrize("key", ["usda", "pointcache", "rest_usda", "usdz", "pointcache_usdz"])
def test_usd_opens_and_validates(synthetic, key):
    _usd_validate(synthetic[key])


@pytest.mark.parametrize("key", ["usda", "pointcache"])
def test_usd_carries_layer_opacity_and_blend_mode(synthetic, key):
    """The plant layer (opacity 0.75, screen): its texture's alpha is scaled by the opacity
    (UsdUVTexture inputs:scale), its blend mode is the Mesh's customData; the others have neither."""
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(synthetic[key]))
    meshes = {p.GetName(): p for p in stage.Traverse() if p.IsA(pxr.UsdGeom.Mesh)}
    plant = [n for n in meshes if "plant" in n]
    assert plant, list(meshes)
    for name, prim in meshes.items():
        blend = prim.GetCustomDataByKey("dyntex:blend")
        material = pxr.UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        texture = pxr.UsdShade.Shader(material.GetPrim().GetChild("Texture"))
        scale = texture.GetInput("scale")
        if name in plant:
            assert blend == "screen", name
            assert tuple(scale.Get()) == (1, 1, 1, 0.75), name
        else:
            assert blend is None, name
            assert not scale or scale.Get() is None, name


@pytest.mark.parametrize("key", ["usda", "pointcache"])
def test_usd_cards_are_unlit(synthetic, key):
    """Each card's UsdPreviewSurface takes the painting as its emission and has no diffuse part,
    so it looks as painted under any lights (the glTF's KHR_materials_unlit)."""
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(synthetic[key]))
    meshes = [p for p in stage.Traverse() if p.IsA(pxr.UsdGeom.Mesh)]
    assert meshes
    for prim in meshes:
        material = pxr.UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
        surface = pxr.UsdShade.Shader(material.GetPrim().GetChild("Surface"))
        assert surface.GetIdAttr().Get() == "UsdPreviewSurface"
        source = surface.GetInput("emissiveColor").GetConnectedSource()
        assert source and source[0].GetPrim().GetName() == "Texture" and source[1] == "rgb", prim.GetName()
        assert tuple(surface.GetInput("diffuseColor").Get()) == (0, 0, 0), prim.GetName()


@pytest.mark.parametrize("key", ["usda", "pointcache", "usdz"])
def test_usd_nests_meshes_in_their_layer_groups(synthetic, key):
    """The plant layer sits in the PSD groups 'Foliage/Front "row" é', the walker in 'Rig': usd-core
    finds their meshes under Scopes named by valid identifiers (the walker's group not clashing with
    the skeleton prim), each Scope carrying the group's own name (and, for a group the plates
    composite as one picture, its opacity and blend), the background at the root."""
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(synthetic[key]))
    root = stage.GetDefaultPrim().GetPath()
    meshes = {p.GetName(): p for p in stage.Traverse() if p.IsA(pxr.UsdGeom.Mesh)}
    assert meshes["plant"].GetPath() == root.AppendPath("Foliage/Front__row____/plant"), meshes["plant"].GetPath()
    assert meshes["walker"].GetPath() == root.AppendPath("Rig_1/walker"), meshes["walker"].GetPath()
    assert meshes["back_ground___"].GetParent().GetPath() == root
    # A mesh named otherwise than its layer (an identifier of "back ground é") says the layer's name.
    assert {n: p.GetCustomDataByKey("dyntex:layer") for n, p in meshes.items()} == {
        "back_ground___": "back ground \u00e9", "plant": None, "walker": None}
    groups = {str(p.GetPath().MakeRelativePath(root)): p.GetCustomDataByKey("dyntex:group")
              for p in stage.Traverse() if p.GetTypeName() == "Scope" and p.GetName() != "Looks"}
    assert groups == {"Foliage": "Foliage", "Foliage/Front__row____": 'Foliage/Front "row" \u00e9', "Rig_1": "Rig"}, groups
    # How the plates composite a group as one picture: Foliage faded to 0.5, Rig multiplied.
    scope = {p.GetName(): p for p in stage.Traverse() if p.GetTypeName() == "Scope"}
    assert scope["Foliage"].GetCustomDataByKey("dyntex:opacity") == 0.5
    assert scope["Foliage"].GetCustomDataByKey("dyntex:blend") == "pass through"
    assert scope["Rig_1"].GetCustomDataByKey("dyntex:blend") == "multiply"
    assert scope["Rig_1"].GetCustomDataByKey("dyntex:opacity") == 1.0
    assert scope["Front__row____"].GetCustomDataByKey("dyntex:blend") is None
    if key != "pointcache":  # the skinned meshes still find their skeleton through the scopes
        for name in ("plant", "walker"):
            binding = pxr.UsdSkel.BindingAPI(meshes[name])
            assert binding.GetInheritedSkeleton(), name


# ---------------------------------------------------------------- USDZ packages

def _check_usdz_layout(path):
    """USDZ: a stored zip, the .usda first, every file's data at a multiple of 64 bytes (read
    independently by Python's zipfile from the local headers and by USD's own Sdf.ZipFile)."""
    import zipfile
    pxr = _pxr()
    raw = path.read_bytes()
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
        assert infos and infos[0].filename.endswith(".usda"), [i.filename for i in infos]
        for i in infos:
            assert i.compress_type == zipfile.ZIP_STORED and i.flag_bits & 1 == 0, i.filename
            h = i.header_offset
            assert raw[h:h + 4] == b"PK\x03\x04"
            name_len, extra_len = struct.unpack_from("<HH", raw, h + 26)
            data = h + 30 + name_len + extra_len
            assert data % 64 == 0, f"{i.filename} data at {data}"
            assert raw[data:data + i.file_size] == z.read(i.filename)  # CRC checked by zipfile too
        names = [i.filename for i in infos]
    zf = pxr.Sdf.ZipFile.Open(str(path))
    assert list(zf.GetFileNames()) == names
    for n in names:
        info = zf.GetFileInfo(n)
        assert info.dataOffset % 64 == 0 and info.compressionMethod == 0 and not info.encrypted, n
        assert info.size == info.uncompressedSize
    return names


@pytest.mark.parametrize("key", ["usdz", "pointcache_usdz"])
def test_usdz_package_layout(synthetic, key):
    names = _check_usdz_layout(synthetic[key])
    assert names[0] == synthetic[key].stem + ".usda"
    assert all(n.endswith(".png") for n in names[1:]) and len(names) > 1


@pytest.mark.parametrize("key", ["usdz", "pointcache_usdz"])
def test_usdz_textures_resolve_inside_the_package(synthetic, key):
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(synthetic[key]))
    files = []
    for prim in stage.Traverse():
        shader = pxr.UsdShade.Shader(prim)
        if shader and shader.GetIdAttr().Get() == "UsdUVTexture":
            asset = shader.GetInput("file").Get()
            assert asset.path.startswith("./"), asset.path  # relative, as in the loose .usda
            resolved = asset.resolvedPath
            assert resolved.startswith(str(synthetic[key])) and resolved.endswith("]"), resolved  # pkg.usdz[file.png]
            data = pxr.Ar.GetResolver().OpenAsset(pxr.Ar.ResolvedPath(resolved))
            assert data, resolved
            assert bytes(data.GetBuffer())[:8] == b"\x89PNG\r\n\x1a\n"
            files.append(asset.path)
    assert len(files) >= 2


def test_usdz_points_agree_with_dyntex(synthetic):
    """Inside packages the motion is the same: UsdSkel (.usdz) == pointcache (.usdz) == dyntex."""
    _check_usdskel_matches(synthetic, "usdz", "pointcache_usdz")


def test_usdz_validators_catch_misalignment(synthetic, tmp_path):
    """Negative control: a package zipped by Python (stored, unpadded) draws the alignment error."""
    import zipfile
    pxr = _pxr()
    bad = tmp_path / "bad.usdz"
    with zipfile.ZipFile(synthetic["usdz"]) as src, zipfile.ZipFile(bad, "w", zipfile.ZIP_STORED) as dst:
        for i in src.infolist():
            dst.writestr("x" + i.filename if i.filename.endswith(".usda") else i.filename, src.read(i.filename))
    offsets = [f.dataOffset % 64 for f in (pxr.Sdf.ZipFile.Open(str(bad)).GetFileInfo(n)
                                           for n in pxr.Sdf.ZipFile.Open(str(bad)).GetFileNames())]
    assert any(offsets), "the control package must be misaligned somewhere"
    stage = pxr.Usd.Stage.Open(str(bad))
    errors = pxr.UsdValidation.ValidationContext(pxr.UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)
    assert any(e.GetType() == pxr.UsdValidation.ValidationErrorType.Error and e.GetName() == "ByteMisalignment" for e in errors), \
        [(e.GetName(), e.GetMessage()) for e in errors]


def test_usd_validators_catch_a_missing_binding_api(synthetic, tmp_path):
    """Negative control: the validators do see skel properties without SkelBindingAPI."""
    pxr = _pxr()
    text = synthetic["usda"].read_text().replace('["SkelBindingAPI", "MaterialBindingAPI"]', '["MaterialBindingAPI"]')
    bad = tmp_path / "bad.usda"
    bad.write_text(text)
    for png in synthetic["usda"].parent.glob("synthetic_*.png"):
        shutil.copy(png, tmp_path / png.name)
    stage = pxr.Usd.Stage.Open(str(bad))
    errors = pxr.UsdValidation.ValidationContext(pxr.UsdValidation.ValidationRegistry().GetOrLoadAllValidators()).Validate(stage)
    assert any(e.GetType() == pxr.UsdValidation.ValidationErrorType.Error for e in errors)


def _usdskel_points(stage, time_code):
    pxr = _pxr()
    Usd, UsdGeom, UsdSkel, Vt = pxr.Usd, pxr.UsdGeom, pxr.UsdSkel, pxr.Vt
    root = UsdSkel.Root(stage.GetDefaultPrim())
    assert root, "default prim must be a SkelRoot"
    cache = UsdSkel.Cache()
    cache.Populate(root, Usd.PrimDefaultPredicate)
    out = {}
    for binding in cache.ComputeSkelBindings(root, Usd.PrimDefaultPredicate):
        skel_query = cache.GetSkelQuery(binding.GetSkeleton())
        xforms = skel_query.ComputeSkinningTransforms(time_code)
        for target in binding.GetSkinningTargets():
            prim = target.GetPrim()
            pts = Vt.Vec3fArray(UsdGeom.Mesh(prim).GetPointsAttr().Get(time_code))
            assert target.ComputeSkinnedPoints(xforms, pts, time_code)
            out[prim.GetName()] = np.array(pts, dtype=np.float64)
    for prim in stage.Traverse():  # still (unskinned) meshes
        if prim.IsA(UsdGeom.Mesh) and prim.GetName() not in out:
            out[prim.GetName()] = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get(time_code), dtype=np.float64)
    return out


def _pointcache_points(stage, time_code):
    """World-space points: a pointcache card holds its points in its plane and its depth as a translate."""
    pxr = _pxr()
    out = {}
    for p in stage.Traverse():
        if p.IsA(pxr.UsdGeom.Mesh):
            pts = np.array(pxr.UsdGeom.Mesh(p).GetPointsAttr().Get(time_code), dtype=np.float64)
            m = np.array(pxr.UsdGeom.Xformable(p).ComputeLocalToWorldTransform(time_code), dtype=np.float64)
            out[p.GetName()] = np.c_[pts, np.ones(len(pts))] @ m[:, :3]  # USD is row-vector
    return out


def _check_usdskel_matches(files, skel_key="usda", cache_key="pointcache"):
    pxr = _pxr()
    dump = json.loads(files["points"].read_text())
    skel_stage = pxr.Usd.Stage.Open(str(files[skel_key]))
    cache_stage = pxr.Usd.Stage.Open(str(files[cache_key]))
    moved = 0.0
    for i, key in enumerate(dump["keys"]):
        tc = dump["start_frame"] + key
        skel = _usdskel_points(skel_stage, tc)
        cache = _pointcache_points(cache_stage, tc)
        for mesh in dump["meshes"]:
            ref = np.array(mesh["points"][i])
            name = mesh["name"]
            assert np.abs(skel[name] - ref).max() < TOL, f"UsdSkel vs dyntex, {name}, key {key}"
            assert np.abs(cache[name] - ref).max() < TOL, f"pointcache vs dyntex, {name}, key {key}"
            moved = max(moved, np.abs(ref - np.array(mesh["points"][0])).max())
    assert moved > 1e-3, "the motion must actually move the mesh for this check to mean anything"


def test_usdskel_equals_pointcache_and_dyntex(synthetic):
    _check_usdskel_matches(synthetic)


def test_usd_loop_closes(synthetic):
    pxr = _pxr()
    stage = pxr.Usd.Stage.Open(str(synthetic["usda"]))
    anim = next(p for p in stage.Traverse() if p.GetTypeName() == "SkelAnimation")
    rot = anim.GetAttribute("rotations")
    times = rot.GetTimeSamples()
    assert times[0] == stage.GetStartTimeCode() and times[-1] == stage.GetEndTimeCode()
    assert len(times) == stage.GetEndTimeCode() - stage.GetStartTimeCode() + 1, "every frame sampled"
    for name in ("rotations", "translations", "scales"):
        a = anim.GetAttribute(name)
        assert list(a.Get(times[0])) == list(a.Get(times[-1])), name


# ---------------------------------------------------------------- glTF skinning from the file itself

_CT = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
_NC = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


def _load_gltf(path):
    data = path.read_bytes()
    if path.suffix == ".glb":
        magic, _, _ = struct.unpack_from("<4sII", data, 0)
        assert magic == b"glTF"
        jlen, _ = struct.unpack_from("<II", data, 12)
        doc = json.loads(data[20:20 + jlen])
        blen, _ = struct.unpack_from("<II", data, 20 + jlen)
        buf = data[28 + jlen:28 + jlen + blen]
    else:
        doc = json.loads(data)
        buf = (path.parent / doc["buffers"][0]["uri"]).read_bytes()

    def accessor(i):
        a = doc["accessors"][i]
        v = doc["bufferViews"][a["bufferView"]]
        n = _NC[a["type"]]
        assert "byteStride" not in v
        arr = np.frombuffer(buf, dtype=_CT[a["componentType"]], count=a["count"] * n,
                            offset=v.get("byteOffset", 0) + a.get("byteOffset", 0))
        return arr.reshape(a["count"], n) if n > 1 else arr
    return doc, accessor


def _trs(t, r, s):
    x, y, z, w = r
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = rot * np.asarray(s)[None, :]
    m[:3, 3] = t
    return m


def _check_gltf_skinning(path, points_json, periodic=True):
    doc, accessor = _load_gltf(path)
    dump = json.loads(points_json.read_text())
    nodes = doc["nodes"]
    parent = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
    anim = doc["animations"][0]
    times = accessor(anim["samplers"][0]["input"])
    for i, key in enumerate(dump["keys"]):
        assert abs(times[key] - dump["times"][i]) < 1e-6
        local = {}
        for n, node in enumerate(nodes):
            local[n] = [np.array(node.get("translation", [0, 0, 0]), float), np.array(node.get("rotation", [0, 0, 0, 1]), float),
                        np.array(node.get("scale", [1, 1, 1]), float)]
        for ch in anim["channels"]:
            out = accessor(anim["samplers"][ch["sampler"]]["output"])
            local[ch["target"]["node"]][["translation", "rotation", "scale"].index(ch["target"]["path"])] = out[key].astype(float)
        world = {}

        def world_of(n):
            if n not in world:
                m = _trs(*local[n])
                world[n] = world_of(parent[n]) @ m if n in parent else m
            return world[n]
        for mesh_node in doc["scenes"][doc["scene"]]["nodes"]:
            node = nodes[mesh_node]
            if "mesh" not in node:
                continue
            prim = doc["meshes"][node["mesh"]]["primitives"][0]
            pos = accessor(prim["attributes"]["POSITION"]).astype(float)
            ref = np.array(next(m for m in dump["meshes"] if m["name"] == node["name"])["points"][i])
            if "skin" in node:
                skin = doc["skins"][node["skin"]]
                ibm = accessor(skin["inverseBindMatrices"]).astype(float).reshape(-1, 4, 4).transpose(0, 2, 1)
                joint_mats = np.array([world_of(j) @ ibm[k] for k, j in enumerate(skin["joints"])])
                jidx = accessor(prim["attributes"]["JOINTS_0"]).astype(int)
                w = accessor(prim["attributes"]["WEIGHTS_0"]).astype(float)
                assert np.all(np.abs(w.astype(np.float32).sum(axis=1) - 1) < 1e-6)
                hom = np.c_[pos, np.ones(len(pos))]
                skinned = np.zeros((len(pos), 4))
                for s in range(4):
                    skinned += w[:, s:s + 1] * np.einsum("vij,vj->vi", joint_mats[jidx[:, s]], hom)
                pos = skinned[:, :3]
            assert np.abs(pos - ref).max() < TOL, f"{path.name}: glTF skinning vs dyntex, {node['name']}, key {key}"
    # One loop: last key equals the first (a walk that does not loop ends where it ends).
    for smp in anim["samplers"] if periodic else []:
        out = accessor(smp["output"])
        assert np.array_equal(out[0], out[-1])


@pytest.mark.parametrize("key", ["glb", "gltf"])
def test_gltf_skinning_matches_dyntex(synthetic, key):
    _check_gltf_skinning(synthetic[key], synthetic["points"])


# ---------------------------------------------------------------- dyntex run with a .usdz output

def test_run_writes_the_shots_usdz_output(tmp_path):
    """A shot whose outputs.usd names a .usdz: `dyntex run` writes one valid, aligned package."""
    src = SRC / "pipeline_examples" / "grass" / "grass.shot.json"
    if not src.exists():
        pytest.skip("pipeline_examples/grass is not bundled")
    tool = _require(os.environ.get("DYNTEX_TOOL", BIN / "tool" / "dyntex"), "the dyntex tool")
    doc = json.loads(src.read_text())
    doc["layers"] = {k: str(src.parent / v) for k, v in doc["layers"].items()}
    doc["rig"] = str(src.parent / doc["rig"]) if isinstance(doc["rig"], str) else doc["rig"]
    doc["outputs"] = dict(doc.get("outputs", {}), directory=str(tmp_path / "out"), usd="{name}.usdz", gltf="")
    shot = tmp_path / "grass.shot.json"
    shot.write_text(json.dumps(doc))
    r = subprocess.run([str(tool), "-q", "run", str(shot), "--no-plates"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    package = tmp_path / "out" / "grass.usdz"
    beside = [p.name for p in package.parent.iterdir()]
    assert "grass.usdz" in beside and not [n for n in beside if n.endswith((".usda", ".png", ".glb"))], beside
    assert _check_usdz_layout(package)[0] == "grass.usda"
    stage = _usd_validate(package)
    assert any(p.GetTypeName() == "SkelAnimation" for p in stage.Traverse())
