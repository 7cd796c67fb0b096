"""dyntex's glTF and USD exports checked by the formats' reference tools.

- Khronos glTF-Validator: 0 errors, 0 warnings (.gltf with .bin/PNGs, and .glb).
- Pixar usd-core: every .usda opens in Usd.Stage and the USD validators (UsdValidation, the
  successor of UsdUtils.ComplianceChecker / usdchecker in usd-core >= 25) report no errors.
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
                 "periodic": json.loads(motion.read_text()).get("periodic", True)}
        for key, extra in [("glb", ["--dump-points", str(files["points"])]), ("gltf", []), ("usda", []),
                           ("pointcache", ["--usd-mode", "pointcache"])]:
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
        for key in ("usda", "pointcache"):
            _usd_validate(files[key])
        _check_usdskel_matches(files)
        _check_gltf_skinning(files["glb"], files["points"], files["periodic"])
        _check_gltf_skinning(files["gltf"], files["points"], files["periodic"])


# ---------------------------------------------------------------- USD

def _pxr():
    try:
        from pxr import Usd, UsdGeom, UsdSkel, UsdValidation, Vt  # noqa: F401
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


@pytest.mark.parametrize("key", ["usda", "pointcache", "rest_usda"])
def test_usd_opens_and_validates(synthetic, key):
    _usd_validate(synthetic[key])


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
    pxr = _pxr()
    return {p.GetName(): np.array(pxr.UsdGeom.Mesh(p).GetPointsAttr().Get(time_code), dtype=np.float64)
            for p in stage.Traverse() if p.IsA(pxr.UsdGeom.Mesh)}


def _check_usdskel_matches(files):
    pxr = _pxr()
    dump = json.loads(files["points"].read_text())
    skel_stage = pxr.Usd.Stage.Open(str(files["usda"]))
    cache_stage = pxr.Usd.Stage.Open(str(files["pointcache"]))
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
