// Forward kinematics and skinning matrices: rest identity, length preservation, Fourier evaluation.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "dyntex/core/motion.hpp"
#include "dyntex/core/pose.hpp"

using namespace dyntex;

namespace {
RigData chain() {
    RigData rig;
    rig.nodes = {{"root", {100, 200}, true}, {"a", {100, 150}, false}, {"b", {110, 100}, false}, {"c", {140, 120}, false}};
    rig.bones = {{"b0", 0, 1}, {"b1", 1, 2}, {"b2", 1, 3}};
    rig.groups = {PlantGroup{}};
    EXPECT_EQ(build_topology(rig), "");
    return rig;
}
}  // namespace

TEST(Topology, ParentsBeforeChildren) {
    RigData rig = chain();
    EXPECT_EQ(rig.roots, std::vector<int>{0});
    EXPECT_EQ(rig.parent_bone, (std::vector<int>{-1, 0, 0}));
    EXPECT_EQ(rig.bone_order[0], 0);
}

TEST(Topology, RejectsTwoBonesIntoOneNode) {
    RigData rig = chain();
    rig.bones.push_back({"bad", 2, 3});
    EXPECT_NE(build_topology(rig), "");
}

TEST(Pose, RestIsIdentity) {
    RigData rig = chain();
    const Pose rest = Pose::rest(rig);
    const auto p = node_positions(rig, rest);
    for (std::size_t i = 0; i < p.size(); ++i) EXPECT_EQ(p[i], rig.nodes[i].pos);
    for (const auto& m : bone_skinning_matrices(rig, rest))
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) EXPECT_NEAR(m[c][r], c == r ? 1.0 : 0.0, 1e-12);
}

TEST(Pose, KeepsBoneLengthsAndMatrixMovesNodes) {
    RigData rig = chain();
    Pose pose = Pose::rest(rig);
    pose.bone_angle = {0.3, -0.2, 0.5};
    pose.roots[0].translation = {5, -3};
    const auto p = node_positions(rig, pose);
    for (const Bone& b : rig.bones) {
        const double rest_len = glm::length(rig.nodes[b.to].pos - rig.nodes[b.from].pos);
        EXPECT_NEAR(glm::length(p[b.to] - p[b.from]), rest_len, 1e-9 * rest_len);
    }
    const auto m = bone_skinning_matrices(rig, pose);
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        const Bone& bone = rig.bones[b];
        const glm::dvec3 end = m[b] * glm::dvec3(rig.nodes[bone.to].pos, 1.0);
        EXPECT_NEAR(end.x, p[bone.to].x, 1e-9);
        EXPECT_NEAR(end.y, p[bone.to].y, 1e-9);
    }
}

TEST(Motion, FourierChannelIsPeriodicAndExact) {
    Channel c;
    c.mean = 0.1;
    c.harmonics = {{0.2, -0.1}, {0.0, 0.05}};
    const double T = 3.0;
    for (double t : {0.0, 0.37, 1.2, 2.9}) {
        const double w = 2 * std::numbers::pi * t / T;
        const double expected = 0.1 + 0.2 * std::cos(w) + 0.1 * std::sin(w) - 0.05 * std::sin(2 * w);
        EXPECT_NEAR(evaluate_channel(c, t, T, true), expected, 1e-12);
        EXPECT_NEAR(evaluate_channel(c, t + T, T, true), evaluate_channel(c, t, T, true), 1e-12);
    }
}

// A loop plays in round(period x fps) frames; a walk in frames 0..ceil(duration x fps), the last
// the first at or after its end.
TEST(Motion, FrameCountOfALoopAndOfAWalk) {
    EXPECT_EQ(motion_frame_count(10.0, 24, true), 240);
    EXPECT_EQ(motion_frame_count(4.01, 24, true), 96);  // 96.24 frames: played in 96
    EXPECT_EQ(motion_frame_count(0.01, 24, true), 1);
    EXPECT_EQ(motion_frame_count(2.0, 24, false), 49);   // frame 48 at exactly the end
    EXPECT_EQ(motion_frame_count(2.08, 24, false), 51);  // the end at frame 49.92: frame 50 shows it
    EXPECT_EQ(motion_frame_count(0.1 * 3, 10, false), 4);  // 0.30000000000000004 s is 3 frames
    EXPECT_EQ(motion_frame_count(0.0, 24, false), 1);
    EXPECT_EQ(motion_frame_count(std::nan(""), 24, false), 1);
}

TEST(Motion, LocalAnglesAccumulateParentsFirstInAnyOrder) {
    // bone 2 on bone 1 on bone 0 (world); channels listed children first
    auto constant = [](ChannelKind k, int index, int parent, double v) {
        Channel c;
        c.kind = k;
        c.index = index;
        c.parent = parent;
        c.mean = v;
        return c;
    };
    Motion m;
    m.channels = {constant(ChannelKind::BoneLocalAngle, 2, 1, 0.25), constant(ChannelKind::BoneLocalAngle, 1, 0, -0.5),
                  constant(ChannelKind::BoneAngle, 0, -1, 0.125), constant(ChannelKind::BoneLocalAngle, 3, 2, 1.0)};
    const Pose p = m.evaluate(1.0, 5, 6);
    EXPECT_DOUBLE_EQ(p.bone_angle[0], 0.125);
    EXPECT_DOUBLE_EQ(p.bone_angle[1], 0.125 - 0.5);
    EXPECT_DOUBLE_EQ(p.bone_angle[2], 0.125 - 0.5 + 0.25);
    EXPECT_DOUBLE_EQ(p.bone_angle[3], 0.125 - 0.5 + 0.25 + 1.0);
    EXPECT_DOUBLE_EQ(p.bone_angle[4], 0.0);  // no channel: rest
    // a parent cycle terminates (cut where it closes)
    Motion cyc;
    cyc.channels = {constant(ChannelKind::BoneLocalAngle, 0, 1, 1.0), constant(ChannelKind::BoneLocalAngle, 1, 0, 2.0)};
    const Pose q = cyc.evaluate(0.0, 2, 3);
    EXPECT_TRUE(std::isfinite(q.bone_angle[0]) && std::isfinite(q.bone_angle[1]));
}

// A motion drives only the rig it was made for: the topology its file records must be the rig's,
// and every channel must name one of the rig's bones or nodes. Each refusal points at the part of
// the motion file that does not fit.
TEST(Motion, FitsOnlyTheRigItWasMadeFor) {
    const RigData rig = chain();
    Motion m;
    m.rig_node_count = static_cast<int>(rig.nodes.size());
    for (const Bone& b : rig.bones) m.rig_bones.push_back({b.from, b.to});
    m.channels.push_back(Channel{ChannelKind::BoneAngle, 1});
    m.channels.push_back(Channel{ChannelKind::RootX, 0});
    EXPECT_TRUE(motion_fits_rig(m, rig).is_ok());

    Motion fewer = m;
    fewer.rig_node_count += 1;
    ASSERT_FALSE(motion_fits_rig(fewer, rig).is_ok());
    EXPECT_EQ(motion_fits_rig(fewer, rig).error().where, "/node_count");
    EXPECT_NE(motion_fits_rig(fewer, rig).error().message.find("bake the motion again"), std::string::npos);

    Motion rewired = m;
    rewired.rig_bones[1] = {0, 2};  // b1 joins 1 and 2
    ASSERT_FALSE(motion_fits_rig(rewired, rig).is_ok());
    EXPECT_EQ(motion_fits_rig(rewired, rig).error().where, "/bones/1");

    // Without a recorded rig (a motion made in memory) the channels are still checked.
    Motion unknown = m;
    unknown.rig_node_count = -1;
    unknown.rig_bones.clear();
    EXPECT_TRUE(motion_fits_rig(unknown, rig).is_ok());
    unknown.channels.push_back(Channel{ChannelKind::BoneAngle, static_cast<int>(rig.bones.size())});
    ASSERT_FALSE(motion_fits_rig(unknown, rig).is_ok());
    EXPECT_EQ(motion_fits_rig(unknown, rig).error().where, "/channels/2/index");
    unknown.channels.back() = Channel{ChannelKind::RootY, static_cast<int>(rig.nodes.size())};
    EXPECT_EQ(motion_fits_rig(unknown, rig).error().where, "/channels/2/index");
    unknown.channels.back() = Channel{ChannelKind::BoneLocalAngle, 1, -1};
    EXPECT_EQ(motion_fits_rig(unknown, rig).error().where, "/channels/2/parent");
}
