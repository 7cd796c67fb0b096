#include "dyntex/render/test_scene.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <glm/geometric.hpp>

namespace dyntex::render {

namespace {

struct Stem {
    std::vector<glm::dvec2> nodes;  // px, root first
    std::vector<int> bones;         // rig bone indices
};

// Paints an anti-aliased striped stem of half-width hw around a polyline, "over" the image.
void paint_stem(ImageRGBA& im, const std::vector<glm::dvec2>& pts, double hw, const float rgb[3]) {
    double minx = 1e30, maxx = -1e30, miny = 1e30, maxy = -1e30;
    for (const auto& p : pts) {
        minx = std::min(minx, p.x); maxx = std::max(maxx, p.x);
        miny = std::min(miny, p.y); maxy = std::max(maxy, p.y);
    }
    const int x0 = std::max(0, static_cast<int>(std::floor(minx - hw - 2)));
    const int x1 = std::min(im.width, static_cast<int>(std::ceil(maxx + hw + 2)));
    const int y0 = std::max(0, static_cast<int>(std::floor(miny - hw - 2)));
    const int y1 = std::min(im.height, static_cast<int>(std::ceil(maxy + hw + 2)));
    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
            const glm::dvec2 q(x + 0.5, y + 0.5);
            double best = 1e30, along = 0, run = 0;
            for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
                const glm::dvec2 d = pts[i + 1] - pts[i];
                const double len = glm::length(d);
                const double u = std::clamp(glm::dot(q - pts[i], d) / (len * len), 0.0, 1.0);
                const double dist = glm::length(q - (pts[i] + u * d));
                if (dist < best) { best = dist; along = run + u * len; }
                run += len;
            }
            const double a = std::clamp(hw + 0.5 - best, 0.0, 1.0);
            if (a <= 0) continue;
            // Painted-looking detail across and along the stem (so motion shows inside it, not
            // only at its outline) and a darker rim.
            const double shade = (0.55 + 0.45 * std::sin(along / 6.0 + 1.5 * std::sin(best / 4.0))) * (1.0 - 0.4 * best / hw);
            float* p = im.at(x, y);
            const auto fa = static_cast<float>(a);
            for (int c = 0; c < 3; ++c) p[c] = fa * rgb[c] * static_cast<float>(shade) + (1 - fa) * p[c];
            p[3] = fa + (1 - fa) * p[3];
        }
}

// Strip card around a stem: rows at each node (bisector normal) and mid-bone, extended by
// `margin` past both ends, uv into a canvas-sized layer image.
CardMesh stem_card(const Stem& s, int layer, double half, int W, int H) {
    CardMesh m;
    m.layer = layer;
    const auto n = s.nodes.size();
    auto normal_of = [](glm::dvec2 d) { d = glm::normalize(d); return glm::dvec2(-d.y, d.x); };
    struct Row { glm::dvec2 c, nrm; int b0, b1; };
    std::vector<Row> rows;
    const glm::dvec2 d0 = glm::normalize(s.nodes[1] - s.nodes[0]);
    rows.push_back({s.nodes[0] - half * d0, normal_of(d0), s.bones[0], s.bones[0]});
    for (std::size_t i = 0; i + 1 < n; ++i) {
        const glm::dvec2 d = s.nodes[i + 1] - s.nodes[i];
        glm::dvec2 nrm = normal_of(d);
        if (i > 0) {
            const glm::dvec2 prev = normal_of(s.nodes[i] - s.nodes[i - 1]);
            glm::dvec2 bis = glm::normalize(prev + nrm);
            bis /= std::max(0.5, glm::dot(bis, nrm));  // keep the strip's width across the joint
            rows.push_back({s.nodes[i], bis, s.bones[i - 1], s.bones[i]});
        } else {
            rows.push_back({s.nodes[i], nrm, s.bones[i], s.bones[i]});
        }
        rows.push_back({s.nodes[i] + 0.5 * d, nrm, s.bones[i], s.bones[i]});
    }
    const glm::dvec2 dl = glm::normalize(s.nodes[n - 1] - s.nodes[n - 2]);
    rows.push_back({s.nodes[n - 1], normal_of(dl), s.bones.back(), s.bones.back()});
    rows.push_back({s.nodes[n - 1] + half * dl, normal_of(dl), s.bones.back(), s.bones.back()});
    for (const Row& r : rows)
        for (int side = -1; side <= 1; side += 2) {
            CardVertex v;
            v.rest = r.c + static_cast<double>(side) * half * r.nrm;
            v.uv = {v.rest.x / W, v.rest.y / H};
            if (r.b0 == r.b1) { v.bones = {r.b0, 0, 0, 0}; v.weights = {1, 0, 0, 0}; }
            else { v.bones = {r.b0, r.b1, 0, 0}; v.weights = {0.5f, 0.5f, 0, 0}; }
            m.vertices.push_back(v);
        }
    for (int r = 0; r + 1 < static_cast<int>(rows.size()); ++r) {
        const int a = 2 * r, b = 2 * r + 1, c = 2 * r + 2, d = 2 * r + 3;
        m.triangles.push_back({a, b, d});
        m.triangles.push_back({a, d, c});
    }
    return m;
}

}  // namespace

TestScene make_swaying_plant(const TestSceneOptions& o) {
    TestScene sc;
    std::mt19937 rng(o.seed);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    const int W = o.width, H = o.height;
    sc.stack.canvas_width = W;
    sc.stack.canvas_height = H;
    sc.stack.working_space = "ACEScg";
    auto blank = [&] {
        ImageRGBA im;
        im.width = W;
        im.height = H;
        im.pixels.assign(static_cast<std::size_t>(W) * H * 4, 0.0f);
        return im;
    };
    if (o.background) {
        Layer bg;
        bg.name = "background";
        bg.image = blank();
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                float* p = bg.image.at(x, y);
                const double g = static_cast<double>(y) / H;
                const double n = 0.04 * uni(rng);
                p[0] = static_cast<float>(0.20 + 0.3 * g + n);
                p[1] = static_cast<float>(0.30 + 0.2 * g + n);
                p[2] = static_cast<float>(0.60 - 0.3 * g + n);
                p[3] = 1.0f;
            }
        sc.stack.layers.push_back(std::move(bg));
    }
    PlantGroup group;
    group.name = "culm";
    sc.rig.groups.push_back(group);
    sc.motion.source = "plant";
    sc.motion.period = o.period;
    sc.motion.fps = o.fps;
    sc.motion.periodic = true;

    auto add_layer = [&](const std::string& name, int stems, int bones, double hw, const float rgb[3], double height_frac) {
        Layer layer;
        layer.name = name;
        layer.image = blank();
        const int layer_index = static_cast<int>(sc.stack.layers.size());
        const int rig_layer = static_cast<int>(sc.rig.layer_names.size());
        sc.rig.layer_names.push_back(name);
        std::vector<Stem> list;
        for (int s = 0; s < stems; ++s) {
            Stem st;
            const double x = W * (s + 0.5 + 0.3 * (uni(rng) - 0.5)) / stems;
            const double base_y = H - 6.0;
            const double len = height_frac * (H - 12.0) / bones;
            const double lean = 0.15 * (uni(rng) - 0.5);
            glm::dvec2 p(x, base_y);
            const int root = static_cast<int>(sc.rig.nodes.size());
            sc.rig.nodes.push_back(Node{name + std::to_string(s) + "_n0", p, true});
            st.nodes.push_back(p);
            const double phase = 2 * std::numbers::pi * uni(rng);
            for (int b = 0; b < bones; ++b) {
                const double ang = lean + 0.02 * b * (lean > 0 ? 1 : -1);
                p += len * glm::dvec2(std::sin(ang), -std::cos(ang));
                const int node = static_cast<int>(sc.rig.nodes.size());
                sc.rig.nodes.push_back(Node{name + std::to_string(s) + "_n" + std::to_string(b + 1), p, false});
                Bone bone;
                bone.name = name + std::to_string(s) + "_" + std::to_string(b);
                bone.from = b == 0 ? root : node - 1;
                bone.to = node;
                bone.layer = rig_layer;
                const int bi = static_cast<int>(sc.rig.bones.size());
                sc.rig.bones.push_back(bone);
                st.nodes.push_back(p);
                st.bones.push_back(bi);
                // World angle grows towards the tip: theta_b(t) = A (b+1)/n cos(2 pi t / T + phase)
                // plus a smaller second harmonic.
                Channel c;
                c.kind = ChannelKind::BoneAngle;
                c.index = bi;
                const double a = o.amplitude_rad * (b + 1) / bones;
                c.harmonics = {std::polar(a, phase), std::polar(0.3 * a, 2 * phase + 1.0)};
                sc.motion.channels.push_back(c);
            }
            paint_stem(layer.image, st.nodes, hw, rgb);
            list.push_back(std::move(st));
        }
        for (const Stem& st : list) sc.cards.meshes.push_back(stem_card(st, layer_index, hw + 3.0, W, H));
        sc.stack.layers.push_back(std::move(layer));
    };
    const float culm_rgb[3] = {0.35f, 0.45f, 0.10f};
    const float leaf_rgb[3] = {0.10f, 0.55f, 0.15f};
    add_layer("culm", o.stems, o.bones_per_stem, o.stem_half_width, culm_rgb, 0.9);
    if (o.leaf_stems > 0)
        add_layer("leaf", o.leaf_stems, std::max(2, o.bones_per_stem / 2), 0.6 * o.stem_half_width, leaf_rgb, 0.5);
    if (o.background && o.background_card) {
        CardMesh m;
        m.layer = 0;
        const int nx = 4, ny = 3;
        for (int j = 0; j <= ny; ++j)
            for (int i = 0; i <= nx; ++i) {
                CardVertex v;
                v.rest = {static_cast<double>(W) * i / nx, static_cast<double>(H) * j / ny};
                v.uv = {static_cast<double>(i) / nx, static_cast<double>(j) / ny};
                v.bones = {-1, -1, -1, -1};
                v.weights = {1, 0, 0, 0};  // weight on no valid bone: stays at rest
                m.vertices.push_back(v);
            }
        for (int j = 0; j < ny; ++j)
            for (int i = 0; i < nx; ++i) {
                const int a = j * (nx + 1) + i, b = a + 1, c = a + nx + 1, d = c + 1;
                m.triangles.push_back({a, b, d});
                m.triangles.push_back({a, d, c});
            }
        sc.cards.meshes.push_back(std::move(m));
    }
    (void)build_topology(sc.rig);
    return sc;
}

}  // namespace dyntex::render
