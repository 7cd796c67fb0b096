// Wind + drag (method.md 3.3, eq. 4) for a bamboo-sized rig (~1,000 bones, 10 s loop at 24 fps,
// 240 samples), one core. The same rig on an HD and a 4K canvas (same scene, twice the pixels
// per metre) must cost the same: only the bones' midpoints are evaluated.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <vector>

#include "dyntex/wind/wind_field.hpp"

using namespace dyntex;

namespace {

/// Culms rising from the ground line, each with side branches: about 1,000 bones.
RigData bamboo_like(double scale) {
    RigData rig;
    const int culms = 12, segs = 20, branch_every = 2, branch_segs = 6;
    for (int c = 0; c < culms; ++c) {
        const double x0 = (200 + 130.0 * c) * scale, y0 = 1040 * scale;
        int prev = static_cast<int>(rig.nodes.size());
        rig.nodes.push_back({"", {x0, y0}, true});
        for (int s = 1; s <= segs; ++s) {
            const int node = static_cast<int>(rig.nodes.size());
            rig.nodes.push_back({"", {x0 + 0.4 * s * s * scale, y0 - 48.0 * s * scale}, false});
            rig.bones.push_back(Bone{"", prev, node, 0, 0, {}});
            if (s % branch_every == 0) {
                int bprev = node;
                const double side = (s / branch_every) % 2 ? 1 : -1;
                for (int b = 1; b <= branch_segs; ++b) {
                    const int bn = static_cast<int>(rig.nodes.size());
                    const glm::dvec2 base = rig.nodes[static_cast<std::size_t>(node)].pos;
                    rig.nodes.push_back({"", base + glm::dvec2(side * 22.0 * b, -9.0 * b) * scale, false});
                    rig.bones.push_back(Bone{"", bprev, bn, 1, 0, {}});
                    bprev = bn;
                }
            }
            prev = node;
        }
    }
    return rig;
}

/// ms of CPU time of this thread: less disturbed than wall time on a shared machine.
double cpu_ms() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) * 1e3 + static_cast<double>(ts.tv_nsec) * 1e-6;
}

struct Timing {
    double make_ms, total_ms, total_min_ms, total_cpu_min_ms;
    double checksum;
};

Timing run(double scale, int reps) {
    const RigData rig = bamboo_like(scale);
    WindParams p;  // the shot file's defaults: Kaimal, 6 Hz, L = 2 m
    std::vector<double> make_t, total_t, cpu_t;
    double checksum = 0;
    for (int r = 0; r < reps; ++r) {
        const double c0 = cpu_ms();
        const auto t0 = std::chrono::steady_clock::now();
        auto w = WindField::make(p, 10.0, 300.0 * scale);
        const auto t1 = std::chrono::steady_clock::now();
        const auto q = bone_drag_per_cd(*w, rig, 240, p.air_density);
        const auto t2 = std::chrono::steady_clock::now();
        cpu_t.push_back(cpu_ms() - c0);
        checksum = 0;
        for (double v : q) checksum += v;
        make_t.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
        total_t.push_back(std::chrono::duration<double, std::milli>(t2 - t0).count());
    }
    std::sort(make_t.begin(), make_t.end());
    std::sort(total_t.begin(), total_t.end());
    std::sort(cpu_t.begin(), cpu_t.end());
    return {make_t[make_t.size() / 2], total_t[total_t.size() / 2], total_t[0], cpu_t[0], checksum};
}

}  // namespace

int main() {
    const int reps = 21;
    const std::size_t bones = bamboo_like(1).bones.size();
    const Timing hd = run(1, reps), uhd = run(2, reps);
    std::printf("{\n  \"bench\": \"wind\",\n  \"bones\": %zu,\n  \"period_s\": 10,\n  \"samples\": 240,\n"
                "  \"threads\": 1,\n  \"repetitions\": %d,\n"
                "  \"hd_1920x1080\": {\"make_ms\": %.3f, \"wind_plus_drag_ms\": %.3f, \"wind_plus_drag_min_ms\": %.3f, \"wind_plus_drag_cpu_min_ms\": %.3f},\n"
                "  \"uhd_3840x2160\": {\"make_ms\": %.3f, \"wind_plus_drag_ms\": %.3f, \"wind_plus_drag_min_ms\": %.3f, \"wind_plus_drag_cpu_min_ms\": %.3f},\n"
                "  \"uhd_over_hd_cpu\": %.3f,\n  \"same_field\": %s,\n  \"target_ms\": 20,\n  \"meets_target\": %s\n}\n",
                bones, reps, hd.make_ms, hd.total_ms, hd.total_min_ms, hd.total_cpu_min_ms, uhd.make_ms, uhd.total_ms,
                uhd.total_min_ms, uhd.total_cpu_min_ms, uhd.total_cpu_min_ms / hd.total_cpu_min_ms,
                std::abs(hd.checksum - uhd.checksum) <= 1e-9 * std::abs(hd.checksum) ? "true" : "false",
                std::max(hd.total_cpu_min_ms, uhd.total_cpu_min_ms) < 20 ? "true" : "false");
    return 0;
}
