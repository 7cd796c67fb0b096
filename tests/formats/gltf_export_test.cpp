// Export geometry (shared by glTF and USD) and the glTF writer: the joint hierarchy reproduces
// dyntex's own skinning exactly, inverse binds invert the binds, weights sum to 1 in float32,
// the loop closes, and the written files have the structure glTF requires. The reference-tool
// checks (glTF-Validator, usd-core) are in tests/interop/test_export.py, which runs this test
// binary's ExportFixture with DYNTEX_EXPORT_FIXTURE_DIR to get synthetic exports.
#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <cstdlib>
#include <filesystem>
#include <map>

#include "dyntex/formats/gltf_writer.hpp"
#include "dyntex/formats/usd_writer.hpp"
#include "gltf_synthetic_scene.hpp"

namespace fs = std::filesystem;
using namespace dyntex;

namespace {

std::vector<glm::dmat4> world_of(const ExportSkeleton& k, const std::vector<JointTRS>& local) {
    std::vector<glm::dmat4> w(local.size());
    for (std::size_t j = 0; j < local.size(); ++j)
        w[j] = (k.parent_joint[j] < 0 ? glm::dmat4(1.0) : w[k.parent_joint[j]]) * local[j].matrix();
    return w;
}

double max_abs(const glm::dmat4& a, const glm::dmat4& b) {
    double m = 0;
    for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) m = std::max(m, std::abs(a[c][r] - b[c][r]));
    return m;
}

fs::path temp_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("dyntex_export_test_" + name + "_" + std::to_string(getpid()));
    fs::create_directories(d);
    return d;
}

}  // namespace

TEST(ExportSkeleton, JointsParentsFirstAndBindsInvert) {
    const ExportScene s = export_fixture::small_scene();
    const ExportSkeleton k = build_export_skeleton(s);
    ASSERT_EQ(k.joint_bone.size(), s.rig.bones.size());
    for (std::size_t j = 0; j < k.parent_joint.size(); ++j) {
        EXPECT_LT(k.parent_joint[j], static_cast<int>(j));
        if (k.parent_joint[j] >= 0) {
            EXPECT_EQ(k.paths[j].rfind(k.paths[k.parent_joint[j]] + "/", 0), 0u);
        }
        for (char c : k.names[j]) EXPECT_TRUE(std::isalnum(static_cast<unsigned char>(c)) || c == '_') << k.names[j];
    }
    // The rest locals compose to the bind (world) transforms; IBM * bind = identity.
    const std::vector<glm::dmat4> w = world_of(k, k.rest_local);
    for (std::size_t j = 0; j < w.size(); ++j) {
        EXPECT_LT(max_abs(w[j], k.bind_world[j]), 1e-12) << j;
        EXPECT_LT(max_abs(glm::inverse(k.bind_world[j]) * k.bind_world[j], glm::dmat4(1.0)), 1e-12);
        // Joint at the bone's start node, +X along the bone.
        const Bone& b = s.rig.bones[k.joint_bone[j]];
        const glm::dvec3 to = to_export_space(s, s.rig.nodes[b.to].pos, 0);
        const glm::dvec4 local_to = glm::inverse(k.bind_world[j]) * glm::dvec4(to.x, to.y, 0, 1);
        EXPECT_NEAR(local_to.y, 0, 1e-12);
        EXPECT_GT(local_to.x, 0);
    }
}

TEST(ExportSkeleton, JointSkinningEqualsDyntexSkinning) {
    // sum_j w_j G_j(t) G_j(rest)^-1 v  ==  sum_b w_b M_b(t) v  (the renderer's skinning), with the
    // joint locals decomposed as TRS (root similarity incl. mirror and scale).
    const ExportScene s = export_fixture::small_scene();
    const ExportSkeleton k = build_export_skeleton(s);
    for (double t : {0.0, 0.31, 0.77, 1.5, 1.99}) {
        const std::vector<glm::dmat4> w = world_of(k, joint_locals_at(s, k, t));
        for (const CardMesh& m : s.meshes) {
            const SkinWeights sw = export_weights(s, k, m);
            const auto rest = rest_points(s, m);
            const auto ref = deformed_points(s, m, t);
            for (std::size_t v = 0; v < rest.size(); ++v) {
                glm::dvec3 p = rest[v];
                if (sw.skinned) {
                    p = glm::dvec3(0);
                    for (int i = 0; i < 4; ++i) {
                        const int j = sw.joints[v][i];
                        p += static_cast<double>(sw.weights[v][i]) * glm::dvec3(w[j] * glm::inverse(k.bind_world[j]) * glm::dvec4(rest[v], 1));
                    }
                }
                EXPECT_LT(glm::length(p - ref[v]), 1e-6) << "t=" << t << " layer " << m.layer << " v " << v;
            }
        }
    }
}

TEST(ExportSkeleton, LoopClosesAndRestIsIdentity) {
    ExportScene s = export_fixture::small_scene();
    const ExportSkeleton k = build_export_skeleton(s);
    EXPECT_EQ(loop_frames(s), 24);
    EXPECT_DOUBLE_EQ(key_time(s, 24), s.period);
    const auto a = joint_locals_at(s, k, 0), b = joint_locals_at(s, k, s.period);
    for (std::size_t j = 0; j < a.size(); ++j) EXPECT_LT(max_abs(a[j].matrix(), b[j].matrix()), 1e-9);
    s.rest_only = true;
    EXPECT_EQ(loop_frames(s), 0);
    const auto r = joint_locals_at(s, k, 0.5);
    for (std::size_t j = 0; j < r.size(); ++j) EXPECT_LT(max_abs(r[j].matrix(), k.rest_local[j].matrix()), 1e-12);
}

TEST(ExportSkeleton, WeightsSumToOneInFloat32) {
    ExportScene s = export_fixture::small_scene();
    // Awkward weights: a repeated bone and thirds.
    CardMesh& m = s.meshes[1];
    m.vertices[0].bones = {0, 1, 0, 3};
    m.vertices[0].weights = {1.f / 3, 1.f / 3, 1.f / 6, 1.f / 7};
    const ExportSkeleton k = build_export_skeleton(s);
    for (const CardMesh& cm : s.meshes) {
        const SkinWeights sw = export_weights(s, k, cm);
        EXPECT_EQ(sw.skinned, cm.layer != 0);
        if (!sw.skinned) continue;
        for (std::size_t v = 0; v < sw.weights.size(); ++v) {
            float sum = 0;
            for (int i = 0; i < 4; ++i) {
                EXPECT_GE(sw.weights[v][i], 0.f);
                if (sw.weights[v][i] == 0) {
                    EXPECT_EQ(sw.joints[v][i], 0);
                }
                sum += sw.weights[v][i];
            }
            EXPECT_EQ(sum, 1.0f) << v;
        }
    }
    const SkinWeights sw = export_weights(s, k, m);
    EXPECT_EQ(sw.weights[0][3], 0.f);  // bone 0 merged into one slot
}

TEST(GltfWriter, GlbAndGltfStructure) {
    const ExportScene s = export_fixture::small_scene();
    const fs::path dir = temp_dir("gltf");
    for (const char* name : {"out.glb", "out.gltf"}) {
        const std::string path = (dir / name).string();
        ASSERT_TRUE(write_gltf(s, path).is_ok()) << write_gltf(s, path).error().to_string();
        tinygltf::TinyGLTF loader;
        tinygltf::Model model;
        std::string err, warn;
        const bool glb = fs::path(path).extension() == ".glb";
        ASSERT_TRUE(glb ? loader.LoadBinaryFromFile(&model, &err, &warn, path) : loader.LoadASCIIFromFile(&model, &err, &warn, path)) << err;
        EXPECT_EQ(model.defaultScene, 0);
        ASSERT_EQ(model.skins.size(), 1u);
        EXPECT_EQ(model.skins[0].joints.size(), s.rig.bones.size());
        ASSERT_EQ(model.meshes.size(), 3u);
        ASSERT_EQ(model.animations.size(), 1u);
        const auto& in = model.accessors[model.animations[0].samplers[0].input];
        EXPECT_EQ(in.count, 25u);
        EXPECT_DOUBLE_EQ(in.maxValues[0], 2.0);
        EXPECT_EQ(model.images.size(), 3u);
        for (const auto& im : model.images) {
            if (glb) { EXPECT_EQ(im.mimeType, "image/png"); EXPECT_GE(im.bufferView, 0); EXPECT_TRUE(im.uri.empty()); }
            else EXPECT_TRUE(fs::exists(dir / im.uri)) << im.uri;
        }
        // Inverse bind matrices: last row exactly (0, 0, 0, 1).
        const auto& acc = model.accessors[model.skins[0].inverseBindMatrices];
        const auto& view = model.bufferViews[acc.bufferView];
        const float* f = reinterpret_cast<const float*>(model.buffers[view.buffer].data.data() + view.byteOffset + acc.byteOffset);
        for (std::size_t j = 0; j < acc.count; ++j) {
            EXPECT_EQ(f[j * 16 + 3], 0.f); EXPECT_EQ(f[j * 16 + 7], 0.f); EXPECT_EQ(f[j * 16 + 11], 0.f); EXPECT_EQ(f[j * 16 + 15], 1.f);
        }
        // Mesh nodes at the scene root with identity transforms.
        for (int n : model.scenes[0].nodes)
            if (model.nodes[n].mesh >= 0) { EXPECT_TRUE(model.nodes[n].matrix.empty()); EXPECT_TRUE(model.nodes[n].translation.empty()); }
        EXPECT_EQ(model.materials[0].alphaMode, "OPAQUE");
        EXPECT_EQ(model.materials[1].alphaMode, "BLEND");
        EXPECT_EQ(model.materials[2].alphaMode, "MASK");
        // The plant layer's opacity scales its texture's alpha; its screen mode rides in extras.
        const auto& f1 = model.materials[1].pbrMetallicRoughness.baseColorFactor;
        ASSERT_EQ(f1.size(), 4u);
        EXPECT_EQ(f1[0], 1.0); EXPECT_EQ(f1[1], 1.0); EXPECT_EQ(f1[2], 1.0); EXPECT_EQ(f1[3], 0.75);
        ASSERT_TRUE(model.materials[1].extras.Has("dyntex:blend"));
        EXPECT_EQ(model.materials[1].extras.Get("dyntex:blend").Get<std::string>(), "screen");
        EXPECT_FALSE(model.materials[0].extras.Has("dyntex:blend"));
        EXPECT_EQ(model.materials[0].pbrMetallicRoughness.baseColorFactor[3], 1.0);
        // Painted cards are unlit (KHR_materials_unlit, declared as used).
        for (const auto& mat : model.materials) EXPECT_EQ(mat.extensions.count("KHR_materials_unlit"), 1u) << mat.name;
        EXPECT_EQ(model.extensionsUsed, std::vector<std::string>{"KHR_materials_unlit"});
        // Each mesh node names its layer's PSD groups in extras (the nodes stay scene roots).
        std::map<std::string, std::string> group;
        for (const auto& n : model.nodes)
            if (n.mesh >= 0) group[n.name] = n.extras.Has("dyntex:group") ? n.extras.Get("dyntex:group").Get<std::string>() : "-";
        EXPECT_EQ(group["plant"], "Foliage/Front \"row\" \u00e9");
        EXPECT_EQ(group["walker"], "Rig");
        EXPECT_EQ(group["back_ground___"], "-");
        // A node whose name is not its layer's own (an identifier of it) says the layer's name.
        for (const auto& n : model.nodes)
            if (n.mesh >= 0) {
                EXPECT_EQ(n.extras.Has("dyntex:layer"), n.name == "back_ground___") << n.name;
                if (n.name == "back_ground___") {
                    EXPECT_EQ(n.extras.Get("dyntex:layer").Get<std::string>(), "back ground \u00e9");
                }
            }
        // The groups that composite as one picture, as the plates' dyntex:layerGroups.
        ASSERT_TRUE(model.scenes[0].extras.Has("dyntex:layerGroups"));
        const tinygltf::Value& lg = model.scenes[0].extras.Get("dyntex:layerGroups");
        ASSERT_EQ(lg.ArrayLen(), 2u);
        EXPECT_EQ(lg.Get(0).Get("name").Get<std::string>(), "Foliage");
        EXPECT_EQ(lg.Get(0).Get("opacity").GetNumberAsDouble(), 0.5);
        EXPECT_EQ(lg.Get(0).Get("blend").Get<std::string>(), "pass through");
        ASSERT_EQ(lg.Get(0).Get("layers").ArrayLen(), 1u);
        EXPECT_EQ(lg.Get(0).Get("layers").Get(0).Get<std::string>(), "plant");
        EXPECT_EQ(lg.Get(1).Get("blend").Get<std::string>(), "multiply");
    }
    // No temporaries left.
    for (const auto& e : fs::directory_iterator(dir)) EXPECT_NE(e.path().filename().string()[0], '.') << e.path();
    fs::remove_all(dir);
}

TEST(GltfWriter, RestExportHasNoAnimation) {
    ExportScene s = export_fixture::small_scene();
    s.rest_only = true;
    const fs::path dir = temp_dir("rest");
    ASSERT_TRUE(write_gltf(s, (dir / "rest.glb").string()).is_ok());
    tinygltf::TinyGLTF loader;
    tinygltf::Model model;
    std::string err, warn;
    ASSERT_TRUE(loader.LoadBinaryFromFile(&model, &err, &warn, (dir / "rest.glb").string()));
    EXPECT_TRUE(model.animations.empty());
    EXPECT_EQ(model.skins.size(), 1u);
    fs::remove_all(dir);
}

TEST(GltfWriter, BadInputNamesLayerAndWritesNothing) {
    ExportScene s = export_fixture::small_scene();
    s.meshes[1].vertices[2].bones[0] = 99;
    const fs::path dir = temp_dir("bad");
    const Status st = write_gltf(s, (dir / "bad.glb").string());
    ASSERT_FALSE(st.is_ok());
    EXPECT_NE(st.error().where.find("layer 'plant'"), std::string::npos) << st.error().to_string();
    EXPECT_TRUE(fs::is_empty(dir));
    EXPECT_EQ(write_gltf(export_fixture::small_scene(), (dir / "x.obj").string()).error().exit_code, 2);
    fs::remove_all(dir);
}

// USD group scopes: one identifier per group wherever it appears, unique against the meshes and
// the root's own prims; groups written whole, in the order of their first mesh.
TEST(ExportGroups, ScopesAreUniqueIdentifiersAndGroupsComeTogether) {
    ExportScene s;
    for (const char* g : {"", "Trees/Left", "Trees", "Rig", "Trees/Left", "", "Trees/Left side"}) {
        ExportTexture t;
        t.name = "leaf";
        t.group_path = g;
        s.layers.push_back(t);
        CardMesh m;
        m.layer = static_cast<int>(s.layers.size()) - 1;
        s.meshes.push_back(m);
    }
    s.layers[2].name = "Trees";  // a mesh named like a group at the same level
    const std::vector<std::string> names = mesh_names(s);
    const auto scopes = group_scopes(s, names);
    using V = std::vector<std::string>;
    EXPECT_EQ(names[2], "Trees");
    EXPECT_EQ(scopes[0], V{});
    EXPECT_EQ(scopes[1], (V{"Trees_1", "Left"}));
    EXPECT_EQ(scopes[2], V{"Trees_1"});
    EXPECT_EQ(scopes[3], V{"Rig_1"});
    EXPECT_EQ(scopes[4], scopes[1]);
    EXPECT_EQ(scopes[6], (V{"Trees_1", "Left_side"}));
    // Trees (first at mesh 1) holds meshes 1, 2, 4 and 6; Left (1, 4) comes before mesh 2 in it.
    EXPECT_EQ(grouped_mesh_order(scopes), (std::vector<std::size_t>{0, 1, 4, 2, 6, 3, 5}));
    // Contiguous groups, as in a PSD: mesh order unchanged.
    const std::vector<V> psd{{}, {"A"}, {"A", "B"}, {"A", "B"}, {"A"}, {}, {"C"}};
    EXPECT_EQ(grouped_mesh_order(psd), (std::vector<std::size_t>{0, 1, 2, 3, 4, 5, 6}));
}

// Writes the synthetic exports the interop tests check with the reference tools.
TEST(ExportFixture, WritesSyntheticExports) {
    const char* env = std::getenv("DYNTEX_EXPORT_FIXTURE_DIR");
    const fs::path dir = env ? fs::path(env) : temp_dir("fixture");
    fs::create_directories(dir);
    ExportScene s = export_fixture::small_scene();
    ASSERT_TRUE(write_gltf(s, (dir / "synthetic.glb").string()).is_ok());
    ASSERT_TRUE(write_gltf(s, (dir / "synthetic.gltf").string()).is_ok());
    ASSERT_TRUE(write_usda(s, (dir / "synthetic.usda").string(), UsdMode::Skel).is_ok());
    ASSERT_TRUE(write_usda(s, (dir / "synthetic_pointcache.usda").string(), UsdMode::PointCache).is_ok());
    ASSERT_TRUE(write_usda(s, (dir / "synthetic.usdz").string(), UsdMode::Skel).is_ok());
    ASSERT_TRUE(write_usda(s, (dir / "synthetic_pointcache.usdz").string(), UsdMode::PointCache).is_ok());
    ASSERT_TRUE(write_points_dump(s, {0, 5, 12, 17, 23, 24}, (dir / "synthetic.points.json").string()).is_ok());
    s.rest_only = true;
    ASSERT_TRUE(write_gltf(s, (dir / "synthetic_rest.glb").string()).is_ok());
    ASSERT_TRUE(write_usda(s, (dir / "synthetic_rest.usda").string(), UsdMode::Skel).is_ok());
    if (!env) fs::remove_all(dir);
}
