// Plant bake speed (issue 3): ~1000 bones, 4 modes, 10 s loop at 24 fps, one thread; and how
// it scales with bones and loop length. Prints JSON. Record: bench/results/plant.json.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <numbers>

#include <ctime>
#include <filesystem>

#include "dyntex/formats/motion_json.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/plant/plant.hpp"
#include "dyntex/wind/wind_field.hpp"
#include "../tests/plant/plant_rigs.hpp"

using namespace dyntex;

namespace {

// CPU seconds of this process: the bake runs on one thread, so this is its time on one core,
// whatever else the shared machine runs (wall time is reported too).
double cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// The same procedural clump as the plant tests (~166 bones per culm).
RigData bamboo(int culms) { return test::bamboo_like(culms); }

nlohmann::json run(const RigData& rig, const WindParams& wind, double period, double fps, double ppm, PeriodicSolver s,
                   int repeats = 5) {
    PlantOptions opt;
    opt.threads = 1;
    opt.solver = s;
    PlantReport rep, best;
    best.seconds = 1e30;
    Motion motion;
    double best_cpu = 1e30;
    for (int i = 0; i < repeats; ++i) {
        const double c0 = cpu_seconds();
        auto m = bake_plant(rig, wind, period, fps, ppm, opt, &rep);
        best_cpu = std::min(best_cpu, cpu_seconds() - c0);
        if (!m) {
            std::fprintf(stderr, "%s\n", m.error().to_string().c_str());
            return {};
        }
        if (rep.seconds < best.seconds) best = rep;
        motion = std::move(m.value());
    }
    // The motion file as written (JSON + packed sidecar) against float32 node positions.
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "dyntex_bench_plant";
    std::filesystem::create_directories(dir);
    const std::string file = (dir / "bench.motion.json").string();
    double file_bytes = 0;
    if (write_motion(file, motion, rig, nlohmann::json::object())) {
        file_bytes = static_cast<double>(std::filesystem::file_size(file));
        if (std::filesystem::exists(file + ".bin")) file_bytes += static_cast<double>(std::filesystem::file_size(file + ".bin"));
    }
    std::filesystem::remove_all(dir);
    const double positions_bytes = std::round(period * fps) * static_cast<double>(rig.nodes.size()) * 8.0;
    return {{"bones", best.bones}, {"branches", best.branches}, {"period_s", period}, {"fps", fps},
            {"time_samples", best.time_samples},
            {"solver", s == PeriodicSolver::Spectral ? "spectral" : "superposition"},
            {"bake_cpu_ms", best_cpu * 1e3}, {"bake_ms", best.seconds * 1e3}, {"wind_ms", best.wind_seconds * 1e3},
            {"max_error_px", best.max_error_px}, {"compression_ratio_numbers", best.compression_ratio},
            {"motion_file_bytes", file_bytes}, {"float32_positions_bytes", positions_bytes},
            {"compression_ratio_bytes", file_bytes > 0 ? positions_bytes / file_bytes : 0.0},
            {"harmonics_kept", best.harmonics_kept}};
}

}  // namespace

int main() {
    WindParams stochastic;  // the bundled shots' wind: Kaimal, 3 m/s, up to 6 Hz
    WindParams harmonic;
    harmonic.kind = WindKind::Harmonic;
    harmonic.mean_speed = 3;
    harmonic.harmonics = {{2, 0.8, 0.2, 0}, {3, 0.6, 1.1, 0}, {5, 0.5, 2.0, 0}, {7, 0.3, 0.5, 0}};
    nlohmann::json out;
    out["what"] = "bake_plant on one thread: wind sampling + drag + periodic solve + Fourier compression (best of 5; "
                  "bake_cpu_ms: CPU time of the process, i.e. on one core; bake_ms: wall time, wind_ms: of it the wind). "
                  "compression_ratio_bytes: float32 x, y of every node at every frame over the motion file's bytes "
                  "(JSON + packed sidecar); compression_ratio_numbers: the same in numbers, coefficients as floats";
    const RigData rig6 = bamboo(6);
    out["headline"] = run(rig6, stochastic, 10, 24, 300, PeriodicSolver::Spectral);
    out["headline_harmonic_wind"] = run(rig6, harmonic, 10, 24, 300, PeriodicSolver::Spectral);
    out["headline_superposition"] = run(rig6, stochastic, 10, 24, 300, PeriodicSolver::Superposition, 2);
    nlohmann::json by_bones = nlohmann::json::array();
    for (int culms : {1, 3, 6, 12, 24}) by_bones.push_back(run(bamboo(culms), stochastic, 10, 24, 300, PeriodicSolver::Spectral));
    out["scaling_bones"] = by_bones;
    nlohmann::json by_len = nlohmann::json::array();
    for (double T : {2.5, 5.0, 10.0, 20.0, 40.0}) by_len.push_back(run(rig6, stochastic, T, 24, 300, PeriodicSolver::Spectral));
    out["scaling_loop_length"] = by_len;
    const std::string shot_path = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/bamboo/bamboo.shot.json";
    if (auto shot = load_shot(shot_path)) {
        out["bamboo_example"] = run(shot->rig, shot->wind, shot->period, shot->fps, shot->pixels_per_metre, PeriodicSolver::Spectral);
    }
    std::printf("%s\n", out.dump(2).c_str());
}
