// Benchmark (issue 8): a 10 s walk of a 1.7 m figure simulated on one core; target < 0.1 s.
// Prints JSON. Run: build/bench/bench_walk > bench/results/walk.json
#include <algorithm>
#include <chrono>
#include <cstdio>

#include "dyntex/walk/walk.hpp"

using namespace dyntex;

namespace {
// A 1.7 m person rig with the formats.md names at 300 px/m (Winter 2009 proportions).
RigData person(double ppm) {
    const double H = 1.7 * ppm, g = 1000, x = 300;
    RigData rig;
    auto N = [&](const char* n, double px, double py) { rig.nodes.push_back({n, {px, py}, false}); return static_cast<int>(rig.nodes.size()) - 1; };
    const int hip = N("hip", x, g - 0.53 * H), neck = N("neck", x + 4, g - 0.818 * H), head = N("head_top", x + 6, g - H);
    int el[2], wr[2], kn[2], an[2], to[2];
    const char* elb[2] = {"elbow_l", "elbow_r"}; const char* wri[2] = {"wrist_l", "wrist_r"};
    const char* kne[2] = {"knee_l", "knee_r"}; const char* ank[2] = {"ankle_l", "ankle_r"}; const char* toe[2] = {"toe_l", "toe_r"};
    for (int s = 0; s < 2; ++s) {
        el[s] = N(elb[s], x + 6, g - 0.632 * H); wr[s] = N(wri[s], x + 10, g - 0.486 * H);
        kn[s] = N(kne[s], x + 3, g - 0.285 * H); an[s] = N(ank[s], x, g - 0.039 * H); to[s] = N(toe[s], x + 0.11 * H, g);
    }
    auto B = [&](const char* n, int a, int b, double hw) {
        Bone bone{n, a, b, 0, static_cast<int>(rig.bones.size())};
        bone.rect = RectRegion{hw, 6, 6};
        rig.bones.push_back(bone);
        rig.layer_names.push_back(n);
    };
    B("torso", hip, neck, 40); B("head", neck, head, 30);
    B("upper_arm_l", neck, el[0], 12); B("forearm_l", el[0], wr[0], 10);
    B("upper_arm_r", neck, el[1], 12); B("forearm_r", el[1], wr[1], 10);
    B("thigh_l", hip, kn[0], 22); B("shank_l", kn[0], an[0], 16); B("foot_l", an[0], to[0], 10);
    B("thigh_r", hip, kn[1], 22); B("shank_r", kn[1], an[1], 16); B("foot_r", an[1], to[1], 10);
    rig.groups.push_back(PlantGroup{"body"});
    build_topology(rig);
    return rig;
}
}  // namespace

int main() {
    const double ppm = 300;
    const RigData rig = person(ppm);
    WalkParams w;
    w.speed = 1.3;
    // 10 s at 1.3 m/s plus a step: 13.7 m of path, with a gentle bend
    w.path = {{300, 1000}, {300 + 7 * ppm, 1000}, {300 + 13.7 * ppm, 900}};
    const int reps = 5;
    double best = 1e9, simulated = 0;
    WalkReport rep;
    for (int i = 0; i < reps; ++i) {
        const auto t0 = std::chrono::steady_clock::now();
        auto m = simulate_walk(rig, w, ppm, 24, &rep);
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        if (!m) { std::fprintf(stderr, "%s\n", m.error().to_string().c_str()); return 1; }
        best = std::min(best, s);
        simulated = m->period;
    }
    // COM vertical excursion and mean vertical GRF over the middle cycle
    const double T = 1.0 / rep.cadence_hz;
    double ymin = 1e9, ymax = -1e9, fy = 0, zmin = 1e9, zmax = -1e9;
    int n = 0;
    for (const auto& g : rep.grf)
        if (g.t >= 6 * T && g.t < 8 * T) { ymin = std::min(ymin, g.com_m.y); ymax = std::max(ymax, g.com_m.y); zmin = std::min(zmin, g.com_m.z); zmax = std::max(zmax, g.com_m.z); fy += g.left_n.y + g.right_n.y; ++n; }
    std::printf("{\n  \"benchmark\": \"walk\",\n  \"simulated_seconds\": %.3f,\n  \"wall_seconds_best_of_%d\": %.4f,\n"
                "  \"realtime_factor\": %.1f,\n  \"target_wall_seconds\": 0.1,\n  \"steps\": %zu,\n  \"max_newton_iterations\": %d,\n"
                "  \"max_com_error_mm\": %.4f,\n  \"body_mass_kg\": %.2f,\n  \"step_length_m\": %.3f,\n  \"cadence_steps_per_s\": %.3f,\n"
                "  \"com_vertical_excursion_m\": %.4f,\n  \"com_lateral_sway_m\": %.4f,\n  \"mean_vertical_grf_over_weight\": %.5f\n}\n",
                simulated, reps, best, simulated / best, rep.footsteps.size(), rep.max_iterations, rep.max_com_error_m * 1000,
                rep.body_mass_kg, rep.step_length_m, rep.cadence_hz, ymax - ymin, zmax - zmin, fy / n / (rep.body_mass_kg * 9.81));
    return 0;
}
