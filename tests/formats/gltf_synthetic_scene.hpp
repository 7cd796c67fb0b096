#pragma once
// Synthetic export scenes for the export tests and bench_export (no shot files, layers or bake
// needed): rigs of chained bones, one card strip per bone, Fourier motions.
#include <cmath>
#include <complex>
#include <stdexcept>
#include <string>

#include "dyntex/formats/export_scene.hpp"

namespace dyntex::export_fixture {

inline ExportTexture synthetic_texture(const std::string& name, int x, int y, int w, int h, bool soft) {
    ExportTexture t;
    t.name = name;
    t.x = x; t.y = y; t.width = w; t.height = h;
    t.rgba.resize(static_cast<std::size_t>(w) * h * 4);
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i) {
            unsigned char* p = &t.rgba[(static_cast<std::size_t>(j) * w + i) * 4];
            p[0] = static_cast<unsigned char>(i * 255 / std::max(1, w - 1));
            p[1] = static_cast<unsigned char>(j * 255 / std::max(1, h - 1));
            p[2] = 90;
            const bool edge = i < w / 8 || i >= w - w / 8;
            p[3] = soft ? static_cast<unsigned char>(edge ? 128 : 255) : static_cast<unsigned char>(edge ? 0 : 255);
        }
    return t;
}

/// A quad strip along every bone of `rig` whose layer is `layer` (half width px), in layer
/// `tex`. Vertices at a bone's start blend it with its parent (0.5/0.5), like a bent joint.
inline CardMesh strips_along_bones(const RigData& rig, int layer, const ExportTexture& tex, double half_width) {
    CardMesh m;
    m.layer = layer;
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        if (rig.bones[b].layer != layer) continue;
        const glm::dvec2 a = rig.nodes[rig.bones[b].from].pos, c = rig.nodes[rig.bones[b].to].pos;
        glm::dvec2 d = c - a;
        const double len = std::max(1e-9, std::hypot(d.x, d.y));
        const glm::dvec2 n{-d.y / len * half_width, d.x / len * half_width};
        const int base = static_cast<int>(m.vertices.size());
        const int parent = rig.parent_bone[b];
        for (int end = 0; end < 2; ++end)
            for (int side = -1; side <= 1; side += 2) {
                CardVertex v;
                v.rest = (end ? c : a) + static_cast<double>(side) * n;
                v.uv = {(v.rest.x - tex.x) / tex.width, (v.rest.y - tex.y) / tex.height};
                if (end == 0 && parent >= 0) {
                    v.bones = {static_cast<int>(b), parent, 0, 0};
                    v.weights = {0.5f, 0.5f, 0, 0};
                } else {
                    v.bones = {static_cast<int>(b), 0, 0, 0};
                    v.weights = {1, 0, 0, 0};
                }
                m.vertices.push_back(v);
            }
        m.triangles.push_back({base, base + 1, base + 2});
        m.triangles.push_back({base + 1, base + 3, base + 2});
    }
    return m;
}

/// Bone angle channel: a few harmonics, rad.
inline Channel angle_channel(int bone, double amp, int harmonics) {
    Channel c;
    c.kind = ChannelKind::BoneAngle;
    c.index = bone;
    c.mean = 0.02 * std::sin(bone * 1.3);
    for (int k = 1; k <= harmonics; ++k)
        c.harmonics.push_back(std::polar(amp / k, 0.7 * bone + 1.1 * k));
    return c;
}

/// Small scene: a fixed plant tree (chain + branch) and a free, mirrored, scaled, translating
/// tree; a still background layer without bones.
inline ExportScene small_scene() {
    ExportScene s;
    s.name = "synthetic";
    s.pixels_per_metre = 200;
    s.fps = 12;
    s.period = 2;
    s.start_frame = 1001;
    s.canvas_width = 640;
    s.canvas_height = 480;
    s.origin_px = {320, 480};
    RigData& r = s.rig;
    r.layer_names = {"background", "plant", "walker"};
    auto node = [&](double x, double y, bool fixed) { r.nodes.push_back({"n" + std::to_string(r.nodes.size()), {x, y}, fixed}); };
    node(200, 420, true); node(205, 340, false); node(198, 260, false); node(210, 190, false); node(260, 300, false);
    node(480, 400, false); node(490, 320, false); node(470, 250, false);
    auto bone = [&](const char* name, int f, int t, int layer) { r.bones.push_back({name, f, t, 0, layer, {}}); };
    bone("stem 0", 0, 1, 1); bone("stem.1", 1, 2, 1); bone("stem 2", 2, 3, 1); bone("branch", 1, 4, 1);
    bone("body", 5, 6, 2); bone("neck", 6, 7, 2);
    r.groups.push_back(PlantGroup{});
    if (std::string e = build_topology(r); !e.empty()) throw std::runtime_error(e);
    // A layer name that is no identifier: meshes, prims and parts are named "back_ground___" and say
    // the name itself as dyntex:layer.
    s.layers.push_back(synthetic_texture("back ground \u00e9", 0, 0, 32, 24, false));
    for (std::size_t i = 0; i < s.layers.back().rgba.size(); ++i) s.layers.back().rgba[i] = (i % 4 == 3) ? 255 : 200;
    s.layers.push_back(synthetic_texture("plant", 150, 150, 160, 300, true));
    s.layers.back().opacity = 0.75f;               // exported as baseColorFactor / texture scale
    s.layers.back().blend = BlendMode::Screen;     // and as metadata
    s.layers.back().group_path = "Foliage/Front \"row\" \u00e9";  // USD scopes, glTF extras; escaped, sanitised
    s.layers.push_back(synthetic_texture("walker", 430, 220, 100, 210, false));
    s.layers.back().group_path = "Rig";  // a group named like the skeleton prim gets another identifier
    // How the plates composite two of the groups: Foliage faded as one picture, Rig multiplied as one.
    s.groups.push_back({"Foliage", 1, 1, 0.5f, false, BlendMode::Normal});
    s.groups.push_back({"Rig", 2, 2, 1.0f, true, BlendMode::Multiply});
    s.layers[0].width = 32; s.layers[0].height = 24;  // stretched over the canvas by its card
    s.meshes.push_back(strips_along_bones(r, 1, s.layers[1], 12));
    s.meshes.push_back(strips_along_bones(r, 2, s.layers[2], 16));
    add_still_layer_cards(s);
    // The background card covers the canvas.
    for (auto& v : s.meshes[0].vertices) v.rest = {v.uv.x * s.canvas_width, v.uv.y * s.canvas_height};
    s.motion.period = s.period;
    s.motion.fps = s.fps;
    for (int b = 0; b < 6; ++b) s.motion.channels.push_back(angle_channel(b, 0.25, 3));
    Channel x; x.kind = ChannelKind::RootX; x.index = 5; x.harmonics = {{30, 10}};
    Channel y; y.kind = ChannelKind::RootY; y.index = 5; y.mean = -5; y.harmonics = {{0, 8}, {3, 0}};
    Channel sc; sc.kind = ChannelKind::RootScale; sc.index = 5; sc.mean = 1.25;  // exact in half3
    Channel mi; mi.kind = ChannelKind::RootMirror; mi.index = 5; mi.mean = -1;
    s.motion.channels.insert(s.motion.channels.end(), {x, y, sc, mi});
    return s;
}

/// Bamboo-sized scene: `culms` chains of `segments` bones, each segment node opening a
/// `branch_len`-bone branch, all on one "culm" layer. ~culms*segments*(1+branch_len) joints.
inline ExportScene bamboo_scene(int culms, int segments, int branch_len, double period, double fps) {
    ExportScene s;
    s.name = "bamboo";
    s.pixels_per_metre = 300;
    s.fps = fps;
    s.period = period;
    s.start_frame = 1001;
    s.canvas_width = 1920;
    s.canvas_height = 1080;
    s.origin_px = {960, 1040};
    RigData& r = s.rig;
    r.layer_names = {"culm"};
    r.groups.push_back(PlantGroup{});
    for (int c = 0; c < culms; ++c) {
        const double x0 = 200 + c * (1500.0 / std::max(1, culms));
        int prev = static_cast<int>(r.nodes.size());
        r.nodes.push_back({"c" + std::to_string(c), {x0, 1040}, true});
        for (int k = 0; k < segments; ++k) {
            const int n = static_cast<int>(r.nodes.size());
            r.nodes.push_back({"", {x0 + 2.0 * k, 1040 - 25.0 * (k + 1)}, false});
            r.bones.push_back({"culm" + std::to_string(c) + "_" + std::to_string(k), prev, n, 0, 0, {}});
            int bprev = n;
            for (int j = 0; j < branch_len; ++j) {
                const int m = static_cast<int>(r.nodes.size());
                const double side = (k % 2) ? 1 : -1;
                r.nodes.push_back({"", {x0 + 2.0 * k + side * 15 * (j + 1), 1040 - 25.0 * (k + 1) - 6.0 * (j + 1)}, false});
                r.bones.push_back({"br" + std::to_string(c) + "_" + std::to_string(k) + "_" + std::to_string(j), bprev, m, 0, 0, {}});
                bprev = m;
            }
            prev = n;
        }
    }
    if (std::string e = build_topology(r); !e.empty()) throw std::runtime_error(e);
    s.layers.push_back(synthetic_texture("culm", 0, 0, 1920, 1080, true));
    s.meshes.push_back(strips_along_bones(r, 0, s.layers[0], 5));
    s.motion.period = period;
    s.motion.fps = fps;
    for (std::size_t b = 0; b < r.bones.size(); ++b) s.motion.channels.push_back(angle_channel(static_cast<int>(b), 0.02, 8));
    return s;
}

}  // namespace dyntex::export_fixture
