// Opaque masks (built once per stack) against a direct reading of alpha, and regions from them
// equal, bit for bit, regions computed from the stack itself.
#include <gtest/gtest.h>

#include "dyntex/rig/auto_skeleton.hpp"
#include "dyntex/rig/opaque_masks.hpp"
#include "rig_test_util.hpp"

using namespace dyntex;

namespace {

LayerStack two_layer_stack() {
    LayerStack st;
    st.canvas_width = 160;
    st.canvas_height = 120;
    st.layers.push_back(test::draw_layer("background", 160, 120, {{{0, 5}, {159, 5}, 6}}));
    // Strokes touching the image's left and right edges and rows holding several separate runs.
    st.layers.push_back(test::draw_layer("plant", 150, 110,
                                         {{{20, 105}, {20, 10}, 4}, {{60, 105}, {70, 15}, 3},
                                          {{20, 60}, {0, 40}, 3}, {{70, 50}, {149, 30}, 3}},
                                         5, 4));
    st.layers[1].image.at(100, 100)[3] = 0.5f / 255;  // below the threshold: background
    st.layers[1].image.at(101, 100)[3] = 2.0f / 255;  // a one-pixel run
    return st;
}

RigData plant_rig() {
    RigData r;
    r.layer_names = {"plant"};
    r.groups.push_back({});
    r.nodes = {{"a0", {20, 105}, true}, {"a1", {20, 60}, false}, {"a2", {20, 10}, false},
               {"b0", {60, 105}, true}, {"b1", {70, 15}, false}, {"c1", {2, 42}, false}};
    r.bones = {{"a_0", 0, 1, 0, 0, {}}, {"a_1", 1, 2, 0, 0, {}}, {"b_0", 3, 4, 0, 0, {}}, {"c_0", 1, 5, 0, 0, {}}};
    EXPECT_EQ(build_topology(r), "");
    return r;
}

TEST(OpaqueMasks, MatchAlphaRunsAndSpans) {
    const LayerStack st = two_layer_stack();
    const double thr = 1.0 / 255;
    const OpaqueMasks m = opaque_masks(st, thr);
    ASSERT_EQ(m.layers.size(), st.layers.size());
    for (std::size_t li = 0; li < st.layers.size(); ++li) {
        const ImageRGBA& img = st.layers[li].image;
        const LayerMask& lm = m.layers[li];
        ASSERT_EQ(lm.width, img.width);
        ASSERT_EQ(lm.height, img.height);
        ASSERT_EQ(lm.row_run.size(), static_cast<std::size_t>(img.height) + 1);
        long count = 0;
        for (int y = 0; y < img.height; ++y) {
            std::vector<std::uint8_t> from_runs(static_cast<std::size_t>(img.width), 0);
            int prev_end = -2;
            for (int k = lm.row_run[y]; k < lm.row_run[y + 1]; ++k) {
                const int a = lm.runs[2 * k], b = lm.runs[2 * k + 1];
                ASSERT_LE(a, b);
                ASSERT_GT(a, prev_end + 1) << "runs are maximal and ordered";
                prev_end = b;
                for (int x = a; x <= b; ++x) from_runs[x] = 1;
            }
            int lo = img.width, hi = -1;
            for (int x = 0; x < img.width; ++x) {
                const std::uint8_t o = img.alpha(x, y) > thr ? 1 : 0;
                ASSERT_EQ(lm.mask[static_cast<std::size_t>(y) * img.width + x], o) << x << "," << y;
                ASSERT_EQ(from_runs[x], o) << x << "," << y;
                count += o;
                if (o) { lo = std::min(lo, x); hi = std::max(hi, x); }
            }
            EXPECT_EQ(lm.row_lo[y], lo);
            EXPECT_EQ(lm.row_hi[y], hi);
        }
        EXPECT_EQ(lm.opaque, count);
        EXPECT_GT(count, 0);
    }
    // The test layer really has rows of several runs, and a run at each image edge.
    const LayerMask& p = m.layers[1];
    int most = 0;
    for (int y = 0; y < p.height; ++y) most = std::max(most, p.row_run[y + 1] - p.row_run[y]);
    EXPECT_GE(most, 3);
}

TEST(OpaqueMasks, RegionsFromMasksEqualRegionsFromTheStack) {
    const LayerStack st = two_layer_stack();
    const RigData r = plant_rig();
    const RegionOptions opt;
    std::vector<LayerRegionReport> rep_a, rep_b;
    auto a = compute_regions(r, st, opt, &rep_a);
    ASSERT_TRUE(a) << a.error().to_string();
    auto b = compute_regions(r, st, opaque_masks(st, opt.alpha_threshold), opt, &rep_b);
    ASSERT_TRUE(b) << b.error().to_string();
    ASSERT_EQ(a->size(), b->size());
    for (std::size_t i = 0; i < a->size(); ++i) {
        EXPECT_EQ((*a)[i].bone, (*b)[i].bone);
        EXPECT_EQ((*a)[i].in_region, (*b)[i].in_region);
        ASSERT_EQ((*a)[i].regions.size(), (*b)[i].regions.size());
        for (std::size_t k = 0; k < (*a)[i].regions.size(); ++k) {
            EXPECT_EQ((*a)[i].regions[k].bone, (*b)[i].regions[k].bone);
            for (int j = 0; j < 6; ++j) EXPECT_EQ((*a)[i].regions[k].a[j], (*b)[i].regions[k].a[j]);
        }
        EXPECT_EQ(rep_a[i].opaque_pixels, rep_b[i].opaque_pixels);
        EXPECT_EQ(rep_a[i].covered_pixels, rep_b[i].covered_pixels);
        EXPECT_EQ(rep_a[i].region_pixels, rep_b[i].region_pixels);
        EXPECT_EQ(rep_a[i].overlap_pixels, rep_b[i].overlap_pixels);
    }
    // Every opaque pixel of the rigged layer is labelled, every background pixel is -1.
    const RegionMap& pm = (*b)[1];
    for (int y = 0; y < pm.height; ++y)
        for (int x = 0; x < pm.width; ++x)
            EXPECT_EQ(pm.at(x, y) >= 0, st.layers[1].image.alpha(x, y) > opt.alpha_threshold) << x << "," << y;
}

TEST(OpaqueMasks, MasksOfAnotherStackAreRefused) {
    const LayerStack st = two_layer_stack();
    const RigData r = plant_rig();
    OpaqueMasks m = opaque_masks(st, 1.0 / 255);
    m.layers.pop_back();
    auto res = compute_regions(r, st, m, {});
    ASSERT_FALSE(res);
    EXPECT_NE(res.error().message.find("layer count"), std::string::npos);
    m = opaque_masks(st, 1.0 / 255);
    m.layers[1].width -= 1;
    res = compute_regions(r, st, m, {});
    ASSERT_FALSE(res);
    EXPECT_NE(res.error().where.find("plant"), std::string::npos);
}

// The automatic skeleton from prebuilt masks (one pass over alpha instead of one per use) is the
// skeleton from the stack itself, node for node; masks of another stack are refused.
TEST(OpaqueMasks, AutoSkeletonFromMasksEqualsItFromTheStack) {
    const LayerStack st = two_layer_stack();
    AutoSkeletonOptions opt;
    std::vector<AutoSkeletonLayerReport> rep_a, rep_b;
    auto a = auto_skeleton(st, opt, &rep_a);
    auto b = auto_skeleton(st, opaque_masks(st, opt.alpha_threshold), opt, &rep_b);
    ASSERT_TRUE(a) << a.error().to_string();
    ASSERT_TRUE(b) << b.error().to_string();
    ASSERT_GT(a->bones.size(), 3u);
    ASSERT_EQ(a->nodes.size(), b->nodes.size());
    for (std::size_t i = 0; i < a->nodes.size(); ++i) {
        EXPECT_EQ(a->nodes[i].name, b->nodes[i].name);
        EXPECT_EQ(a->nodes[i].pos, b->nodes[i].pos);
        EXPECT_EQ(a->nodes[i].fixed, b->nodes[i].fixed);
    }
    ASSERT_EQ(a->bones.size(), b->bones.size());
    for (std::size_t i = 0; i < a->bones.size(); ++i) {
        EXPECT_EQ(a->bones[i].name, b->bones[i].name);
        EXPECT_EQ(a->bones[i].from, b->bones[i].from);
        EXPECT_EQ(a->bones[i].to, b->bones[i].to);
        EXPECT_EQ(a->bones[i].layer, b->bones[i].layer);
    }
    ASSERT_EQ(rep_a.size(), rep_b.size());
    for (std::size_t i = 0; i < rep_a.size(); ++i) {
        EXPECT_EQ(rep_a[i].rigged, rep_b[i].rigged);
        EXPECT_EQ(rep_a[i].skipped_because, rep_b[i].skipped_because);
        EXPECT_EQ(rep_a[i].bones, rep_b[i].bones);
    }
    OpaqueMasks m = opaque_masks(st, opt.alpha_threshold);
    m.layers[1].height -= 1;
    auto c = auto_skeleton(st, m, opt);
    ASSERT_FALSE(c);
    EXPECT_NE(c.error().where.find("plant"), std::string::npos);
}

}  // namespace
