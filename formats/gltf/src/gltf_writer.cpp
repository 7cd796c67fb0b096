#include "dyntex/formats/gltf_writer.hpp"

#include <tiny_gltf.h>
#include <unistd.h>

#include <cstring>
#include <filesystem>
#include <limits>
#include <sstream>

#include "dyntex/formats/atomic_file.hpp"

namespace fs = std::filesystem;

namespace dyntex {
namespace {

constexpr int kArrayBuffer = 34962;
constexpr int kElementArrayBuffer = 34963;

/// Buffer 0 and its views, each view 4-byte aligned.
struct BufferBuilder {
    tinygltf::Model& model;
    std::vector<unsigned char>& data;

    int add_view(const void* bytes, std::size_t size, int target) {
        while (data.size() % 4) data.push_back(0);
        tinygltf::BufferView v;
        v.buffer = 0;
        v.byteOffset = data.size();
        v.byteLength = size;
        v.target = target;
        const auto* p = static_cast<const unsigned char*>(bytes);
        data.insert(data.end(), p, p + size);
        model.bufferViews.push_back(v);
        return static_cast<int>(model.bufferViews.size()) - 1;
    }
    template <class T>
    int add_view(const std::vector<T>& v, int target) { return add_view(v.data(), v.size() * sizeof(T), target); }

    int add_accessor(int view, std::size_t byte_offset, int component, std::size_t count, int type,
                     std::vector<double> min = {}, std::vector<double> max = {}) {
        tinygltf::Accessor a;
        a.bufferView = view;
        a.byteOffset = byte_offset;
        a.componentType = component;
        a.count = count;
        a.type = type;
        a.minValues = std::move(min);
        a.maxValues = std::move(max);
        model.accessors.push_back(a);
        return static_cast<int>(model.accessors.size()) - 1;
    }
};

std::vector<double> quat_xyzw(const glm::dquat& q) { return {q.x, q.y, q.z, q.w}; }

struct Built {
    tinygltf::Model model;
    std::vector<std::vector<unsigned char>> pngs;  ///< per image
    std::vector<std::string> png_names;            ///< per image, file name for .gltf
};

Result<Built> build_model(const ExportScene& s, bool glb, const std::string& stem) {
    Built out;
    tinygltf::Model& model = out.model;
    model.asset.version = "2.0";
    model.asset.generator = "dyntex";
    // Cards show the painting as painted, whatever the viewer's lights (KHR_materials_unlit; a
    // viewer without it falls back to the rough, non-metallic base colour below).
    model.extensionsUsed.push_back("KHR_materials_unlit");
    model.buffers.resize(1);
    std::vector<unsigned char>& data = model.buffers[0].data;
    BufferBuilder bb{model, data};

    const ExportSkeleton sk = build_export_skeleton(s);
    const std::size_t nj = sk.joint_bone.size();
    const std::vector<std::string> names = mesh_names(s);
    const std::size_t nm = s.meshes.size();

    // Nodes: meshes 0..nm-1 (identity, scene root), the rig node nm, joints nm+1+j.
    const int rig_node = static_cast<int>(nm);
    const int joint0 = rig_node + 1;
    model.nodes.resize(nm + 1 + nj);
    model.nodes[rig_node].name = "Rig";
    for (std::size_t j = 0; j < nj; ++j) {
        tinygltf::Node& n = model.nodes[joint0 + j];
        n.name = sk.names[j];
        const JointTRS& r = sk.rest_local[j];
        n.translation = {r.translation.x, r.translation.y, r.translation.z};
        n.rotation = quat_xyzw(r.rotation);
        const int parent = sk.parent_joint[j] < 0 ? rig_node : joint0 + sk.parent_joint[j];
        model.nodes[parent].children.push_back(static_cast<int>(joint0 + j));
    }
    int skin = -1;
    if (nj > 0) {
        tinygltf::Skin sn;
        sn.name = "Rig";
        sn.skeleton = rig_node;
        std::vector<float> ibm(nj * 16);
        for (std::size_t j = 0; j < nj; ++j) {
            glm::dmat4 inv = glm::inverse(sk.bind_world[j]);
            inv[0][3] = inv[1][3] = inv[2][3] = 0.0;  // exact affine last row
            inv[3][3] = 1.0;
            for (int c = 0; c < 4; ++c)
                for (int r = 0; r < 4; ++r) ibm[j * 16 + c * 4 + r] = static_cast<float>(inv[c][r]);
            sn.joints.push_back(static_cast<int>(joint0 + j));
        }
        sn.inverseBindMatrices = bb.add_accessor(bb.add_view(ibm, 0), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nj, TINYGLTF_TYPE_MAT4);
        model.skins.push_back(sn);
        skin = 0;
    }

    tinygltf::Sampler sampler;
    sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
    sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
    sampler.wrapS = sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
    model.samplers.push_back(sampler);

    std::vector<int> layer_image(s.layers.size(), -1), layer_material(s.layers.size(), -1);
    for (std::size_t m = 0; m < nm; ++m) {
        const CardMesh& cm = s.meshes[m];
        const ExportTexture& tex = s.layers[cm.layer];
        // Image, texture and material of the layer (once per layer).
        if (layer_image[cm.layer] < 0) {
            Result<std::vector<unsigned char>> png = encode_png(tex);
            if (!png) return png.error();
            tinygltf::Image im;
            im.name = names[m];
            if (glb) {
                im.bufferView = bb.add_view(png->data(), png->size(), 0);
                im.mimeType = "image/png";
            } else {
                im.uri = stem + "_" + names[m] + ".png";
            }
            out.png_names.push_back(stem + "_" + names[m] + ".png");
            out.pngs.push_back(std::move(png.value()));
            model.images.push_back(im);
            layer_image[cm.layer] = static_cast<int>(model.images.size()) - 1;
            tinygltf::Texture t;
            t.sampler = 0;
            t.source = layer_image[cm.layer];
            model.textures.push_back(t);
            tinygltf::Material mat;
            mat.name = names[m];
            mat.pbrMetallicRoughness.baseColorTexture.index = static_cast<int>(model.textures.size()) - 1;
            mat.pbrMetallicRoughness.metallicFactor = 0.0;
            mat.pbrMetallicRoughness.roughnessFactor = 1.0;
            mat.extensions["KHR_materials_unlit"] = tinygltf::Value(tinygltf::Value::Object{});
            mat.doubleSided = true;
            mat.alphaMode = alpha_mode_for(tex);
            if (mat.alphaMode == "MASK") mat.alphaCutoff = 0.5;
            if (tex.opacity < 1.0f) mat.pbrMetallicRoughness.baseColorFactor = {1.0, 1.0, 1.0, tex.opacity};
            // glTF has no blend modes: a layer's non-normal mode goes along for the importer's script.
            if (tex.blend != BlendMode::Normal) {
                tinygltf::Value::Object extras;
                extras["dyntex:blend"] = tinygltf::Value(std::string(blend_mode_name(tex.blend)));
                mat.extras = tinygltf::Value(extras);
            }
            model.materials.push_back(mat);
            layer_material[cm.layer] = static_cast<int>(model.materials.size()) - 1;
        }
        const int material = layer_material[cm.layer];

        // Vertex attributes.
        const std::vector<glm::dvec3> pts = rest_points(s, cm);
        const std::size_t nv = pts.size();
        std::vector<float> pos(nv * 3), nrm(nv * 3), uv(nv * 2);
        std::vector<double> mn(3, std::numeric_limits<double>::max()), mx(3, std::numeric_limits<double>::lowest());
        for (std::size_t v = 0; v < nv; ++v) {
            for (int c = 0; c < 3; ++c) {
                pos[v * 3 + c] = static_cast<float>(pts[v][c]);
                mn[c] = std::min(mn[c], static_cast<double>(pos[v * 3 + c]));
                mx[c] = std::max(mx[c], static_cast<double>(pos[v * 3 + c]));
            }
            nrm[v * 3 + 2] = 1.0f;
            uv[v * 2] = static_cast<float>(cm.vertices[v].uv.x);
            uv[v * 2 + 1] = static_cast<float>(cm.vertices[v].uv.y);
        }
        tinygltf::Primitive prim;
        prim.mode = TINYGLTF_MODE_TRIANGLES;
        prim.material = material;
        prim.attributes["POSITION"] = bb.add_accessor(bb.add_view(pos, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3, mn, mx);
        prim.attributes["NORMAL"] = bb.add_accessor(bb.add_view(nrm, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC3);
        prim.attributes["TEXCOORD_0"] = bb.add_accessor(bb.add_view(uv, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC2);
        const SkinWeights sw = export_weights(s, sk, cm);
        if (sw.skinned) {
            std::vector<float> w(nv * 4);
            for (std::size_t v = 0; v < nv; ++v)
                for (int i = 0; i < 4; ++i) w[v * 4 + i] = sw.weights[v][i];
            if (nj <= 256) {
                std::vector<std::uint8_t> jt(nv * 4);
                for (std::size_t v = 0; v < nv; ++v)
                    for (int i = 0; i < 4; ++i) jt[v * 4 + i] = static_cast<std::uint8_t>(sw.joints[v][i]);
                prim.attributes["JOINTS_0"] = bb.add_accessor(bb.add_view(jt, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE, nv, TINYGLTF_TYPE_VEC4);
            } else {
                std::vector<std::uint16_t> jt(nv * 4);
                for (std::size_t v = 0; v < nv; ++v)
                    for (int i = 0; i < 4; ++i) jt[v * 4 + i] = static_cast<std::uint16_t>(sw.joints[v][i]);
                prim.attributes["JOINTS_0"] = bb.add_accessor(bb.add_view(jt, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, nv, TINYGLTF_TYPE_VEC4);
            }
            prim.attributes["WEIGHTS_0"] = bb.add_accessor(bb.add_view(w, kArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nv, TINYGLTF_TYPE_VEC4);
        }
        if (nv <= 65535) {
            std::vector<std::uint16_t> idx;
            for (const auto& t : cm.triangles)
                for (int v : t) idx.push_back(static_cast<std::uint16_t>(v));
            prim.indices = bb.add_accessor(bb.add_view(idx, kElementArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT, idx.size(), TINYGLTF_TYPE_SCALAR);
        } else {
            std::vector<std::uint32_t> idx;
            for (const auto& t : cm.triangles)
                for (int v : t) idx.push_back(static_cast<std::uint32_t>(v));
            prim.indices = bb.add_accessor(bb.add_view(idx, kElementArrayBuffer), 0, TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT, idx.size(), TINYGLTF_TYPE_SCALAR);
        }
        tinygltf::Mesh mesh;
        mesh.name = names[m];
        mesh.primitives.push_back(prim);
        model.meshes.push_back(mesh);
        model.nodes[m].name = names[m];
        model.nodes[m].mesh = static_cast<int>(m);
        if (sw.skinned) model.nodes[m].skin = skin;
        // The layer's PSD groups as metadata: a skinned mesh's node must stay a scene root (parent
        // transforms do not move it, and glTF-Validator warns), so there are no group nodes.
        // The layer's own name where the node's (an identifier) differs, as the plates' parts say.
        tinygltf::Value::Object extras;
        if (const std::string& g = s.layers[static_cast<std::size_t>(cm.layer)].group_path; !g.empty())
            extras["dyntex:group"] = tinygltf::Value(g);
        if (tex.name != names[m]) extras["dyntex:layer"] = tinygltf::Value(tex.name);
        if (!extras.empty()) model.nodes[m].extras = tinygltf::Value(extras);
    }

    // One animation over the motion: keys 0..N at t = k period / N; for a loop key N is a copy of key 0.
    const int nf = loop_frames(s);
    if (nf > 0 && nj > 0) {
        std::vector<std::vector<JointTRS>> frames;
        frames.reserve(nf + 1);
        for (int k = 0; k < nf; ++k) frames.push_back(joint_locals_at(s, sk, key_time(s, k)));
        // A loop's last key is its first, exactly; a walk that does not loop ends where it ends.
        frames.push_back(s.motion.periodic ? frames.front() : joint_locals_at(s, sk, key_time(s, nf)));
        const std::size_t nk = frames.size();
        std::vector<float> times(nk);
        for (std::size_t k = 0; k < nk; ++k) times[k] = static_cast<float>(key_time(s, static_cast<int>(k)));
        const int time_acc = bb.add_accessor(bb.add_view(times, 0), 0, TINYGLTF_COMPONENT_TYPE_FLOAT, nk, TINYGLTF_TYPE_SCALAR,
                                             {times.front()}, {times.back()});
        // All outputs in one view: per joint rotation (VEC4) and, for roots, translation + scale.
        std::vector<float> outv;
        struct Chan { int joint; const char* path; std::size_t offset; int type; };
        std::vector<Chan> chans;
        for (std::size_t j = 0; j < nj; ++j) {
            const bool root = sk.parent_joint[j] < 0;
            chans.push_back({static_cast<int>(j), "rotation", outv.size() * 4, TINYGLTF_TYPE_VEC4});
            for (std::size_t k = 0; k < nk; ++k) {
                const glm::dquat& q = frames[k][j].rotation;
                outv.insert(outv.end(), {static_cast<float>(q.x), static_cast<float>(q.y), static_cast<float>(q.z), static_cast<float>(q.w)});
            }
            if (!root) continue;
            chans.push_back({static_cast<int>(j), "translation", outv.size() * 4, TINYGLTF_TYPE_VEC3});
            for (std::size_t k = 0; k < nk; ++k) {
                const glm::dvec3& t = frames[k][j].translation;
                outv.insert(outv.end(), {static_cast<float>(t.x), static_cast<float>(t.y), static_cast<float>(t.z)});
            }
            chans.push_back({static_cast<int>(j), "scale", outv.size() * 4, TINYGLTF_TYPE_VEC3});
            for (std::size_t k = 0; k < nk; ++k) {
                const glm::dvec3& c = frames[k][j].scale;
                outv.insert(outv.end(), {static_cast<float>(c.x), static_cast<float>(c.y), static_cast<float>(c.z)});
            }
        }
        const int out_view = bb.add_view(outv, 0);
        tinygltf::Animation anim;
        anim.name = s.name + "_loop";
        for (const Chan& c : chans) {
            tinygltf::AnimationSampler smp;
            smp.input = time_acc;
            smp.output = bb.add_accessor(out_view, c.offset, TINYGLTF_COMPONENT_TYPE_FLOAT, nk, c.type);
            smp.interpolation = "LINEAR";
            anim.samplers.push_back(smp);
            tinygltf::AnimationChannel ch;
            ch.sampler = static_cast<int>(anim.samplers.size()) - 1;
            ch.target_node = joint0 + c.joint;
            ch.target_path = c.path;
            anim.channels.push_back(ch);
        }
        model.animations.push_back(anim);
    }

    while (data.size() % 4) data.push_back(0);
    if (!glb) model.buffers[0].uri = stem + ".bin";
    tinygltf::Scene scene;
    scene.name = s.name;
    for (std::size_t m = 0; m < nm; ++m) scene.nodes.push_back(static_cast<int>(m));
    scene.nodes.push_back(rig_node);
    // The groups that composite as one picture, as the plates' dyntex:layerGroups lists them.
    if (!s.groups.empty()) {
        tinygltf::Value::Array groups;
        for (const LayerGroup& g : s.groups) {
            tinygltf::Value::Array members;
            for (int l = g.first; l <= g.last && l < static_cast<int>(s.layers.size()); ++l)
                if (l >= 0) members.emplace_back(s.layers[static_cast<std::size_t>(l)].name);
            tinygltf::Value::Object o;
            o["name"] = tinygltf::Value(g.name);
            o["opacity"] = tinygltf::Value(static_cast<double>(g.opacity));
            o["blend"] = tinygltf::Value(std::string(group_blend_name(g)));
            o["layers"] = tinygltf::Value(members);
            groups.emplace_back(o);
        }
        tinygltf::Value::Object extras;
        extras["dyntex:layerGroups"] = tinygltf::Value(groups);
        scene.extras = tinygltf::Value(extras);
    }
    model.scenes.push_back(scene);
    model.defaultScene = 0;
    return out;
}

}  // namespace

Status write_gltf(const ExportScene& scene, const std::string& path) {
    if (Status st = validate_scene(scene); !st) return st;
    const fs::path p(path);
    const std::string ext = lower_extension(path);
    const bool glb = ext == ".glb";
    if (!glb && ext != ".gltf") return Error{path, "", "glTF output must end in .gltf or .glb", 2};
    const std::string stem = p.stem().string();
    Result<Built> built = build_model(scene, glb, stem);
    if (!built) return Error{path, built.error().where, built.error().message};
    tinygltf::TinyGLTF writer;
    writer.SetImageWriter(nullptr, nullptr);  // we write the PNGs; 2.7 would not
    if (glb) {
        std::ostringstream os;
        if (!writer.WriteGltfSceneToStream(&built->model, os, false, true))
            return Error{path, "", "tinygltf could not serialise the model"};
        return write_file_atomic(path, os.str());
    }
    // .gltf + .bin + PNGs: one set of files, renamed into place together (the .gltf last, so a
    // reader never sees it before its resources).
    Result<TemporaryFileSet> set = TemporaryFileSet::beside(path);
    if (!set) return set.error();
    if (!writer.WriteGltfSceneToFile(&built->model, set->path_of(p.filename().string()), false, false, true, false))
        return Error{path, "", "tinygltf could not write the model"};
    for (std::size_t i = 0; i < built->pngs.size(); ++i) {
        const std::vector<unsigned char>& png = built->pngs[i];
        if (Status st = set->write(built->png_names[i], std::string_view(reinterpret_cast<const char*>(png.data()), png.size())); !st)
            return st;
    }
    std::vector<std::string> files = built->png_names;
    files.push_back(stem + ".bin");
    files.push_back(p.filename().string());
    return set->commit(files);
}

}  // namespace dyntex
