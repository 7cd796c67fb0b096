// Automatic skeleton of synthetic drawn trees with known centrelines.
#include "dyntex/rig/auto_skeleton.hpp"

#include <gtest/gtest.h>

#include <map>

#include "rig_test_util.hpp"

namespace dyntex {
namespace {

using test::Stroke;

// A tree: trunk from below the layer's bottom up to J1 (100, 100); branches J1->(60, 40) and
// J1->J2 (130, 70); J2 forks into (120, 20) and (175, 45). Two junctions, three tips, one root.
const glm::dvec2 kJ1(100, 100), kJ2(130, 70);
std::vector<Stroke> tree_strokes(double r) {
    return {{{100, 200}, kJ1, r}, {kJ1, {60, 40}, r}, {kJ1, kJ2, r}, {kJ2, {120, 20}, r}, {kJ2, {175, 45}, r}};
}

double dist_to_tree(glm::dvec2 p, const std::vector<Stroke>& s) {
    double d = 1e9;
    for (const auto& k : s) {
        // The drawn stroke's tip reaches `radius` beyond the segment end along its direction.
        const glm::dvec2 u = glm::normalize(k.b - k.a);
        d = std::min(d, test::seg_dist(p, k.a, k.b + k.radius * u));
    }
    return d;
}

LayerStack tree_stack(double r) {
    LayerStack st;
    st.canvas_width = 200;
    st.canvas_height = 160;
    st.layers.push_back(test::draw_layer("tree", 200, 160, tree_strokes(r)));
    return st;
}

TEST(AutoSkeleton, SyntheticTreeCentrelinesAndTopology) {
    for (double r : {3.0, 5.0, 7.0}) {
        SCOPED_TRACE(r);
        const LayerStack st = tree_stack(r);
        AutoSkeletonOptions opt;
        opt.bone_length_px = 12;
        std::vector<AutoSkeletonLayerReport> rep;
        auto res = auto_skeleton(st, opt, &rep);
        ASSERT_TRUE(res) << res.error().to_string();
        const RigData& rig = *res;
        // Every node lies within 1.5 px of the true centrelines.
        for (const Node& n : rig.nodes) EXPECT_LT(dist_to_tree(n.pos, tree_strokes(r)), 1.5) << n.name;
        // And the centrelines are followed: samples of the true centre line lie near some bone
        // (except within a stroke radius of the junctions, where thinning is undefined).
        for (const auto& s : tree_strokes(r))
            for (double f = 0.05; f <= 0.95; f += 0.05) {
                const glm::dvec2 p = s.a + f * (s.b - s.a);
                if (p.y > 159 || glm::length(p - kJ1) < 2 * r || glm::length(p - kJ2) < 2 * r) continue;
                double d = 1e9;
                for (const Bone& b : rig.bones) d = std::min(d, test::seg_dist(p, rig.nodes[b.from].pos, rig.nodes[b.to].pos));
                EXPECT_LT(d, 1.5) << p.x << "," << p.y;
            }
        // Topology: one root at the bottom, two forks, three tips.
        ASSERT_EQ(rig.roots.size(), 1u);
        EXPECT_TRUE(rig.nodes[rig.roots[0]].fixed);
        EXPECT_GT(rig.nodes[rig.roots[0]].pos.y, 157);
        std::map<int, int> out;
        for (const Bone& b : rig.bones) ++out[b.from];
        int forks = 0, tips = 0;
        std::vector<int> fork_nodes;
        for (std::size_t n = 0; n < rig.nodes.size(); ++n) {
            if (out[static_cast<int>(n)] >= 2) { ++forks; fork_nodes.push_back(static_cast<int>(n)); }
            if (out[static_cast<int>(n)] == 0) ++tips;
        }
        EXPECT_EQ(forks, 2);
        EXPECT_EQ(tips, 3);
        EXPECT_EQ(rep[0].junctions, 2);
        EXPECT_EQ(rep[0].branches, 3);
        // The forks are at the drawn junctions, J1 nearer the root than J2.
        ASSERT_EQ(fork_nodes.size(), 2u);
        double d1 = 1e9, d2 = 1e9;
        for (int n : fork_nodes) {
            d1 = std::min(d1, glm::length(rig.nodes[n].pos - kJ1));
            d2 = std::min(d2, glm::length(rig.nodes[n].pos - kJ2));
        }
        EXPECT_LT(d1, r);  // thinning places a fork within a stroke radius
        EXPECT_LT(d2, r);
        // Tips reach the drawn stroke ends; bones ordered root -> tip (parents first).
        ASSERT_EQ(rig.bone_order.size(), rig.bones.size());
        for (std::size_t b = 0; b < rig.bones.size(); ++b)
            if (rig.parent_bone[b] >= 0) {
                EXPECT_LT(rig.parent_bone[b], static_cast<int>(b));
            }
        for (glm::dvec2 tip : {glm::dvec2(60, 40), glm::dvec2(120, 20), glm::dvec2(175, 45)}) {
            double d = 1e9;
            for (const Node& n : rig.nodes) d = std::min(d, glm::length(n.pos - tip));
            EXPECT_LT(d, r + 1.5);
        }
        // Bones about the target length.
        for (const Bone& b : rig.bones) EXPECT_LT(glm::length(rig.nodes[b.to].pos - rig.nodes[b.from].pos), 2.0 * 12);
    }
}

TEST(AutoSkeleton, SpursPrunedAndChildLayerAttached) {
    LayerStack st;
    st.canvas_width = 120;
    st.canvas_height = 120;
    // A stem with a 5 px bump (a spur after thinning) ...
    st.layers.push_back(test::draw_layer("stem", 120, 120, {{{60, 130}, {60, 10}, 4}, {{60, 60}, {67, 60}, 3}}));
    // ... and a leaf that floats beside it on the layer above (does not touch the ground).
    st.layers.push_back(test::draw_layer("leaf", 120, 120, {{{64, 50}, {100, 30}, 3}}));
    AutoSkeletonOptions opt;
    opt.spur_px = 8;
    std::vector<AutoSkeletonLayerReport> rep;
    auto res = auto_skeleton(st, opt, &rep);
    ASSERT_TRUE(res) << res.error().to_string();
    const RigData& rig = *res;
    EXPECT_EQ(rep[0].junctions, 0);
    EXPECT_EQ(rep[0].branches, 1);
    EXPECT_EQ(rep[1].attached, 1);
    ASSERT_EQ(rig.roots.size(), 1u);  // the leaf hangs from the stem: one tree
    ASSERT_EQ(rig.layer_names.size(), 2u);
    // Exactly one leaf bone starts at a stem node.
    int cross = 0;
    for (std::size_t b = 0; b < rig.bones.size(); ++b)
        cross += rig.layer_names[rig.bones[b].layer] == "leaf" && rig.parent_bone[b] >= 0 &&
                 rig.layer_names[rig.bones[rig.parent_bone[b]].layer] == "stem";
    EXPECT_EQ(cross, 1);
    // Groups per layer with parameters from the name.
    ASSERT_EQ(rig.groups.size(), 2u);
    EXPECT_LT(rig.groups[0].f0_hz, rig.groups[1].f0_hz);  // stems sway slower than leaves
}

TEST(AutoSkeleton, SkipsBackgroundHiddenAndEmptyLayersWithReasons) {
    LayerStack st;
    st.canvas_width = 64;
    st.canvas_height = 64;
    Layer bg = test::draw_layer("Background", 64, 64, {{{0, 32}, {64, 32}, 100}});
    Layer empty = test::draw_layer("Layer 3", 64, 64, {});
    Layer hidden = test::draw_layer("grass", 64, 64, {{{32, 70}, {32, 5}, 3}});
    hidden.visible = false;
    Layer grass = test::draw_layer("grass 2", 64, 64, {{{20, 70}, {25, 5}, 3}});
    st.layers = {bg, empty, hidden, grass};
    std::vector<AutoSkeletonLayerReport> rep;
    auto res = auto_skeleton(st, {}, &rep);
    ASSERT_TRUE(res) << res.error().to_string();
    ASSERT_EQ(rep.size(), 4u);
    EXPECT_FALSE(rep[0].rigged);
    EXPECT_NE(rep[0].skipped_because.find("background"), std::string::npos);
    EXPECT_NE(rep[1].skipped_because.find("no opaque"), std::string::npos);
    EXPECT_NE(rep[2].skipped_because.find("hidden"), std::string::npos);
    EXPECT_TRUE(rep[3].rigged);
    EXPECT_EQ(res->layer_names, std::vector<std::string>{"grass 2"});
    EXPECT_NEAR(res->groups[0].f0_hz, guess_plant_group("grass").f0_hz, 1e-12);
    // Nothing to rig at all: a clear error.
    LayerStack none;
    none.canvas_width = 8;
    none.canvas_height = 8;
    none.layers = {test::draw_layer("x", 8, 8, {})};
    auto bad = auto_skeleton(none, {});
    ASSERT_FALSE(bad);
    EXPECT_NE(bad.error().message.find("no layer"), std::string::npos);
}

TEST(AutoSkeleton, UserRootAndGroundLine) {
    LayerStack st;
    st.canvas_width = 100;
    st.canvas_height = 100;
    // A stroke lying across; ground line at y = 90 does not meet it -> user root at its left end.
    st.layers.push_back(test::draw_layer("vine", 100, 100, {{{10, 50}, {90, 50}, 3}}));
    AutoSkeletonOptions opt;
    opt.ground_y_px = 90;
    opt.user_roots = {{12, 50}};
    auto res = auto_skeleton(st, opt);
    ASSERT_TRUE(res) << res.error().to_string();
    ASSERT_EQ(res->roots.size(), 1u);
    EXPECT_LT(res->nodes[res->roots[0]].pos.x, 15);
}

}  // namespace
}  // namespace dyntex
