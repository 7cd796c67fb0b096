// The whole plant bake on a procedural ~1000-bone bamboo clump (and on the bundled bamboo shot
// when it is there): solvers agree, the loop is seamless, bones keep their lengths, the
// compressed motion keeps its bound and is small, and threads do not change a byte.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <sstream>

#include "dyntex/core/pose.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/wind/wind_field.hpp"
#include "plant_rigs.hpp"

using namespace dyntex;

namespace {

constexpr double kT = 10, kFps = 24, kPpm = 300, kU = 3, kRho = 1.2;
constexpr int kN = 240;

std::vector<double> gusty_drag(const RigData& rig) {
    return test::uniform_wind_drag(rig, kN, kT, kU, {{2, 0.8, 0.2}, {3, 0.6, 1.1}, {5, 0.5, 2.0}, {7, 0.3, 0.5}}, 0.15, kRho);
}

std::vector<glm::dvec2> loop_nodes(const RigData& rig, const PlantLoop& loop, int j) {
    Pose p = Pose::rest(rig);
    for (std::size_t b = 0; b < rig.bones.size(); ++b) p.bone_angle[b] = loop.bone_angle[b * loop.n_times + j];
    return node_positions(rig, p);
}

double max_node_distance(const std::vector<glm::dvec2>& a, const std::vector<glm::dvec2>& b) {
    double w = 0;
    for (std::size_t i = 0; i < a.size(); ++i) w = std::max(w, glm::length(a[i] - b[i]));
    return w;
}

}  // namespace

TEST(Bamboo, RigIsBambooSized) {
    const RigData rig = test::bamboo_like();
    EXPECT_GT(rig.bones.size(), 900u);
    EXPECT_LT(rig.bones.size(), 1100u);
    const auto branches = extract_branches(rig);
    // culms stay one beam each through the nodes their branches start from
    int culms = 0;
    for (const auto& b : branches) culms += b.group == 0;
    EXPECT_EQ(culms, 6);
    for (const auto& b : branches) {
        if (b.parent >= 0) {
            EXPECT_LT(b.parent, &b - branches.data());  // parents first
            EXPECT_EQ(branches[b.parent].nodes[b.parent_node], b.nodes[0]);
        }
    }
}

TEST(Bamboo, SpectralAndSuperpositionAgree) {
    const RigData rig = test::bamboo_like();
    const auto drag = gusty_drag(rig);
    PlantOptions spec, sup;
    sup.solver = PeriodicSolver::Superposition;
    auto a = solve_plant_loop(rig, drag, kN, kT, kPpm, kU, kRho, spec);
    auto b = solve_plant_loop(rig, drag, kN, kT, kPpm, kU, kRho, sup);
    ASSERT_TRUE(a.is_ok()) << a.error().to_string();
    ASSERT_TRUE(b.is_ok()) << b.error().to_string();
    double worst = 0, sway = 0;
    const auto rest = loop_nodes(rig, a.value(), 0);
    for (int j = 0; j < kN; ++j) {
        const auto pa = loop_nodes(rig, a.value(), j);
        worst = std::max(worst, max_node_distance(pa, loop_nodes(rig, b.value(), j)));
        for (std::size_t i = 0; i < pa.size(); ++i) sway = std::max(sway, glm::length(pa[i] - rig.nodes[i].pos));
    }
    EXPECT_LT(worst, 0.01);
    std::printf("spectral vs superposition: max node difference %.3g px (sway up to %.3g px)\n", worst, sway);
    EXPECT_GT(sway, 5.0);  // the comparison is not between two motionless rigs
    // base inertia is a real, switchable load
    PlantOptions no_inertia;
    no_inertia.base_inertia = false;
    auto c = solve_plant_loop(rig, drag, kN, kT, kPpm, kU, kRho, no_inertia);
    ASSERT_TRUE(c.is_ok());
    double diff = 0;
    for (int j = 0; j < kN; j += 10) diff = std::max(diff, max_node_distance(loop_nodes(rig, a.value(), j), loop_nodes(rig, c.value(), j)));
    EXPECT_GT(diff, 0.05);
}

TEST(Bamboo, SeamlessLengthPreservingAndCompressed) {
    const RigData rig = test::bamboo_like();
    const auto drag = gusty_drag(rig);
    PlantOptions opt;
    PlantReport rep;
    auto loop = solve_plant_loop(rig, drag, kN, kT, kPpm, kU, kRho, opt);
    ASSERT_TRUE(loop.is_ok());
    const Motion m = compress_plant_loop(rig, loop.value(), kT, kFps, opt, &rep);
    EXPECT_EQ(m.source, "plant");
    EXPECT_TRUE(m.periodic);
    EXPECT_EQ(m.channels.size(), rig.bones.size());

    // pose(t) = pose(t + T) to 1e-9 relative, at times off the samples too
    double extent = 0;
    for (const auto& n : rig.nodes) extent = std::max(extent, glm::length(n.pos));
    for (double t : {0.0, 0.0137, 3.3, 9.999}) {
        const auto p0 = node_positions(rig, m.evaluate(t, rig.bones.size(), rig.nodes.size()));
        const auto p1 = node_positions(rig, m.evaluate(t + kT, rig.bones.size(), rig.nodes.size()));
        const auto p2 = node_positions(rig, m.evaluate(t - 2 * kT, rig.bones.size(), rig.nodes.size()));
        EXPECT_LT(max_node_distance(p0, p1) / extent, 1e-9);
        EXPECT_LT(max_node_distance(p0, p2) / extent, 1e-9);
        // every bone keeps its rest length
        for (const Bone& b : rig.bones) {
            const double rest = glm::length(rig.nodes[b.to].pos - rig.nodes[b.from].pos);
            EXPECT_NEAR(glm::length(p0[b.to] - p0[b.from]) / rest, 1.0, 1e-9);
        }
    }

    // the stated bound holds at every sample, measured here independently of the reporter
    double worst = 0;
    for (int j = 0; j < kN; ++j) {
        const auto exact = loop_nodes(rig, loop.value(), j);
        const auto comp = node_positions(rig, m.evaluate(j * kT / kN, rig.bones.size(), rig.nodes.size()));
        worst = std::max(worst, max_node_distance(exact, comp));
    }
    EXPECT_LE(worst, opt.error_px);
    std::printf("compressed: error %.4g px, ratio %.3g, %d harmonics\n", worst, rep.compression_ratio, rep.harmonics_kept);
    EXPECT_NEAR(worst, rep.max_error_px, 1e-9);
    long numbers = 0;
    for (const auto& c : m.channels)  // mean, [re, im] per harmonic, and a local channel's parent index
        numbers += 1 + 2 * static_cast<long>(c.harmonics.size()) + (c.kind == ChannelKind::BoneLocalAngle ? 1 : 0);
    const double per_frame = kT * kFps * rig.nodes.size() * 2.0;
    EXPECT_GE(per_frame / numbers, 10.0);
    EXPECT_NEAR(rep.compression_ratio, per_frame / numbers, 1e-9);
}

TEST(Bamboo, MotionFileIsByteIdenticalWhateverTheThreadCount) {
    const RigData rig = test::bamboo_like();
    const auto drag = gusty_drag(rig);
    std::string text[2];
    for (int i = 0; i < 2; ++i) {
        for (PeriodicSolver s : {PeriodicSolver::Spectral, PeriodicSolver::Superposition}) {
            PlantOptions opt;
            opt.threads = i + 1;
            opt.solver = s;
            PlantReport rep;
            auto m = bake_plant_from_drag(rig, drag, kN, kT, kFps, kPpm, kU, kRho, opt, &rep);
            ASSERT_TRUE(m.is_ok());
            const nlohmann::json info = {{"error_px", rep.max_error_px}, {"compression_ratio", rep.compression_ratio}};
            // same file name, one folder per thread count: the JSON names its sidecar
            const std::filesystem::path dir = std::filesystem::path(DYNTEX_BINARY_DIR) / ("plant_test_threads" + std::to_string(i));
            std::filesystem::create_directories(dir);
            const std::string path = (dir / "bamboo.motion.json").string();
            ASSERT_TRUE(write_motion(path, m.value(), rig, info).is_ok());
            for (const std::string& file : {path, path + ".bin"}) {  // the JSON and its packed sidecar
                ASSERT_TRUE(std::filesystem::exists(file)) << file;
                std::ifstream f(file, std::ios::binary);
                std::stringstream ss;
                ss << f.rdbuf();
                text[i] += ss.str();
            }
            std::filesystem::remove_all(dir);
        }
    }
    EXPECT_FALSE(text[0].empty());
    EXPECT_TRUE(text[0] == text[1]);
}

TEST(Bamboo, BakedMotionIsBitForBitItsFileReadBack) {
    // `dyntex run` renders and exports from the bake in memory, `render` and `export` from the
    // motion file: the two must be the same numbers, down to the sign of a zero (a -0 that the
    // packed file reads back as +0 once changed the render key and re-rendered a run's plates).
    const RigData rig = test::bamboo_like();
    PlantOptions opt;
    auto m = bake_plant_from_drag(rig, gusty_drag(rig), kN, kT, kFps, kPpm, kU, kRho, opt, nullptr);
    ASSERT_TRUE(m.is_ok());
    const std::filesystem::path dir = std::filesystem::path(DYNTEX_BINARY_DIR) / "plant_test_readback";
    std::filesystem::create_directories(dir);
    const std::string path = (dir / "bamboo.motion.json").string();
    ASSERT_TRUE(write_motion(path, m.value(), rig, {}).is_ok());
    auto r = read_motion(path);
    std::filesystem::remove_all(dir);
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    ASSERT_EQ(r->channels.size(), m->channels.size());
    auto bits = [](double v) {
        std::uint64_t u;
        std::memcpy(&u, &v, sizeof u);
        return u;
    };
    int negative_zeros = 0;
    for (std::size_t b = 0; b < m->channels.size(); ++b) {
        const Channel &a = m->channels[b], &c = r->channels[b];
        EXPECT_EQ(bits(a.mean), bits(c.mean)) << "bone " << b;
        EXPECT_EQ(bits(a.step), bits(c.step)) << "bone " << b;
        ASSERT_EQ(a.harmonics.size(), c.harmonics.size()) << "bone " << b;
        for (std::size_t k = 0; k < a.harmonics.size(); ++k) {
            for (double v : {a.harmonics[k].real(), a.harmonics[k].imag()}) negative_zeros += v == 0 && std::signbit(v);
            EXPECT_EQ(bits(a.harmonics[k].real()), bits(c.harmonics[k].real())) << "bone " << b << " harmonic " << k + 1;
            EXPECT_EQ(bits(a.harmonics[k].imag()), bits(c.harmonics[k].imag())) << "bone " << b << " harmonic " << k + 1;
        }
    }
    EXPECT_EQ(negative_zeros, 0);
}

TEST(Bamboo, WindFieldBakeMeetsItsBound) {
    // Through the entry point with the wind room's field (stochastic wind).
    const RigData rig = test::bamboo_like(2);
    WindParams wind;
    wind.mean_speed = 3;
    wind.max_frequency_hz = 3;
    PlantOptions opt;
    PlantReport rep;
    auto m = bake_plant(rig, wind, kT, kFps, kPpm, opt, &rep);
    ASSERT_TRUE(m.is_ok()) << m.error().to_string();
    EXPECT_LE(rep.max_error_px, opt.error_px);
    EXPECT_GT(rep.compression_ratio, 1.0);
    EXPECT_EQ(rep.bones, static_cast<int>(rig.bones.size()));
    std::printf("stochastic bake: %d bones, %d samples, error %.4g px, ratio %.3g, %d harmonics, %.3f s (wind %.3f s)\n", rep.bones, rep.time_samples, rep.max_error_px, rep.compression_ratio, rep.harmonics_kept, rep.seconds, rep.wind_seconds);
}

TEST(Bamboo, BundledExample) {
    const std::string path = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/bamboo/bamboo.shot.json";
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no bundled bamboo shot";
    auto shot = load_shot(path);
    ASSERT_TRUE(shot.is_ok()) << shot.error().to_string();
    const ShotData& s = shot.value();
    const RigData& rig = s.rig;
    auto w = WindField::make(s.wind, s.period, s.pixels_per_metre);
    ASSERT_TRUE(w.is_ok());
    const int n = auto_time_samples(s.wind, s.period, s.fps);
    const auto drag = bone_drag_per_cd(w.value(), rig, n, s.wind.air_density);
    PlantOptions spec, sup;
    sup.solver = PeriodicSolver::Superposition;
    const double ref = reference_wind_speed(s.wind);
    auto a = solve_plant_loop(rig, drag, n, s.period, s.pixels_per_metre, ref, s.wind.air_density, spec);
    auto b = solve_plant_loop(rig, drag, n, s.period, s.pixels_per_metre, ref, s.wind.air_density, sup);
    ASSERT_TRUE(a.is_ok() && b.is_ok());
    double worst = 0;
    for (int j = 0; j < n; ++j) worst = std::max(worst, max_node_distance(loop_nodes(rig, a.value(), j), loop_nodes(rig, b.value(), j)));
    EXPECT_LT(worst, 0.01);
    PlantReport rep;
    const Motion m = compress_plant_loop(rig, a.value(), s.period, s.fps, spec, &rep);
    EXPECT_LE(rep.max_error_px, spec.error_px);
    EXPECT_EQ(m.channels.size(), rig.bones.size());

    // The motion file as written (packed: JSON + binary sidecar), read back by read_motion.
    const std::filesystem::path dir = std::filesystem::path(DYNTEX_BINARY_DIR) / "plant_bundled_bamboo";
    std::filesystem::create_directories(dir);
    const std::string file = (dir / "bamboo.motion.json").string();
    ASSERT_TRUE(write_motion(file, m, rig, {{"error_px", rep.max_error_px}}).is_ok());
    ASSERT_TRUE(std::filesystem::exists(file + ".bin")) << "the plant bake did not pack";
    auto back = read_motion(file);
    ASSERT_TRUE(back.is_ok()) << back.error().to_string();
    // every node within the bound of the uncompressed loop, at every solver sample (independent
    // of the baker's own measurement: forward kinematics of the motion read from disk)
    double err = 0;
    for (int j = 0; j < n; ++j) {
        const auto comp = node_positions(rig, back->evaluate(j * s.period / n, rig.bones.size(), rig.nodes.size()));
        err = std::max(err, max_node_distance(loop_nodes(rig, a.value(), j), comp));
    }
    EXPECT_LE(err, spec.error_px);
    EXPECT_NEAR(err, rep.max_error_px, 1e-9);
    // at least 10x smaller than float32 x, y of every node at every frame, in bytes on disk
    const double frames = std::round(s.period * s.fps);
    const double positions_bytes = frames * static_cast<double>(rig.nodes.size()) * 2 * 4;
    const double motion_bytes = static_cast<double>(std::filesystem::file_size(file) + std::filesystem::file_size(file + ".bin"));
    const double ratio = positions_bytes / motion_bytes;
    EXPECT_GE(ratio, 10.0);
    const auto doc = read_json_file(file);
    ASSERT_TRUE(doc.is_ok());
    EXPECT_NEAR(doc.value().at("compression_ratio").get<double>(), ratio, 1e-3);
    // seamless and length-preserving as read back
    for (double t : {0.37, 4.2}) {
        const auto p0 = node_positions(rig, back->evaluate(t, rig.bones.size(), rig.nodes.size()));
        const auto p1 = node_positions(rig, back->evaluate(t + s.period, rig.bones.size(), rig.nodes.size()));
        EXPECT_LT(max_node_distance(p0, p1), 1e-9 * 2000);
        for (const Bone& bone : rig.bones)
            EXPECT_NEAR(glm::length(p0[bone.to] - p0[bone.from]) / glm::length(rig.nodes[bone.to].pos - rig.nodes[bone.from].pos), 1.0, 1e-9);
    }
    std::printf("bamboo example: %d bones, %d samples, solvers differ by %.3g px, error %.4g px, %.0f bytes (JSON + "
                "sidecar) vs %.0f bytes of float32 positions: %.2fx (%.2fx in numbers as floats)\n",
                rep.bones, n, worst, err, motion_bytes, positions_bytes, ratio, rep.compression_ratio);
    std::filesystem::remove_all(dir);
}
