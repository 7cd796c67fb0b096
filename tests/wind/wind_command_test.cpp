// `dyntex wind`: the field at given points and times, for a harmonic wind with a closed form.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include <sys/wait.h>
#include <unistd.h>

namespace {

namespace fs = std::filesystem;
constexpr double kPi = 3.14159265358979323846;

struct ToolRun {
    int status;
    std::string out;
};

// `dyntex -q wind ARGS`: its stdout (the field) and status. With `notes`, without -q, and what
// it says on stderr instead of its stdout.
ToolRun run_tool(const std::string& args, bool notes = false) {
    const std::string cmd =
        std::string(DYNTEX_TOOL) + (notes ? " wind " + args + " 2>&1 >/dev/null" : " -q wind " + args + " 2>/dev/null");
    ToolRun r{-1, ""};
    FILE* p = popen(cmd.c_str(), "r");
    if (!p) return r;
    std::array<char, 4096> buf{};
    std::size_t n;
    while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), n);
    const int st = pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    return r;
}

class WindCommand : public ::testing::Test {
protected:
    void SetUp() override {
        if (!fs::exists(DYNTEX_TOOL)) GTEST_SKIP() << "dyntex tool not built: " << DYNTEX_TOOL;
        dir_ = fs::temp_directory_path() / ("dyntex_wind_cmd_" + std::to_string(::getpid()));
        fs::create_directories(dir_);
        std::ofstream(dir_ / "layers.psd") << "";  // the loader only checks that it exists
    }
    void TearDown() override {
        std::error_code ec;
        if (!dir_.empty()) fs::remove_all(dir_, ec);
    }
    std::string write_shot(const std::string& wind) {
        const fs::path p = dir_ / "w.shot.json";
        std::ofstream(p) << R"({"schema": "dyntex.shot", "version": 1, "layers": {"psd": "layers.psd"},
            "scale": {"pixels_per_metre": 200},
            "rig": {"nodes": [{"pos": [0, 0], "fixed": true}, {"pos": [0, -100]}], "bones": [{"from": 0, "to": 1}],
                    "groups": [{"name": "g"}]},
            "loop": {"period": 4, "fps": 24, "start_frame": 1001},
            "wind": )" << wind << "}\n";
        return p.string();
    }
    fs::path dir_;
};

TEST_F(WindCommand, PrintsTheHarmonicWindAtPointsAndFrames) {
    const std::string shot = write_shot(
        R"({"type": "harmonic", "mean_speed": 2, "direction": 90, "harmonics": [{"k": 1, "amplitude": 0.5, "phase": 0.25, "direction": 0}]})");
    const ToolRun r = run_tool(shot + " --points \"10,20;300,-40\" --frames 1001-1010");
    ASSERT_EQ(r.status, 0) << r.out;
    const auto j = nlohmann::json::parse(r.out);
    ASSERT_EQ(j["frames"].size(), 10u);
    EXPECT_EQ(j["frames"][3].get<long>(), 1004);
    ASSERT_EQ(j["times"].size(), 10u);
    ASSERT_EQ(j["points"].size(), 2u);
    EXPECT_EQ(j["points"][1][0].get<double>(), 300);
    EXPECT_EQ(j["points"][1][1].get<double>(), -40);
    ASSERT_EQ(j["velocity"].size(), 10u);
    for (int f = 0; f < 10; ++f) {
        const double t = f / 24.0;
        EXPECT_NEAR(j["times"][f].get<double>(), t, 1e-12);
        for (int i = 0; i < 2; ++i) {
            // mean 2 m/s downwards (+y), plus 0.5 cos(2 pi t / 4 + 0.25) along +x.
            EXPECT_NEAR(j["velocity"][f][i][0].get<double>(), 0.5 * std::cos(2 * kPi * t / 4 + 0.25), 1e-12);
            EXPECT_NEAR(j["velocity"][f][i][1].get<double>(), 2.0, 1e-12);
        }
    }
}

TEST_F(WindCommand, CsvAndTimesAndPeriodicity) {
    const std::string shot = write_shot(R"({"type": "stochastic", "mean_speed": 3, "seed": 9})");
    const ToolRun r = run_tool(shot + " --points \"100,200\" --times 0.5,4.5 --csv");
    ASSERT_EQ(r.status, 0) << r.out;
    double t0, x0, y0, u0, v0, t1, x1, y1, u1, v1;
    ASSERT_EQ(std::sscanf(r.out.c_str(), "t,x,y,u,v\n%lf,%lf,%lf,%lf,%lf\n%lf,%lf,%lf,%lf,%lf", &t0, &x0, &y0, &u0, &v0,
                          &t1, &x1, &y1, &u1, &v1), 10) << r.out;
    EXPECT_EQ(t1 - t0, 4.0);  // one period apart
    EXPECT_NEAR(u0, u1, 1e-12);
    EXPECT_NEAR(v0, v1, 1e-12);
    EXPECT_GT(u0, 0);
    // With --frames each row says its frame: t = (f - 1001) / 24.
    const ToolRun f = run_tool(shot + " --points \"100,200\" --frames 1001-1002 --csv");
    ASSERT_EQ(f.status, 0) << f.out;
    long f0 = 0, f1 = 0;
    ASSERT_EQ(std::sscanf(f.out.c_str(), "frame,t,x,y,u,v\n%ld,%lf,%lf,%lf,%lf,%lf\n%ld,%lf", &f0, &t0, &x0, &y0, &u0, &v0, &f1,
                          &t1), 8)
        << f.out;
    EXPECT_EQ(f0, 1001);
    EXPECT_EQ(f1, 1002);
    EXPECT_DOUBLE_EQ(t1, 1.0 / 24);
    // Steps, lists and a frame named twice (once), as render takes them.
    const ToolRun l = run_tool(shot + " --points \"100,200\" --frames 1001-1009x4,1005,999");
    ASSERT_EQ(l.status, 0) << l.out;
    const auto j = nlohmann::json::parse(l.out);
    EXPECT_EQ(j["frames"], nlohmann::json::parse("[1001, 1005, 1009, 999]"));
    ASSERT_EQ(j["times"].size(), 4u);
    EXPECT_DOUBLE_EQ(j["times"][3].get<double>(), -2.0 / 24);
}

// Only a plant's bake feels the wind: for a rest (or walk) shot the field is printed with a note
// that it moves nothing.
TEST_F(WindCommand, AShotThatNoWindMovesSaysSo) {
    const std::string wind = R"({"type": "harmonic", "mean_speed": 2, "harmonics": []})";
    auto notes = [&](const std::string& shot) { return run_tool(shot + " --points \"1,2\" --times 0", true).out; };
    EXPECT_EQ(notes(write_shot(wind)), "");
    const std::string rest = write_shot(wind + R"(, "dynamics": "rest")");
    EXPECT_NE(notes(rest).find("this shot's dynamics is rest: no wind moves it"), std::string::npos) << notes(rest);
    EXPECT_EQ(run_tool(rest + " --points \"1,2\" --times 0").status, 0);
}

TEST_F(WindCommand, BadInputFailsWithUsageOrInputStatus) {
    const std::string shot = write_shot(R"({"type": "stochastic"})");
    EXPECT_EQ(run_tool(shot + " --points \"1,2,3\" --times 0").status, 2);
    EXPECT_EQ(run_tool(shot + " --points \"1,2\" --frames 1010-1001").status, 2);
    EXPECT_EQ(run_tool(shot + " --points \"1,2\" --frames 1001-1010x0").status, 2);
    EXPECT_EQ(run_tool(shot + " --points \"1,2\"").status, 2);
    // An empty item is a value left out: "1,,2" was read as the point (1, 2).
    for (const char* p : {"1,,2", "1,2;;3,4", "1,2;", "1,2,"}) {
        const ToolRun r = run_tool(shot + " --points \"" + std::string(p) + "\" --times 0");
        EXPECT_EQ(r.status, 2) << p;
    }
    EXPECT_EQ(run_tool(shot + " --points \"1,2\" --frames 1001,,1002").status, 2);
    EXPECT_EQ(run_tool((dir_ / "missing.shot.json").string() + " --points \"1,2\" --times 0").status, 1);
    // NaN and infinity are not places or times: they printed null winds with exit 0.
    EXPECT_EQ(run_tool(shot + " --points \"nan,2\" --times 0").status, 2);
    EXPECT_EQ(run_tool(shot + " --points \"1,inf\" --times 0").status, 2);
    EXPECT_EQ(run_tool(shot + " --points \"1,2\" --times 0,nan").status, 2);
    // A band with no harmonic of 1/T in it: the wind cannot be made.
    const std::string bad = write_shot(R"({"spectrum": {"type": "band", "low_hz": 0.3, "high_hz": 0.4}})");
    EXPECT_EQ(run_tool(bad + " --points \"1,2\" --times 0").status, 1);
}

}  // namespace
