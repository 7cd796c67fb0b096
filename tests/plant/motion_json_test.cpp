// Motion files: round trip, schema validation, deterministic bytes.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "dyntex/formats/motion_json.hpp"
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
    std::filesystem::remove(path);
}
