// Option thickness_from_image (method.md 3.2): EI/(rho A) scales with the measured width squared.
// Closed forms: omega ∝ sqrt(EI/rho A)/L^2, so twice the width at the same length doubles every
// omega_r (f ∝ w); static tip q L^4 / (8 EI) falls by 4. Off: the paper, widths ignored.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "dyntex/core/image.hpp"
#include "dyntex/core/pose.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/modal_beam.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/rig/regions.hpp"
#include "plant_rigs.hpp"

using namespace dyntex;

namespace {

/// Two straight vertical 600 px branches of 20 bones, one group; the first is the representative.
RigData two_branches(bool thickness) {
    RigData rig;
    rig.layer_names = {"blade"};
    rig.groups.push_back({"blade", 1.0, 2.0, 0.002, 0, 4, thickness});
    for (int i = 0; i < 2; ++i) {
        const int root = test::add_node(rig, {400.0 + 300 * i, 1000}, true);
        test::add_chain(rig, root, -std::numbers::pi / 2, 30, 20, 0);
    }
    build_topology(rig);
    return rig;
}

/// Widths: w0 on the first branch's bones, w1 on the second's.
void set_widths(RigData& rig, double w0, double w1) {
    rig.bone_width_px.assign(rig.bones.size(), w0);
    for (std::size_t b = rig.bones.size() / 2; b < rig.bones.size(); ++b) rig.bone_width_px[b] = w1;
}

constexpr double kPpm = 300, kRho = 1.2, kU = 3;
constexpr int kN = 16;

std::vector<double> constant_drag(const RigData& rig) {  // bones point up: normal +x
    return std::vector<double>(rig.bones.size() * kN, 0.5 * kRho * kU * kU);
}

/// Tip x displacement (px) of each branch under the constant drag.
std::array<double, 2> static_tips(const RigData& rig) {
    auto loop = solve_plant_loop(rig, constant_drag(rig), kN, 10, kPpm, kU, kRho, PlantOptions{});
    EXPECT_TRUE(loop.is_ok()) << loop.error().to_string();
    if (!loop) return {0, 0};
    Pose pose = Pose::rest(rig);
    for (std::size_t b = 0; b < rig.bones.size(); ++b) pose.bone_angle[b] = loop->bone_angle[b * kN];
    const auto pos = node_positions(rig, pose);
    const int t0 = rig.bones[rig.bones.size() / 2 - 1].to, t1 = rig.bones.back().to;
    return {pos[t0].x - rig.nodes[t0].pos.x, pos[t1].x - rig.nodes[t1].pos.x};
}

}  // namespace

TEST(Thickness, TwiceAsWideDoublesOmega) {
    RigData rig = two_branches(true);
    set_widths(rig, 5, 10);
    const auto branches = extract_branches(rig);
    ASSERT_EQ(branches.size(), 2u);
    const auto gc = group_constants(rig, branches, kPpm, kU, kRho);
    auto s = branch_stiffness(rig, branches, gc);
    ASSERT_TRUE(s.is_ok()) << s.error().to_string();
    const double L = 2.0;
    const ModalBeam rep(L, (*s)[0], gc[0].damping_c, 4), wide(L, (*s)[1], gc[0].damping_c, 4);
    EXPECT_NEAR(rep.omega(0), 2 * std::numbers::pi * 1.0, 1e-9);  // the representative keeps f0
    for (int r = 0; r < 4; ++r) EXPECT_NEAR(wide.omega(r) / rep.omega(r), 2.0, 1e-12);
    // f ∝ w: 1.5x the width, 1.5x the frequency
    set_widths(rig, 4, 6);
    auto s2 = branch_stiffness(rig, branches, gc);
    ASSERT_TRUE(s2.is_ok());
    EXPECT_NEAR(std::sqrt((*s2)[1] / (*s2)[0]), 1.5, 1e-12);
}

TEST(Thickness, TwiceAsWideQuartersTheStaticTip) {
    RigData rig = two_branches(true);
    set_widths(rig, 5, 10);
    const auto tips = static_tips(rig);
    const auto gc = group_constants(rig, extract_branches(rig), kPpm, kU, kRho);
    const double L = 2.0, load = gc[0].drag * 0.5 * kRho * kU * kU;
    const double exact_px = load * std::pow(L, 4) / (8 * gc[0].stiffness) * kPpm;  // q L^4 / 8EI
    EXPECT_LT(std::abs(tips[0] / exact_px - 1), 1e-3);
    EXPECT_LT(std::abs(tips[1] / (exact_px / 4) - 1), 1e-3);
    EXPECT_NEAR(tips[1] / tips[0], 0.25, 1e-4);
}

TEST(Thickness, OffIgnoresWidthsBitForBit) {
    RigData plain = two_branches(false);
    RigData with = plain;
    set_widths(with, 5, 10);
    const auto drag = constant_drag(plain);
    auto a = solve_plant_loop(plain, drag, kN, 10, kPpm, kU, kRho, PlantOptions{});
    auto b = solve_plant_loop(with, drag, kN, 10, kPpm, kU, kRho, PlantOptions{});
    ASSERT_TRUE(a.is_ok() && b.is_ok());
    ASSERT_EQ(a->bone_angle.size(), b->bone_angle.size());
    EXPECT_EQ(0, std::memcmp(a->bone_angle.data(), b->bone_angle.data(), a->bone_angle.size() * sizeof(double)));
    // and both branches deflect alike, as in the paper
    const auto tips = static_tips(with);
    EXPECT_NEAR(tips[1] / tips[0], 1.0, 1e-12);
}

TEST(Thickness, OnWithoutWidthsIsAClearError) {
    RigData rig = two_branches(true);
    auto r = solve_plant_loop(rig, constant_drag(rig), kN, 10, kPpm, kU, kRho, PlantOptions{});
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.error().where, "/groups/0/thickness_from_image");
    EXPECT_NE(r.error().message.find("no measured bone widths"), std::string::npos) << r.error().message;
    set_widths(rig, 5, 0);  // second branch: nothing measured
    r = solve_plant_loop(rig, constant_drag(rig), kN, 10, kPpm, kU, kRho, PlantOptions{});
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().message.find("no width was measured"), std::string::npos) << r.error().message;
}

TEST(Thickness, MeasuresASyntheticStrokeWithin1Px) {
    // Strokes of known width W on one layer (offset on the canvas): a vertical one, pixel-aligned,
    // and one at 30 degrees (pixels whose centre is within W/2 of its axis).
    LayerStack stack;
    stack.canvas_width = 400;
    stack.canvas_height = 300;
    Layer layer;
    layer.name = "blade";
    layer.x = 10;
    layer.y = 5;
    layer.image.width = 380;
    layer.image.height = 290;
    layer.image.pixels.assign(380 * 290 * 4, 0.0f);
    const double W0 = 12, W1 = 7;
    const glm::dvec2 a1{250, 260}, d1{std::sin(0.5236), -std::cos(0.5236)};  // 30 deg off vertical
    for (int y = 0; y < 290; ++y)
        for (int x = 0; x < 380; ++x) {
            const glm::dvec2 c{x + layer.x + 0.5, y + layer.y + 0.5};
            const bool vertical = c.x >= 90 && c.x < 90 + W0 && c.y >= 20 && c.y < 280;
            const glm::dvec2 rel = c - a1;
            const double along = glm::dot(rel, d1), across = std::abs(rel.x * d1.y - rel.y * d1.x);
            const bool slanted = along >= -10 && along <= 230 && across < W1 / 2;
            if (vertical || slanted) layer.image.at(x, y)[3] = 1.0f;
        }
    stack.layers.push_back(layer);

    RigData rig;
    rig.layer_names = {"blade"};
    rig.groups.push_back({"blade", 1.0, 2.0, 0.05, std::nullopt, 4, true});
    const int r0 = test::add_node(rig, {96, 270}, true);
    test::add_chain(rig, r0, -std::numbers::pi / 2, 60, 4, 0);
    const int r1 = test::add_node(rig, a1, true);
    test::add_chain(rig, r1, std::atan2(d1.y, d1.x), 50, 4, 0);
    build_topology(rig);
    const std::vector<double> w = measure_bone_widths(rig, stack);
    ASSERT_EQ(w.size(), rig.bones.size());
    for (int b = 0; b < 4; ++b) EXPECT_NEAR(w[b], W0, 1.0) << "bone " << b;
    for (int b = 4; b < 8; ++b) EXPECT_NEAR(w[b], W1, 1.0) << "bone " << b;
    // and the solver takes them: the thin branch is (7/12)^2 as stiff as the representative
    rig.bone_width_px = w;
    rig.groups[0].representative_bone = 0;
    const auto branches = extract_branches(rig);
    auto s = branch_stiffness(rig, branches, group_constants(rig, branches, kPpm, kU, kRho));
    ASSERT_TRUE(s.is_ok()) << s.error().to_string();
    EXPECT_NEAR(std::sqrt((*s)[1] / (*s)[0]), W1 / W0, 1.0 / W0);
    // a bone on a layer the stack lacks measures 0
    rig.layer_names = {"missing"};
    for (double v : measure_bone_widths(rig, stack)) EXPECT_EQ(v, 0.0);
}

TEST(Thickness, BakeMeasuresTheBambooLayers) {
    // dyntex bake on the bundled bamboo with the option on in every group: it reads the layers,
    // measures the widths and bakes (no "no measured bone widths" error); the loop differs from
    // the paper's.
    const std::filesystem::path src = std::filesystem::path(DYNTEX_SOURCE_DIR) / "pipeline_examples/bamboo";
    const std::string tool = DYNTEX_TOOL;
    if (!std::filesystem::exists(src / "bamboo.shot.json") || !std::filesystem::exists(tool))
        GTEST_SKIP() << "no bamboo example or no dyntex tool";
    const std::filesystem::path dir = std::filesystem::path(DYNTEX_BINARY_DIR) / "plant_thickness_bake";
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    auto rig = read_json_file((src / "bamboo.rig.json").string());
    auto shot = read_json_file((src / "bamboo.shot.json").string());
    ASSERT_TRUE(rig.is_ok() && shot.is_ok());
    for (auto& g : (*rig)["groups"]) g["thickness_from_image"] = true;
    (*shot)["rig"] = (dir / "thick.rig.json").string();
    (*shot)["layers"]["psd"] = (src / "bamboo.psd").string();
    std::ofstream(dir / "thick.rig.json") << rig->dump();
    std::ofstream(dir / "thick.shot.json") << shot->dump();
    const std::string on = (dir / "on.motion.json").string(), off = (dir / "off.motion.json").string();
    const std::string cmd_on = tool + " bake " + (dir / "thick.shot.json").string() + " -o " + on + " 2>/dev/null";
    const std::string cmd_off = tool + " bake " + (src / "bamboo.shot.json").string() + " -o " + off + " 2>/dev/null";
    ASSERT_EQ(std::system(cmd_on.c_str()), 0) << cmd_on;
    ASSERT_EQ(std::system(cmd_off.c_str()), 0) << cmd_off;
    auto read_bytes = [](const std::string& f) {
        std::ifstream in(f, std::ios::binary);
        return std::string(std::istreambuf_iterator<char>(in), {});
    };
    const std::string a = read_bytes(on + ".bin"), b = read_bytes(off + ".bin");
    EXPECT_FALSE(a.empty());
    EXPECT_NE(a, b);
    std::filesystem::remove_all(dir);
}
