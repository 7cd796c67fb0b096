#include "dyntex/formats/export_scene.hpp"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>

#include "dyntex/core/pose.hpp"
#include "dyntex/formats/atomic_file.hpp"
#include "dyntex/formats/colour.hpp"

namespace dyntex {

Result<ExportScene> export_scene_from_shot(const ShotData& shot, const ColourConfig& colour, const LayerStack& stack,
                                           const CardSet& cards, const Motion* motion, bool rest_only) {
    ExportScene s;
    s.name = shot.name;
    s.rig = shot.rig;
    if (std::string e = build_topology(s.rig); !e.empty()) return Error{shot.shot_file, "rig", e};
    // Hidden layers are not drawn in the plates, and not exported either.
    for (const CardMesh& m : cards.meshes)
        if (m.layer >= 0 && static_cast<std::size_t>(m.layer) < stack.layers.size() &&
            stack.layers[static_cast<std::size_t>(m.layer)].visible)
            s.meshes.push_back(m);
    for (const Layer& l : stack.layers) {
        ExportTexture t;
        t.name = l.name;
        t.opacity = l.opacity;
        t.blend = l.blend;
        t.group_path = l.group_path;
        t.width = l.image.width;
        t.height = l.image.height;
        t.x = l.x;
        t.y = l.y;
        ColourConfig::Clipped clipped;
        if (Status st = colour.to_srgb_texture_rgba8(l.image, stack.working_space, t.rgba, &clipped); !st) {
            Error e = st.error();
            if (e.file.empty()) e.file = shot.layers_path;
            return e;
        }
        // Scene-linear art brighter than white (an EXR sky) or beyond the sRGB gamut: glTF and
        // USD get 8-bit sRGB textures, so say what they clip (more than 0.1 % of the paint).
        if (l.visible && clipped.clipped * 1000 > clipped.painted)
            s.notes.push_back("layer '" + l.name + "': " +
                              figure(100.0 * static_cast<double>(clipped.clipped) / static_cast<double>(clipped.painted)) +
                              " % of its painted pixels are brighter than white or outside the sRGB gamut (encoded " +
                              figure(clipped.lo) + " to " + figure(clipped.hi) +
                              ", where an 8-bit sRGB texture holds 0 to 1): its glTF and USD textures clip them, the "
                              "EXR plates keep them");
        s.layers.push_back(std::move(t));
    }
    s.groups = stack.groups;
    s.pixels_per_metre = shot.pixels_per_metre;
    s.fps = shot.fps;
    s.period = shot.period;
    s.start_frame = shot.start_frame;
    s.canvas_width = stack.canvas_width;
    s.canvas_height = stack.canvas_height;
    s.origin_px = {0.5 * stack.canvas_width, shot.ground_y_px >= 0 ? shot.ground_y_px : stack.canvas_height};
    s.rest_only = rest_only || !motion;
    if (motion) {
        s.motion = *motion;
        s.period = s.motion.period;
    }
    return s;
}

Status validate_scene(const ExportScene& s) {
    const std::string file = s.name;
    if (!(s.pixels_per_metre > 0)) return Error{file, "scale", "pixels_per_metre must be > 0"};
    if (!s.rest_only && (!(s.fps > 0) || !(s.period > 0)))
        return Error{file, "loop", "fps and period must be > 0 for an animated export"};
    if (s.rig.bone_order.size() != s.rig.bones.size() || s.rig.parent_bone.size() != s.rig.bones.size())
        return Error{file, "rig", "rig topology not built"};
    for (std::size_t i = 0; i < s.meshes.size(); ++i) {
        const CardMesh& m = s.meshes[i];
        if (m.layer < 0 || m.layer >= static_cast<int>(s.layers.size()))
            return Error{file, "card mesh " + std::to_string(i), "layer index out of range"};
        const std::string where = "layer '" + s.layers[m.layer].name + "'";
        const ExportTexture& tex = s.layers[m.layer];
        if (tex.width <= 0 || tex.height <= 0 ||
            tex.rgba.size() != static_cast<std::size_t>(tex.width) * tex.height * 4)
            return Error{file, where, "texture size does not match its pixels"};
        for (const auto& tri : m.triangles)
            for (int v : tri)
                if (v < 0 || v >= static_cast<int>(m.vertices.size()))
                    return Error{file, where, "triangle vertex index out of range"};
        bool any = false, all = true;
        for (std::size_t v = 0; v < m.vertices.size(); ++v) {
            double sum = 0;
            for (int j = 0; j < kMaxInfluences; ++j) {
                const float w = m.vertices[v].weights[j];
                if (w < 0 || !std::isfinite(w))
                    return Error{file, where + ", vertex " + std::to_string(v), "negative or non-finite bone weight"};
                if (w == 0) continue;
                const int b = m.vertices[v].bones[j];
                if (b < 0 || b >= static_cast<int>(s.rig.bones.size()))
                    return Error{file, where + ", vertex " + std::to_string(v), "bone index out of range"};
                sum += w;
            }
            any = any || sum > 0;
            all = all && sum > 0;
        }
        if (any && !all)
            return Error{file, where, "some vertices have bone weights and others none (a card is skinned or still)"};
    }
    return {};
}

void add_still_layer_cards(ExportScene& s) {
    std::vector<bool> has(s.layers.size(), false);
    for (const CardMesh& m : s.meshes)
        if (m.layer >= 0 && m.layer < static_cast<int>(has.size())) has[m.layer] = true;
    for (std::size_t l = 0; l < s.layers.size(); ++l) {
        if (has[l] || s.layers[l].width <= 0) continue;
        const ExportTexture& t = s.layers[l];
        CardMesh m;
        m.layer = static_cast<int>(l);
        const double corners[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
        for (const auto& c : corners) {
            CardVertex v;
            v.uv = {c[0], c[1]};
            v.rest = {t.x + c[0] * t.width, t.y + c[1] * t.height};
            v.weights = {0, 0, 0, 0};
            m.vertices.push_back(v);
        }
        // Counter-clockwise seen from +Z (export space flips y).
        m.triangles = {{0, 3, 1}, {1, 3, 2}};
        s.meshes.push_back(std::move(m));
    }
    std::stable_sort(s.meshes.begin(), s.meshes.end(), [](const CardMesh& a, const CardMesh& b) { return a.layer < b.layer; });
}

int loop_frames(const ExportScene& s) {
    if (s.rest_only) return 0;
    // The plates' frames (motion_frame_count()): a loop's N (key N is key 0 again), a walk's last
    // frame K, the first at or after its end.
    const long n = motion_frame_count(s.period, s.fps, s.motion.periodic);
    return std::max(1, static_cast<int>(s.motion.periodic ? n : n - 1));
}

double key_time(const ExportScene& s, int k) {
    const int n = loop_frames(s);
    if (n == 0) return 0.0;
    // A loop's N keys span its period (a period that is not a whole number of frames plays
    // 0.1 % fast or slow, as render plays it); a walk is keyed at its frames' own times, k / fps,
    // as render draws them (its last key, at or after the end, holds the end pose).
    return s.motion.periodic ? s.period * k / n : k / s.fps;
}

glm::dvec3 to_export_space(const ExportScene& s, glm::dvec2 px, int layer) {
    return {(px.x - s.origin_px.x) / s.pixels_per_metre, -(px.y - s.origin_px.y) / s.pixels_per_metre,
            layer * s.layer_spacing_m};
}

glm::dmat4 JointTRS::matrix() const {
    glm::dmat4 m = glm::mat4_cast(rotation);
    for (int c = 0; c < 3; ++c) m[c] *= scale[c];
    m[3] = glm::dvec4(translation, 1.0);
    return m;
}

namespace {

glm::dquat about_z(double angle) { return {std::cos(angle / 2), 0, 0, std::sin(angle / 2)}; }

/// Export-space direction angle (rad, about +Z) of a bone at rest.
double rest_angle(const ExportScene& s, int b) {
    const Bone& bone = s.rig.bones[b];
    const glm::dvec2 d = s.rig.nodes[bone.to].pos - s.rig.nodes[bone.from].pos;
    if (d.x == 0 && d.y == 0) return 0;
    return std::atan2(-d.y, d.x);
}

Pose pose_at(const ExportScene& s, double t) {
    if (s.rest_only) return Pose::rest(s.rig);
    return s.motion.evaluate(t, s.rig.bones.size(), s.rig.nodes.size());
}

}  // namespace

namespace {
// The root prim's own children in the USD (and names the glTF keeps clear of too).
const std::vector<std::string> kRootChildren{"Skel", "Anim", "Looks", "Rig"};
}  // namespace

std::vector<std::string> mesh_names(const ExportScene& s) {
    std::vector<std::string> taken = kRootChildren, out;
    for (const CardMesh& m : s.meshes) out.push_back(sanitise_identifier(s.layers[m.layer].name, taken));
    return out;
}

std::vector<std::vector<std::string>> group_scopes(const ExportScene& s, const std::vector<std::string>& mesh_names) {
    std::vector<std::string> taken = kRootChildren;
    taken.insert(taken.end(), mesh_names.begin(), mesh_names.end());
    std::map<std::string, std::string> id_of;  // group path prefix ("Trees/Left") -> identifier
    std::vector<std::vector<std::string>> out;
    for (const CardMesh& m : s.meshes) {
        std::vector<std::string> ids;
        const std::string& path = s.layers[static_cast<std::size_t>(m.layer)].group_path;
        for (std::size_t a = 0; a < path.size();) {
            std::size_t b = path.find('/', a);
            if (b == std::string::npos) b = path.size();
            const std::string prefix = path.substr(0, b);
            auto it = id_of.find(prefix);
            if (it == id_of.end()) it = id_of.emplace(prefix, sanitise_identifier(path.substr(a, b - a), taken)).first;
            ids.push_back(it->second);
            a = b + 1;
        }
        out.push_back(std::move(ids));
    }
    return out;
}

std::vector<std::size_t> grouped_mesh_order(const std::vector<std::vector<std::string>>& scopes) {
    // Mesh m's key: for each of its groups (outermost first) the index of that group's first mesh,
    // then m. Sorting by key keeps every group contiguous: nothing outside a group shares its first
    // mesh's index at that level.
    std::map<std::vector<std::string>, std::size_t> first;  // group prefix -> its first mesh
    std::vector<std::vector<std::size_t>> key(scopes.size());
    for (std::size_t m = 0; m < scopes.size(); ++m) {
        std::vector<std::string> prefix;
        for (const std::string& id : scopes[m]) {
            prefix.push_back(id);
            key[m].push_back(first.emplace(prefix, m).first->second);
        }
        key[m].push_back(m);
    }
    std::vector<std::size_t> order(scopes.size());
    for (std::size_t m = 0; m < order.size(); ++m) order[m] = m;
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key[a] < key[b]; });
    return order;
}

ExportSkeleton build_export_skeleton(const ExportScene& s) {
    ExportSkeleton k;
    const std::size_t n = s.rig.bones.size();
    k.joint_bone = s.rig.bone_order;
    k.bone_joint.assign(n, -1);
    for (std::size_t j = 0; j < n; ++j) k.bone_joint[k.joint_bone[j]] = static_cast<int>(j);
    std::vector<std::string> taken;
    for (std::size_t j = 0; j < n; ++j) {
        const int b = k.joint_bone[j];
        const int pb = s.rig.parent_bone[b];
        const int pj = pb < 0 ? -1 : k.bone_joint[pb];
        k.parent_joint.push_back(pj);
        k.names.push_back(sanitise_identifier(s.rig.bones[b].name, taken));
        k.paths.push_back(pj < 0 ? k.names.back() : k.paths[pj] + "/" + k.names.back());
        // Bind (world, rest): the joint at the bone's start node, +X along the bone.
        JointTRS world;
        world.translation = to_export_space(s, s.rig.nodes[s.rig.bones[b].from].pos, 0);
        world.translation.z = 0;
        k.rest_angle.push_back(rest_angle(s, b));
        world.rotation = about_z(k.rest_angle.back());
        k.bind_world.push_back(world.matrix());
        JointTRS local = world;
        if (pj >= 0) {
            local.rotation = about_z(k.rest_angle.back() - k.rest_angle[pj]);
            const glm::dvec4 p = glm::inverse(k.bind_world[pj]) * glm::dvec4(world.translation, 1.0);
            local.translation = {p.x, p.y, 0.0};
        }
        k.rest_local.push_back(local);
    }
    return k;
}

std::vector<JointTRS> joint_locals_at(const ExportScene& s, const ExportSkeleton& k, double t) {
    const Pose pose = pose_at(s, t);
    const std::size_t n = k.joint_bone.size();
    std::vector<JointTRS> out = k.rest_local;
    std::vector<glm::dvec2> nodes;
    bool have_nodes = false;
    for (std::size_t j = 0; j < n; ++j) {
        const int b = k.joint_bone[j];
        // World rotation of the joint: its rest direction turned by the bone's image angle a,
        // which is -a about +Z in Y-up space.
        const double world_b = k.rest_angle[j] - pose.bone_angle[b];
        const int pj = k.parent_joint[j];
        if (pj >= 0) {
            // Local = G_parent^-1 G_b: the root similarity cancels, leaving a rotation about +Z
            // by the difference of the world angles; the translation stays the rest one.
            const int pb = k.joint_bone[pj];
            out[j].rotation = about_z(world_b - (k.rest_angle[pj] - pose.bone_angle[pb]));
            continue;
        }
        if (!have_nodes) { nodes = node_positions(s.rig, pose); have_nodes = true; }
        // Root joint: world = D R(world_b) with D = diag(m s, s, 1) the root similarity's linear
        // part (diagonal, so unchanged by the y flip); as T R S: R(m world_b), S = (m s, s, 1).
        const Bone& bone = s.rig.bones[b];
        const int r = s.rig.root_of_node[bone.from];
        const RootTransform& rt = pose.roots[r];
        const double m = rt.mirror < 0 ? -1.0 : 1.0;
        out[j].translation = to_export_space(s, nodes[bone.from], 0);
        out[j].translation.z = 0;
        out[j].rotation = about_z(m * world_b);
        out[j].scale = {m * rt.scale, rt.scale, 1.0};
    }
    return out;
}

SkinWeights export_weights(const ExportScene& /*s*/, const ExportSkeleton& k, const CardMesh& m) {
    SkinWeights out;
    out.joints.resize(m.vertices.size(), {0, 0, 0, 0});
    out.weights.resize(m.vertices.size(), {0, 0, 0, 0});
    for (std::size_t v = 0; v < m.vertices.size(); ++v) {
        std::vector<std::pair<int, double>> infl;  // joint, weight (merged)
        for (int i = 0; i < kMaxInfluences; ++i) {
            const float w = m.vertices[v].weights[i];
            if (!(w > 0)) continue;
            const int j = k.bone_joint[m.vertices[v].bones[i]];
            auto it = std::find_if(infl.begin(), infl.end(), [j](const auto& p) { return p.first == j; });
            if (it == infl.end()) infl.emplace_back(j, w); else it->second += w;
        }
        if (infl.empty()) continue;
        out.skinned = true;
        std::sort(infl.begin(), infl.end(), [](const auto& a, const auto& b) {
            return a.second != b.second ? a.second > b.second : a.first < b.first;
        });
        double total = 0;
        for (const auto& p : infl) total += p.second;
        // Renormalise in float32: the largest weight takes the float remainder so the four
        // float weights sum to 1 as the validator adds them.
        float rest_sum = 0;
        for (std::size_t i = 1; i < infl.size(); ++i) {
            out.joints[v][i] = infl[i].first;
            out.weights[v][i] = static_cast<float>(infl[i].second / total);
            rest_sum += out.weights[v][i];
        }
        out.joints[v][0] = infl[0].first;
        out.weights[v][0] = 1.0f - rest_sum;
    }
    return out;
}

std::vector<glm::dvec3> rest_points(const ExportScene& s, const CardMesh& m) {
    std::vector<glm::dvec3> out;
    out.reserve(m.vertices.size());
    for (const CardVertex& v : m.vertices) out.push_back(to_export_space(s, v.rest, m.layer));
    return out;
}

std::vector<glm::dvec3> deformed_points(const ExportScene& s, const CardMesh& m, double t) {
    const std::vector<glm::dmat3> mats = bone_skinning_matrices(s.rig, pose_at(s, t));
    std::vector<glm::dvec3> out;
    out.reserve(m.vertices.size());
    for (const CardVertex& v : m.vertices) {
        glm::dvec2 p{0, 0};
        double sum = 0;
        for (int i = 0; i < kMaxInfluences; ++i) {
            if (!(v.weights[i] > 0)) continue;
            const glm::dvec3 q = mats[v.bones[i]] * glm::dvec3(v.rest, 1.0);
            p += static_cast<double>(v.weights[i]) * glm::dvec2(q.x, q.y);
            sum += v.weights[i];
        }
        out.push_back(to_export_space(s, sum > 0 ? p / sum : v.rest, m.layer));
    }
    return out;
}

std::string alpha_mode_for(const ExportTexture& tex) {
    bool binary = true, opaque = true;
    for (std::size_t i = 3; i < tex.rgba.size(); i += 4) {
        const unsigned char a = tex.rgba[i];
        if (a != 255) opaque = false;
        if (a != 0 && a != 255) { binary = false; break; }
    }
    if (tex.opacity < 1.0f) return "BLEND";  // the layer's opacity scales every texel's alpha
    if (opaque) return "OPAQUE";
    return binary ? "MASK" : "BLEND";
}

Result<std::vector<unsigned char>> encode_png(const ExportTexture& tex) {
    std::vector<unsigned char> bytes;
    OIIO::Filesystem::IOVecOutput proxy(bytes);
    auto out = OIIO::ImageOutput::create("texture.png", &proxy);
    if (!out) return Error{tex.name, "", "no PNG writer available: " + OIIO::geterror()};
    // No colour-space attribute: OIIO would then add sRGB/gAMA/cHRM chunks.
    OIIO::ImageSpec spec(tex.width, tex.height, 4, OIIO::TypeDesc::UINT8);
    spec.attribute("png:compressionLevel", 3);  // zlib 3: ~2x faster than 6, a little larger
    if (!out->open("texture.png", spec) || !out->write_image(OIIO::TypeDesc::UINT8, tex.rgba.data()) || !out->close())
        return Error{tex.name, "", "cannot encode PNG: " + out->geterror()};
    return bytes;
}

namespace {
void append_number(std::string& s, double v) {
    char buf[32];
    auto r = std::to_chars(buf, buf + sizeof buf, v);
    s.append(buf, r.ptr);
}
}  // namespace

Status write_points_dump(const ExportScene& s, const std::vector<int>& keys, const std::string& path) {
    std::string j = "{\"start_frame\": " + std::to_string(s.start_frame) + ", \"frames\": " +
                    std::to_string(loop_frames(s)) + ", \"keys\": [";
    for (std::size_t i = 0; i < keys.size(); ++i) j += (i ? ", " : "") + std::to_string(keys[i]);
    j += "], \"times\": [";
    for (std::size_t i = 0; i < keys.size(); ++i) {
        if (i) j += ", ";
        append_number(j, key_time(s, keys[i]));
    }
    j += "], \"meshes\": [";
    const std::vector<std::string> names = mesh_names(s);
    for (std::size_t m = 0; m < s.meshes.size(); ++m) {
        j += std::string(m ? ", " : "") + "{\"name\": \"" + names[m] + "\", \"layer\": " +
             std::to_string(s.meshes[m].layer) + ", \"points\": [";
        for (std::size_t i = 0; i < keys.size(); ++i) {
            j += i ? ", [" : "[";
            const auto pts = deformed_points(s, s.meshes[m], key_time(s, keys[i]));
            for (std::size_t v = 0; v < pts.size(); ++v) {
                j += v ? ", [" : "[";
                for (int c = 0; c < 3; ++c) {
                    if (c) j += ", ";
                    append_number(j, pts[v][c]);
                }
                j += "]";
            }
            j += "]";
        }
        j += "]}";
    }
    j += "]}\n";
    return write_file_atomic(path, j);
}

}  // namespace dyntex
