// Regions and card meshes: coverage, no overlap, exact rest-pose reproduction, weights.
#include "dyntex/rig/regions.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <set>

#include "dyntex/core/pose.hpp"
#include "dyntex/rig/auto_skeleton.hpp"
#include "rig_test_util.hpp"

namespace dyntex {
namespace {

using test::Stroke;
using test::check_cards;

/// A hand rig: a chain of nodes on one layer.
RigData chain_rig(const std::vector<glm::dvec2>& pts, const std::string& layer) {
    RigData r;
    r.layer_names = {layer};
    r.groups.push_back({});
    for (std::size_t i = 0; i < pts.size(); ++i) r.nodes.push_back({"n" + std::to_string(i), pts[i], i == 0});
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) {
        Bone b;
        b.name = "b" + std::to_string(i);
        b.from = static_cast<int>(i);
        b.to = static_cast<int>(i + 1);
        r.bones.push_back(b);
    }
    EXPECT_EQ(build_topology(r), "");
    return r;
}

TEST(Regions, BentChainFullCoverageNoOverlapSharedBisectorEdges) {
    LayerStack st;
    st.canvas_width = 160;
    st.canvas_height = 160;
    const std::vector<glm::dvec2> pts{{80, 150}, {80, 110}, {95, 75}, {125, 50}, {150, 45}};
    std::vector<Stroke> s;
    for (std::size_t i = 0; i + 1 < pts.size(); ++i) s.push_back({pts[i], pts[i + 1], 6});
    st.layers.push_back(test::draw_layer("stem", 160, 160, s));
    const RigData rig = chain_rig(pts, "stem");
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(rig, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    ASSERT_EQ(rep.size(), 1u);
    EXPECT_EQ(rep[0].bones, 4);
    EXPECT_EQ(rep[0].branches, 1);
    EXPECT_GT(rep[0].opaque_pixels, 1000);
    EXPECT_EQ(rep[0].covered_pixels, rep[0].opaque_pixels);
    EXPECT_DOUBLE_EQ(rep[0].coverage, 1.0);
    EXPECT_EQ(rep[0].overlap_pixels, 0);  // neighbouring regions meet on the bisector
    EXPECT_GT(rep[0].region_pixels, rep[0].opaque_pixels * 8 / 10);  // most pixels are in a1..a6 regions
    const RegionMap& m = (*maps)[0];
    ASSERT_EQ(m.regions.size(), 4u);
    for (std::size_t i = 0; i + 1 < m.regions.size(); ++i) {
        // Parent's to-edge (a2, a3) is the child's from-edge (a0, a5): same points, no gap.
        EXPECT_EQ(m.regions[i].a[2], m.regions[i + 1].a[0]);
        EXPECT_EQ(m.regions[i].a[3], m.regions[i + 1].a[5]);
    }
    // Each opaque pixel has exactly one primary bone, background none.
    for (int y = 0; y < m.height; ++y)
        for (int x = 0; x < m.width; ++x) {
            const bool opaque = st.layers[0].image.alpha(x, y) > 1.0f / 255;
            EXPECT_EQ(m.at(x, y) >= 0, opaque);
        }
    // A pixel on the axis in the middle of bone 2 belongs to bone 2.
    const glm::dvec2 mid = 0.5 * (pts[2] + pts[3]);
    EXPECT_EQ(m.at(int(mid.x), int(mid.y)), 2);
}

TEST(Regions, CardsReproduceLayerAtRestAndBlendAcrossJoints) {
    LayerStack st;
    st.canvas_width = 200;
    st.canvas_height = 160;
    const std::vector<glm::dvec2> pts{{100, 158}, {100, 110}, {140, 80}};
    // Layer image offset on the canvas and smaller than it, to exercise uv vs canvas mapping.
    st.layers.push_back(test::draw_layer("background", 200, 160, {{{0, 80}, {200, 80}, 300}}));
    st.layers.push_back(test::draw_layer("stem", 90, 120, {{pts[0], pts[1], 5}, {pts[1], pts[2], 5}}, 70, 40));
    const RigData rig = chain_rig(pts, "stem");
    std::vector<LayerRegionReport> rep;
    auto cards = build_cards(rig, st, {}, &rep);
    ASSERT_TRUE(cards) << cards.error().to_string();
    ASSERT_EQ(cards->meshes.size(), 2u);
    EXPECT_TRUE(mesh_is_static(cards->meshes[0]));
    EXPECT_FALSE(mesh_is_static(cards->meshes[1]));
    EXPECT_DOUBLE_EQ(rep[0].coverage, 1.0);
    EXPECT_DOUBLE_EQ(rep[1].coverage, 1.0);
    check_cards(*cards, st, rig);
    // Rest pose: skinning is the identity, so vertices stay put (also for the static layer).
    const auto mats = bone_skinning_matrices(rig, Pose::rest(rig));
    for (const auto& m : cards->meshes)
        for (const auto& v : m.vertices) {
            const glm::dvec2 p = skin_vertex(v, mats);
            EXPECT_NEAR(p.x, v.rest.x, 1e-9);
            EXPECT_NEAR(p.y, v.rest.y, 1e-9);
        }
    // Weights: far from the joint one bone, near it a blend of both, 50/50 on the bisector.
    const glm::dvec2 J = pts[1];
    const glm::dvec2 mdir = glm::normalize(glm::normalize(pts[1] - pts[0]) + glm::normalize(pts[2] - pts[1]));
    int blended = 0;
    for (const auto& v : cards->meshes[1].vertices) {
        const double s = glm::dot(v.rest - J, mdir);
        const double along0 = glm::length(v.rest - 0.5 * (pts[0] + pts[1]));
        if (along0 < 10) {
            EXPECT_FLOAT_EQ(v.weights[0], 1.0f);
        }
        if (glm::length(v.rest - J) < 8 && std::abs(s) < 6) {
            EXPECT_GT(v.weights[1], 0.0f);
            ++blended;
        }
        if (glm::length(v.rest - J) < 6 && std::abs(s) < 1e-9) {
            EXPECT_NEAR(v.weights[0], 0.5f, 1e-6f);
        }
    }
    EXPECT_GT(blended, 3);
}

TEST(Regions, AutoSkeletonTreeIsFullyCoveredWithCards) {
    LayerStack st;
    st.canvas_width = 200;
    st.canvas_height = 160;
    const glm::dvec2 J1(100, 100), J2(130, 70);
    st.layers.push_back(test::draw_layer("culm", 200, 160, {{{100, 200}, J1, 6}, {J1, {60, 40}, 4}, {J1, J2, 5},
                                                            {J2, {120, 20}, 3}, {J2, {175, 45}, 3}}));
    // Leaves with a ragged outline (pixels the a1..a6 regions miss) on the layer above.
    std::vector<Stroke> leaves;
    for (int i = 0; i < 6; ++i) leaves.push_back({{60.0 + 20 * i, 40.0 + 5 * (i % 2)}, {70.0 + 20 * i, 25.0}, 3.5});
    leaves.push_back({{30, 120}, {31, 121}, 4});  // a dot: nearest bone takes it
    st.layers.push_back(test::draw_layer("leaf", 200, 160, leaves));
    auto rig = auto_skeleton(st, {});
    ASSERT_TRUE(rig) << rig.error().to_string();
    std::vector<LayerRegionReport> rep;
    auto cards = build_cards(*rig, st, {}, &rep);
    ASSERT_TRUE(cards) << cards.error().to_string();
    for (const auto& r : rep) {
        EXPECT_EQ(r.covered_pixels, r.opaque_pixels) << r.layer;
        EXPECT_DOUBLE_EQ(r.coverage, 1.0) << r.layer;
    }
    EXPECT_GT(rep[0].branches, 2);
    check_cards(*cards, st, *rig);
}

TEST(Regions, RectanglesForAPersonLikeRig) {
    LayerStack st;
    st.canvas_width = 120;
    st.canvas_height = 200;
    // torso hip(60,110)->neck(60,50); thigh hip->knee(70,160): a torso layer and a thigh layer.
    st.layers.push_back(test::draw_layer("torso", 120, 200, {{{60, 110}, {60, 50}, 14}}));
    st.layers.push_back(test::draw_layer("thigh_l", 120, 200, {{{60, 110}, {70, 160}, 9}}));
    RigData r;
    r.layer_names = {"torso", "thigh_l"};
    r.groups.push_back({});
    r.nodes = {{"hip", {60, 110}, false}, {"neck", {60, 50}, false}, {"knee_l", {70, 160}, false}};
    Bone torso{"torso", 0, 1, 0, 0, RectRegion{12, 6, 6}};
    Bone thigh{"thigh_l", 0, 2, 0, 1, RectRegion{8, 8, 4}};
    r.bones = {torso, thigh};
    ASSERT_EQ(build_topology(r), "");
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(r, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    // The rectangle's corners: hip - 6 px along the bone, +-12 px across.
    const RegionMap& tm = (*maps)[0];
    ASSERT_EQ(tm.regions.size(), 1u);
    const auto& a = tm.regions[0].a;
    EXPECT_NEAR(glm::length(a[0] - a[5]), 24, 1e-9);
    EXPECT_NEAR(glm::length(a[0] - a[2]), 60 + 12, 1e-9);
    // Pixels inside the rectangle are in the region; the round caps beyond it are not, but still
    // belong to the bone (nearest fill): 100 % coverage.
    EXPECT_EQ(tm.in_region[static_cast<std::size_t>(80) * 120 + 60], 1);
    EXPECT_EQ(tm.in_region[static_cast<std::size_t>(38) * 120 + 60], 0);
    EXPECT_EQ(tm.at(60, 38), 0);
    for (const auto& x : rep) EXPECT_DOUBLE_EQ(x.coverage, 1.0);
    EXPECT_LT(rep[0].region_pixels, rep[0].opaque_pixels);
    auto cards = build_cards(r, st, {}, *maps);
    ASSERT_TRUE(cards);
    check_cards(*cards, st, r);
}

// A leaf hung on its branch (another layer) opens a chain on the leaf layer: two leaves of two
// bones each = 2 branches there. A boneless layer has an empty map (at() = -1) but its opaque
// pixels are still counted and carried whole (coverage 1).
TEST(Regions, BranchesOnHungLayersAndBonelessLayers) {
    LayerStack st;
    st.canvas_width = 200;
    st.canvas_height = 200;
    st.layers.push_back(test::draw_layer("background", 200, 200, {{{10, 10}, {190, 10}, 5}}));
    st.layers.push_back(test::draw_layer("branch", 200, 200, {{{100, 190}, {100, 60}, 5}}));
    st.layers.push_back(test::draw_layer("leaf", 200, 200, {{{100, 120}, {140, 100}, 4}, {{100, 80}, {60, 60}, 4}}));
    RigData r;
    r.layer_names = {"branch", "leaf"};
    r.groups.push_back({});
    r.nodes = {{"n0", {100, 190}, true}, {"n1", {100, 120}, false}, {"n2", {100, 80}, false},
               {"l0", {120, 110}, false}, {"l1", {140, 100}, false}, {"m0", {80, 70}, false}, {"m1", {60, 60}, false}};
    r.bones = {{"b0", 0, 1, 0, 0, {}}, {"b1", 1, 2, 0, 0, {}},
               {"la", 1, 3, 0, 1, {}}, {"lb", 3, 4, 0, 1, {}}, {"ma", 2, 5, 0, 1, {}}, {"mb", 5, 6, 0, 1, {}}};
    ASSERT_EQ(build_topology(r), "");
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(r, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    ASSERT_EQ(rep.size(), 3u);
    EXPECT_EQ(rep[1].bones, 2);
    EXPECT_EQ(rep[1].branches, 1);
    EXPECT_EQ(rep[2].bones, 4);
    EXPECT_EQ(rep[2].branches, 2);
    EXPECT_EQ(rep[0].bones, 0);
    EXPECT_GT(rep[0].opaque_pixels, 1000);
    EXPECT_DOUBLE_EQ(rep[0].coverage, 1.0);
    const RegionMap& bg = (*maps)[0];
    EXPECT_TRUE(bg.bone.empty());
    EXPECT_EQ(bg.width, 200);
    EXPECT_EQ(bg.at(100, 10), -1);
    for (const auto& x : rep) EXPECT_EQ(x.covered_pixels, x.opaque_pixels);
    auto cards = build_cards(r, st, {}, *maps);
    ASSERT_TRUE(cards) << cards.error().to_string();
    ASSERT_EQ(cards->meshes.size(), 3u);
    EXPECT_TRUE(mesh_is_static(cards->meshes[0]));
    check_cards(*cards, st, r);
}

// The nearest-bone fill against brute force: blobs far from any bone's a1..a6 region (a disc
// beside a stroke, a stroke with no bone, specks at the image's left edge) must each go to the
// bone whose axis is nearest their pixel centre (first in bone order on ties). Searches start
// from a neighbour's bone as their bound, some (a blob's first pixel, at x = 0 or after
// background) without one, and answers are reused across neighbours within their margins.
TEST(Regions, PixelsOutsideAllRegionsGoToTheNearestBone) {
    LayerStack st;
    st.canvas_width = 240;
    st.canvas_height = 150;
    const std::vector<Stroke> strokes{{{40, 140}, {40, 20}, 5},     {{40, 80}, {120, 40}, 4},
                                      {{200, 140}, {200, 30}, 5},   {{60, 120}, {100, 120}, 14},
                                      {{150, 60}, {180, 100}, 3},   {{0, 10}, {6, 12}, 2},
                                      {{1, 70}, {1, 90}, 1.5},      {{120, 140}, {160, 141}, 6}};
    st.layers.push_back(test::draw_layer("plant", 240, 150, strokes));
    RigData r;
    r.layer_names = {"plant"};
    r.groups.push_back({});
    r.nodes = {{"a0", {40, 140}, true}, {"a1", {40, 80}, false}, {"a2", {40, 20}, false},
               {"b1", {120, 40}, false}, {"c0", {200, 140}, true}, {"c1", {200, 30}, false}};
    r.bones = {{"a_0", 0, 1, 0, 0, {}}, {"a_1", 1, 2, 0, 0, {}}, {"b_0", 1, 3, 0, 0, {}}, {"c_0", 4, 5, 0, 0, {}}};
    ASSERT_EQ(build_topology(r), "");
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(r, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    const RegionMap& m = (*maps)[0];
    long outside = 0;
    for (int y = 0; y < m.height; ++y)
        for (int x = 0; x < m.width; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * m.width + x;
            if (st.layers[0].image.alpha(x, y) <= 1.0f / 255) {
                EXPECT_EQ(m.bone[i], -1);
                continue;
            }
            if (m.in_region[i]) continue;
            ++outside;
            const glm::dvec2 c(x + 0.5, y + 0.5);
            int best = -1;
            double bd = 1e300;
            for (std::size_t b = 0; b < r.bones.size(); ++b) {
                const glm::dvec2 A = r.nodes[r.bones[b].from].pos, B = r.nodes[r.bones[b].to].pos;
                const glm::dvec2 ab = B - A;
                const double t = std::clamp(glm::dot(c - A, ab) / glm::dot(ab, ab), 0.0, 1.0);
                const glm::dvec2 d = c - (A + t * ab);
                if (glm::dot(d, d) < bd) { bd = glm::dot(d, d); best = static_cast<int>(b); }
            }
            EXPECT_EQ(m.bone[i], best) << x << "," << y;
        }
    EXPECT_GT(outside, 1000);  // the disc, the boneless strokes and the specks
    EXPECT_EQ(rep[0].region_pixels + outside, rep[0].opaque_pixels);
    EXPECT_EQ(rep[0].covered_pixels, rep[0].opaque_pixels);
}

// A boneless layer's opaque count (asked for by the report) on an image whose pixel count is not
// a multiple of the 16-pixel groups the count reads, against a direct count.
TEST(Regions, BonelessLayerCountIsExactOnAnyImageSize) {
    LayerStack st;
    st.canvas_width = 60;
    st.canvas_height = 50;
    st.layers.push_back(test::draw_layer("background", 37, 23, {{{3, 3}, {30, 20}, 4}}, 2, 1));
    st.layers.push_back(test::draw_layer("stem", 60, 50, {{{30, 48}, {30, 5}, 4}}));
    st.layers[0].image.at(36, 22)[3] = 0.5f;  // the very last pixel, in the scalar tail
    st.layers[0].image.at(35, 22)[3] = 0.5f / 255;  // below the threshold
    long direct = 0;
    for (int y = 0; y < 23; ++y)
        for (int x = 0; x < 37; ++x) direct += st.layers[0].image.alpha(x, y) > 1.0f / 255 ? 1 : 0;
    const RigData r = chain_rig({{30, 48}, {30, 25}, {30, 5}}, "stem");
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(r, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    EXPECT_EQ(rep[0].opaque_pixels, direct);
    EXPECT_GT(direct, 100);
    // Without a report the boneless layer is not read at all; the maps are the same.
    auto quiet = compute_regions(r, st, {});
    ASSERT_TRUE(quiet);
    EXPECT_EQ((*quiet)[1].bone, (*maps)[1].bone);
    EXPECT_TRUE((*quiet)[0].bone.empty());
}

/// Two unrelated two-bone sticks a0-a1-a2 and b0-b1-b2 on layer "leaf" (bones a_0, a_1 = 0, 1;
/// b_0, b_1 = 2, 3), each its own root.
RigData two_sticks_rig(glm::dvec2 a0, glm::dvec2 a1, glm::dvec2 a2, glm::dvec2 b0, glm::dvec2 b1, glm::dvec2 b2) {
    RigData r;
    r.layer_names = {"leaf"};
    r.groups.push_back({});
    r.nodes = {{"a0", a0, true}, {"a1", a1, false}, {"a2", a2, false},
               {"b0", b0, true}, {"b1", b1, false}, {"b2", b2, false}};
    r.bones = {{"a_0", 0, 1, 0, 0, {}}, {"a_1", 1, 2, 0, 0, {}}, {"b_0", 3, 4, 0, 0, {}}, {"b_1", 4, 5, 0, 0, {}}};
    EXPECT_EQ(build_topology(r), "");
    return r;
}

// Two unrelated sticks side by side on one layer (each its own root and two-bone chain), one
// turned rigidly by a pose: no card triangle may bridge them (that stretched texture into streaks
// in the bamboo plates), while the rest mesh still draws every opaque pixel exactly once. Three
// layouts: touching on a cell line (vertex copies there), touching inside cells (split cells),
// and 3 px apart (partly transparent cells beside the other stick).
TEST(Regions, UnrelatedBonesDoNotShareCardVertices) {
    const std::array<std::pair<double, double>, 3> layouts{{{40, 48}, {42, 50}, {40, 51}}};  // x of A, B; radius 4
    for (const auto& [xa, xb] : layouts) {
        SCOPED_TRACE(xb - xa);
        LayerStack st;
        st.canvas_width = 120;
        st.canvas_height = 160;
        const glm::dvec2 a0(xa, 150), a1(xa, 90), a2(xa, 30), b0(xb, 150), b1(xb, 90), b2(xb, 30);
        st.layers.push_back(test::draw_layer("leaf", 120, 160, {{a0, a1, 4}, {a1, a2, 4}, {b0, b1, 4}, {b1, b2, 4}}));
        const RigData r = two_sticks_rig(a0, a1, a2, b0, b1, b2);
        RegionOptions opt;
        auto cards = build_cards(r, st, opt);
        ASSERT_TRUE(cards) << cards.error().to_string();
        ASSERT_EQ(cards->meshes.size(), 1u);
        check_cards(*cards, st, r);  // covers every opaque pixel, exactly once, uv exact at rest
        // Turn stick B rigidly by 0.6 rad about its root (both bones: world rotations).
        Pose pose = Pose::rest(r);
        pose.bone_angle[2] = pose.bone_angle[3] = 0.6;
        const auto mats = bone_skinning_matrices(r, pose);
        const CardMesh& m = cards->meshes[0];
        std::vector<glm::dvec2> p;
        for (const auto& v : m.vertices) p.push_back(skin_vertex(v, mats));
        // Rigid motion keeps every within-stick edge at its rest length (<= the cell diagonal).
        const double limit = 2 * opt.grid_px * 1.0;
        double longest = 0;
        for (const auto& t : m.triangles)
            for (int k = 0; k < 3; ++k) longest = std::max(longest, glm::length(p[t[k]] - p[t[(k + 1) % 3]]));
        EXPECT_LE(longest, limit);
        // No triangle mixes the sticks' bones (A: 0, 1; B: 2, 3).
        long mixed = 0;
        for (const auto& t : m.triangles) {
            bool on_a = false, on_b = false;
            for (int k = 0; k < 3; ++k)
                for (int j = 0; j < kMaxInfluences; ++j)
                    if (m.vertices[t[k]].weights[j] > 0) (m.vertices[t[k]].bones[j] < 2 ? on_a : on_b) = true;
            mixed += on_a && on_b ? 1 : 0;
        }
        EXPECT_EQ(mixed, 0);
        // Both sticks really moved apart: the tip of B is far from its rest place.
        EXPECT_GT(glm::length(node_positions(r, pose)[5] - b2), 50);
        if (xb - xa == 8) {
            // Touching along the cell line x = 44: one vertex copy per stick there.
            int copies = 0;
            for (std::size_t i = 0; i < m.vertices.size(); ++i)
                for (std::size_t j = i + 1; j < m.vertices.size(); ++j)
                    if (m.vertices[i].rest == m.vertices[j].rest) ++copies;
            EXPECT_GT(copies, 20);
        }
    }
}

TEST(Regions, CardsJoinIslandsToTheLeafAroundThem) {
    // Two unrelated sticks side by side (a: x 20..27, b: x 40..47). The region map hands a patch
    // in the middle of stick b to bone a (what an overlapping neighbour's polygon does): that
    // patch does not touch a's axis, so the cards bind it to b, the leaf it lies in; pieces on a's
    // own axis stay a's even when cut apart.
    LayerStack st;
    st.canvas_width = 80;
    st.canvas_height = 100;
    const glm::dvec2 a0(24, 95), a1(24, 5), b0(44, 95), b1(44, 5);
    st.layers.push_back(test::draw_layer("leaf", 80, 100, {{a0, a1, 4}, {b0, b1, 4}}));
    RigData r;
    r.layer_names = {"leaf"};
    r.groups.push_back({});
    r.nodes = {{"a0", a0, true}, {"a1", a1, false}, {"b0", b0, true}, {"b1", b1, false}};
    r.bones = {{"a", 0, 1, 0, 0, {}}, {"b", 2, 3, 0, 0, {}}};
    ASSERT_EQ(build_topology(r), "");
    auto maps = compute_regions(r, st, {});
    ASSERT_TRUE(maps) << maps.error().to_string();
    RegionMap& m = (*maps)[0];
    // The patch: b's pixels in rows 40..59; and a cut across a (rows 70..71 labelled b) that
    // leaves a in two pieces on its own axis.
    for (int y = 40; y < 60; ++y)
        for (int x = 40; x < 48; ++x)
            if (m.at(x, y) == 1) m.bone[static_cast<std::size_t>(y) * m.width + x] = 0;
    for (int y = 70; y < 72; ++y)
        for (int x = 20; x < 28; ++x)
            if (m.at(x, y) == 0) m.bone[static_cast<std::size_t>(y) * m.width + x] = 1;
    auto cards = build_cards(r, st, {}, *maps);
    ASSERT_TRUE(cards) << cards.error().to_string();
    check_cards(*cards, st, r);
    // Vertices inside the patch (away from its border) move with b; those of stick a away from
    // the cut move with a.
    int in_patch = 0, on_a = 0;
    for (const CardVertex& v : cards->meshes[0].vertices) {
        if (v.rest.x > 41 && v.rest.x < 47 && v.rest.y > 44 && v.rest.y < 56) {
            ++in_patch;
            EXPECT_EQ(v.bones[0], 1) << "at " << v.rest.x << "," << v.rest.y;
        }
        if (v.rest.x > 21 && v.rest.x < 27 && (v.rest.y < 60 || v.rest.y > 80)) {
            ++on_a;
            EXPECT_EQ(v.bones[0], 0) << "at " << v.rest.x << "," << v.rest.y;
        }
    }
    EXPECT_GE(in_patch, 2);  // the lattice column x = 44, rows 48 and 52
    EXPECT_GE(on_a, 10);
}

// Two unrelated sticks crossing in an X on one flat layer (leaves drawn over each other). The
// crossing goes wholly to one stick and every other pixel of each stick stays with its own
// bones: the nearest-axis rule split the crossing along the bisectors into four triangles, two
// for each stick, which tore off as shards when the sticks moved apart.
TEST(Regions, CrossingSticksKeepTheirOutlinesAndTheCrossingGoesWhole) {
    LayerStack st;
    st.canvas_width = 120;
    st.canvas_height = 120;
    const glm::dvec2 a0(16, 104), a1(76, 44), a2(104, 16), b0(16, 16), b1(76, 76), b2(104, 104);
    const double radius = 4;
    st.layers.push_back(test::draw_layer("leaf", 120, 120, {{a0, a1, radius}, {a1, a2, radius}, {b0, b1, radius}, {b1, b2, radius}}));
    const RigData r = two_sticks_rig(a0, a1, a2, b0, b1, b2);
    std::vector<LayerRegionReport> rep;
    auto maps = compute_regions(r, st, {}, &rep);
    ASSERT_TRUE(maps) << maps.error().to_string();
    const RegionMap& m = (*maps)[0];
    EXPECT_EQ(rep[0].coverage, 1.0);
    const auto dist = test::seg_dist;
    std::set<int> crossing;
    long own_a = 0, own_b = 0;
    for (int y = 0; y < m.height; ++y)
        for (int x = 0; x < m.width; ++x) {
            const int lab = m.at(x, y);
            if (lab < 0) continue;
            const glm::dvec2 p(x + 0.5, y + 0.5);
            const double da = std::min(dist(p, a0, a1), dist(p, a1, a2)), db = std::min(dist(p, b0, b1), dist(p, b1, b2));
            if (da < radius - 1 && db < radius - 1) crossing.insert(lab);
            // Clear of the other stick's outline (2 px of margin): the pixel's own stick.
            if (da < radius && db > radius + 2) { ++own_a; EXPECT_LT(lab, 2) << x << "," << y; }
            if (db < radius && da > radius + 2) { ++own_b; EXPECT_GE(lab, 2) << x << "," << y; }
        }
    EXPECT_EQ(crossing.size(), 1u);  // one bone holds the whole crossing
    EXPECT_GT(own_a, 500);
    EXPECT_GT(own_b, 500);

    // The report counts the crossing (parts that will tear): about the painted overlap of the
    // two 8 px wide strokes, and nothing once each stick has a layer of its own.
    long painted_overlap = 0;
    for (int y = 0; y < m.height; ++y)
        for (int x = 0; x < m.width; ++x) {
            const glm::dvec2 p(x + 0.5, y + 0.5);
            painted_overlap += std::min(dist(p, a0, a1), dist(p, a1, a2)) < radius && std::min(dist(p, b0, b1), dist(p, b1, b2)) < radius;
        }
    EXPECT_GE(rep[0].crossing_pixels, painted_overlap * 8 / 10) << painted_overlap;
    EXPECT_LE(rep[0].crossing_pixels, painted_overlap * 2) << painted_overlap;
    LayerStack two;
    two.canvas_width = two.canvas_height = 120;
    two.layers.push_back(test::draw_layer("leaf", 120, 120, {{a0, a1, radius}, {a1, a2, radius}}));
    two.layers.push_back(test::draw_layer("leaf_2", 120, 120, {{b0, b1, radius}, {b1, b2, radius}}));
    RigData r2 = r;
    r2.layer_names = {"leaf", "leaf_2"};
    for (Bone& b : r2.bones) b.layer = b.from >= 3 ? 1 : 0;  // sticks a (nodes 0..2) and b (3..5)
    ASSERT_EQ(build_topology(r2), "");
    std::vector<LayerRegionReport> rep2;
    ASSERT_TRUE(compute_regions(r2, two, {}, &rep2));
    EXPECT_EQ(rep2[0].crossing_pixels, 0);
    EXPECT_EQ(rep2[1].crossing_pixels, 0);
}

TEST(Regions, ErrorsNameTheBoneAndLayer) {
    LayerStack st;
    st.canvas_width = 10;
    st.canvas_height = 10;
    st.layers.push_back(test::draw_layer("a", 10, 10, {}));
    RigData r = chain_rig({{5, 9}, {5, 1}}, "missing");
    auto res = build_cards(r, st, {});
    ASSERT_FALSE(res);
    EXPECT_NE(res.error().message.find("missing"), std::string::npos);
    EXPECT_NE(res.error().where.find("b0"), std::string::npos);
}

}  // namespace
}  // namespace dyntex
