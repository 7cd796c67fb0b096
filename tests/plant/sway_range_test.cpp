// The representative branch and the linear beam's range (method.md 3.1, 3.2). With one
// EI/(rho A) per group (eq. 10), a cantilever's static tip under a uniform load is q L^4 / (8 EI),
// so its sway as a share of its length grows as L^3. The default representative is the group's
// longest branch, so that A0 (eq. 11, on the representative) bounds every branch's sway; a
// shorter one named by the rig makes the longer branches sway past the small-deflection range,
// which the bake reports (over_sway).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "dyntex/plant/plant.hpp"
#include "plant_rigs.hpp"

using namespace dyntex;

namespace {

constexpr double kPpm = 200, kRho = 1.2, kU = 3, kA0 = 0.1;
constexpr int kN = 16;
// Mode 1's static tip under a uniform load over the exact q L^4 / 8 EI (normalised shape:
// V_1(L) = 2, integral 2 sigma_1 / beta_1 L; beta_1 L = 1.875104, sigma_1 = 0.734096).
const double kMode1Share = 8 * 2 * (2 * 0.734096 / 1.875104) / std::pow(1.875104, 4);

/// One group, three straight vertical branches of 20 px bones: 200, 400 and 600 px long.
RigData three_lengths() {
    RigData rig;
    rig.layer_names = {"blade"};
    rig.groups.push_back({"blade", 1.0, 2.0, kA0, std::nullopt, 4, false});
    for (int i = 0; i < 3; ++i) {
        const int root = test::add_node(rig, {300.0 + 200 * i, 1000}, true);
        test::add_chain(rig, root, -std::numbers::pi / 2, 20, 10 * (i + 1), 0);
    }
    build_topology(rig);
    return rig;
}

/// The peak sway of each branch under the reference wind held still (eq. 11's condition).
std::vector<double> static_sway(const RigData& rig) {
    const std::vector<double> drag(rig.bones.size() * kN, 0.5 * kRho * kU * kU);  // bones point up: normal +x
    auto loop = solve_plant_loop(rig, drag, kN, 10, kPpm, kU, kRho, PlantOptions{});
    EXPECT_TRUE(loop.is_ok()) << loop.error().to_string();
    return loop ? loop->peak_sway : std::vector<double>{};
}

}  // namespace

TEST(SwayRange, LongestBranchIsTheDefaultRepresentativeAndSwaysA0) {
    const RigData rig = three_lengths();
    const auto branches = extract_branches(rig);
    ASSERT_EQ(branches.size(), 3u);
    const auto gc = group_constants(rig, branches, kPpm, kU, kRho);
    ASSERT_EQ(gc.size(), 1u);
    EXPECT_EQ(gc[0].representative_branch, 2);
    EXPECT_NEAR(gc[0].representative_length_m, 600 / kPpm, 1e-9);
    const std::vector<double> sway = static_sway(rig);
    ASSERT_EQ(sway.size(), 3u);
    // A0 is the representative's mode-1 static tip; with four modes the tip is q L^4 / 8 EI, of
    // which mode 1 alone gives 8 V_1(L) (2 sigma_1 / beta_1 L) / (beta_1 L)^4 = 1.0134.
    EXPECT_NEAR(sway[2], kA0 / kMode1Share, 2e-3 * kA0);
    // Same stiffness, uniform load: sway / L as L^3.
    EXPECT_NEAR(sway[1] / sway[2], std::pow(400.0 / 600.0, 3), 1e-3);
    EXPECT_NEAR(sway[0] / sway[2], std::pow(200.0 / 600.0, 3), 1e-3);
    EXPECT_TRUE(over_sway(rig, branches, sway).empty());
}

TEST(SwayRange, AShortRepresentativeMakesTheLongBranchesSwayPastTheLinearRange) {
    RigData rig = three_lengths();
    rig.groups[0].representative_bone = 0;  // the 200 px branch
    const auto branches = extract_branches(rig);
    const std::vector<double> sway = static_sway(rig);
    ASSERT_EQ(sway.size(), 3u);
    EXPECT_NEAR(sway[0], kA0 / kMode1Share, 2e-3 * kA0);
    EXPECT_NEAR(sway[1], 8 * sway[0], 0.01 * sway[1]);   // (400 / 200)^3
    EXPECT_NEAR(sway[2], 27 * sway[0], 0.01 * sway[2]);  // (600 / 200)^3: 2.8 times its length
    const std::vector<OverSway> over = over_sway(rig, branches, sway);
    ASSERT_EQ(over.size(), 1u);
    EXPECT_EQ(over[0].group, 0);
    EXPECT_EQ(over[0].branches, 2);
    EXPECT_EQ(over[0].group_branches, 3);
    EXPECT_EQ(over[0].first_bone, branches[2].bones.front());
    EXPECT_NEAR(over[0].length_px, 600, 1e-9);
    EXPECT_DOUBLE_EQ(over[0].peak, sway[2]);
    // The bake reports the same.
    PlantReport rep;
    const std::vector<double> drag(rig.bones.size() * kN, 0.5 * kRho * kU * kU);
    ASSERT_TRUE(bake_plant_from_drag(rig, drag, kN, 10, 24, kPpm, kU, kRho, PlantOptions{}, &rep).is_ok());
    ASSERT_EQ(rep.over_sway.size(), 1u);
    EXPECT_EQ(rep.over_sway[0].branches, 2);
}
