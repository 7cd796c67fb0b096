// Motion files: round trip, schema validation, deterministic bytes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <cmath>
#include <cstdlib>

#include "dyntex/core/pose.hpp"
#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/plant.hpp"
#include "plant_rigs.hpp"

using namespace dyntex;

TEST(MotionJson, RoundTripEvaluatesTheSame) {
    const RigData rig = test::single_branch(3, 90, 1, 2, 0.05);
    Motion m;
    m.source = "plant";
    m.period = 7.5;
    m.fps = 30;
    Channel a;
    a.index = 1;
    a.mean = 0.1234567890123456789;
    a.harmonics = {{1e-3, -2e-4}, {3.14159e-7, 1.0 / 3.0}};
    Channel s;
    s.index = 2;
    s.t0 = 0;
    s.dt = 0.5;
    s.samples = {0.1, 0.2, -0.3};
    m.channels = {a, s};
    const std::string path = std::string(DYNTEX_BINARY_DIR) + "/plant_roundtrip.motion.json";
    ASSERT_TRUE(write_motion(path, m, rig, {{"error_px", 0.01}, {"compression_ratio", 12.5}}).is_ok());
    auto r = read_motion(path);
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->period, 7.5);
    EXPECT_EQ(r->fps, 30);
    ASSERT_EQ(r->channels.size(), 2u);
    EXPECT_EQ(r->channels[0].mean, a.mean);  // round-trip precision: bit-exact
    EXPECT_EQ(r->channels[0].harmonics, a.harmonics);
    EXPECT_EQ(r->channels[1].samples, s.samples);
    // It records the rig it was written for, and so fits that rig.
    EXPECT_EQ(r->rig_node_count, static_cast<int>(rig.nodes.size()));
    ASSERT_EQ(r->rig_bones.size(), rig.bones.size());
    EXPECT_EQ(r->rig_bones[2][1], rig.bones[2].to);
    EXPECT_TRUE(motion_fits_rig(r.value(), rig).is_ok());
    for (double t : {0.0, 1.3, 8.0})
        EXPECT_EQ(r->evaluate(t, 3, 4).bone_angle, m.evaluate(t, 3, 4).bone_angle);
    // the same motion gives the same bytes
    EXPECT_EQ(motion_to_string(m, rig, {}), motion_to_string(r.value(), rig, {}));
    std::filesystem::remove(path);
}

TEST(MotionJson, BadFileNamesFileAndPointer) {
    const std::string path = std::string(DYNTEX_BINARY_DIR) + "/plant_bad.motion.json";
    {
        std::ofstream f(path);
        f << R"({"schema": "dyntex.motion", "version": 1, "source": "plant", "period": -1, "fps": 24,
                 "periodic": true, "channels": []})";
    }
    auto r = read_motion(path);
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.error().file, path);
    EXPECT_NE(r.error().where.find("period"), std::string::npos) << r.error().to_string();
    // A loop of 1e308 s (no render could make its frames) is refused at its place.
    {
        std::ofstream f(path);
        f << R"({"schema": "dyntex.motion", "version": 1, "source": "plant", "period": 1e308, "fps": 24,
                 "periodic": true, "channels": []})";
    }
    auto huge = read_motion(path);
    ASSERT_FALSE(huge.is_ok());
    EXPECT_EQ(huge.error().where, "/period");
    // The rig it was made for is node_count and bones together: one without the other is refused.
    {
        std::ofstream f(path);
        f << R"({"schema": "dyntex.motion", "version": 1, "source": "plant", "period": 4, "fps": 24,
                 "periodic": true, "bones": [[0, 1]], "channels": []})";
    }
    auto half = read_motion(path);
    ASSERT_FALSE(half.is_ok());
    EXPECT_NE(half.error().to_string().find("node_count"), std::string::npos) << half.error().to_string();
    std::filesystem::remove(path);
}

TEST(MotionJson, PackedSidecarRoundTripsExactly) {
    const RigData rig = test::single_branch(3, 90, 1, 2, 0.05);
    Motion m;
    m.source = "plant";
    m.period = 10;
    m.fps = 24;
    Channel w;  // world channel, quantised on a float32 step
    w.index = 0;
    w.mean = 0.25f;
    w.step = 0.001953125;  // 2^-9
    w.harmonics = {{3 * w.step, -70000 * w.step}, {0, 0}, {-w.step, 1 * w.step}};
    Channel l = w;  // local channel of bone 1 on bone 0
    l.kind = ChannelKind::BoneLocalAngle;
    l.index = 1;
    l.parent = 0;
    l.mean = -0.125f;
    l.harmonics = {{5 * w.step, 0}};
    Channel empty = w;
    empty.index = 2;
    empty.harmonics.clear();
    m.channels = {w, l, empty};
    const std::string path = std::string(DYNTEX_BINARY_DIR) + "/plant_packed.motion.json";
    ASSERT_TRUE(write_motion(path, m, rig, {}).is_ok());
    ASSERT_TRUE(std::filesystem::exists(path + ".bin"));
    auto r = read_motion(path);
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    ASSERT_EQ(r->channels.size(), 3u);
    EXPECT_EQ(r->channels[0].harmonics, w.harmonics);
    EXPECT_EQ(r->channels[1].kind, ChannelKind::BoneLocalAngle);
    EXPECT_EQ(r->channels[1].parent, 0);
    EXPECT_EQ(r->channels[1].mean, l.mean);
    EXPECT_TRUE(r->channels[2].harmonics.empty());
    for (double t : {0.0, 1.3, 8.0}) {
        const Pose p = r->evaluate(t, 3, 4);
        EXPECT_EQ(p.bone_angle, m.evaluate(t, 3, 4).bone_angle);
        // local: world(1) = local(1) + world(0)
        EXPECT_DOUBLE_EQ(p.bone_angle[1], evaluate_channel(l, t, 10, true) + evaluate_channel(w, t, 10, true));
    }
    // a truncated sidecar names the sidecar and the channel
    const std::string bytes = pack_motion_channels(m);
    auto bad = unpack_motion_channels(bytes.substr(0, bytes.size() - 3), "x.bin");
    ASSERT_FALSE(bad.is_ok());
    EXPECT_EQ(bad.error().file, "x.bin");
    EXPECT_NE(bad.error().where.find("channel"), std::string::npos) << bad.error().to_string();
    // unquantised channels stay in the JSON
    Channel exact = w;
    exact.step = 0;
    exact.mean = 0.1;
    EXPECT_TRUE(pack_motion_channels(Motion{"plant", 10, 24, true, {exact}}).empty());
    // A sidecar of another bake, as long as this one's (here one harmonic changed), is refused
    // by its checksum: it decoded to another motion without a word.
    {
        Motion other = m;
        other.channels[1].harmonics = {{6 * w.step, 0}};
        const std::string other_bin = pack_motion_channels(other);
        ASSERT_EQ(other_bin.size(), pack_motion_channels(m).size());
        std::ofstream(path + ".bin", std::ios::binary | std::ios::trunc) << other_bin;
        auto stale = read_motion(path);
        ASSERT_FALSE(stale.is_ok());
        EXPECT_EQ(stale.error().file, path + ".bin");
        EXPECT_EQ(stale.error().where, "crc32");
        EXPECT_NE(stale.error().message.find("the .json and .bin come from different bakes"), std::string::npos)
            << stale.error().message;
    }
    std::filesystem::remove(path);
    std::filesystem::remove(path + ".bin");
}

TEST(MotionJson, AnIndependentReaderFromTheSchemaAgrees) {
    // tests/plant/motion_decode.py decodes the packed bamboo motion from the schema's text alone.
    const std::string src = DYNTEX_SOURCE_DIR;
    const std::string python = src + "/.tools/venv/bin/python";
    const std::string shot_path = src + "/pipeline_examples/bamboo/bamboo.shot.json";
    if (!std::filesystem::exists(python) || !std::filesystem::exists(shot_path)) GTEST_SKIP() << "no python or no bamboo";
    auto shot = load_shot(shot_path);
    ASSERT_TRUE(shot.is_ok()) << shot.error().to_string();
    PlantOptions opt;
    auto m = bake_plant(shot->rig, shot->wind, shot->period, shot->fps, shot->pixels_per_metre, opt);
    ASSERT_TRUE(m.is_ok());
    const std::filesystem::path dir = std::filesystem::path(DYNTEX_BINARY_DIR) / "plant_independent_reader";
    std::filesystem::create_directories(dir);
    const std::string file = (dir / "bamboo.motion.json").string(), out = (dir / "positions.json").string();
    ASSERT_TRUE(write_motion(file, m.value(), shot->rig, {}).is_ok());
    ASSERT_TRUE(std::filesystem::exists(file + ".bin"));
    const std::vector<double> times = {0.3, 7.77, 13.1};
    const std::string cmd = python + " " + src + "/tests/plant/motion_decode.py " + file + " " + src +
                            "/pipeline_examples/bamboo/bamboo.rig.json 0.3,7.77,13.1 > " + out;
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    auto py = read_json_file(out);
    ASSERT_TRUE(py.is_ok());
    auto back = read_motion(file);
    ASSERT_TRUE(back.is_ok());
    double worst = 0;
    for (std::size_t i = 0; i < times.size(); ++i) {
        const auto p = node_positions(shot->rig, back->evaluate(times[i], shot->rig.bones.size(), shot->rig.nodes.size()));
        const auto& q = py.value()["positions"][i];
        ASSERT_EQ(q.size(), p.size());
        for (std::size_t n = 0; n < p.size(); ++n)
            worst = std::max(worst, glm::length(p[n] - glm::dvec2(q[n][0].get<double>(), q[n][1].get<double>())));
    }
    EXPECT_LT(worst, 1e-9);
    std::filesystem::remove_all(dir);
}

// JSON has no NaN: the writer refuses a motion holding one (naming the channel) and writes
// nothing, rather than a file its reader rejects.
TEST(MotionJson, NonFiniteValuesAreRefused) {
    const RigData rig = test::single_branch(3, 90, 1, 2, 0.05);
    Motion m;
    Channel ok, bad;
    ok.harmonics = {{1e-3, 0}};
    bad.index = 1;
    bad.harmonics = {{std::nan(""), 0}};
    m.channels = {ok, bad};
    EXPECT_EQ(first_non_finite_channel(m), 1);
    const std::string path = std::string(DYNTEX_BINARY_DIR) + "/plant_nan.motion.json";
    std::filesystem::remove(path);
    const Status st = write_motion(path, m, rig, {});
    ASSERT_FALSE(st);
    EXPECT_EQ(st.error().where, "/channels/1");
    EXPECT_FALSE(std::filesystem::exists(path));
    m.channels[1].harmonics[0] = {0, 0};
    m.channels[0].samples = {0.0, HUGE_VAL};
    m.channels[0].dt = 0.1;
    EXPECT_EQ(first_non_finite_channel(m), 0);
}
