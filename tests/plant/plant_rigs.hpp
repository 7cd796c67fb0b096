#pragma once
// Procedural rigs and closed-form drag for the plant tests.
#include <cmath>
#include <numbers>
#include <vector>

#include "dyntex/core/rig.hpp"

namespace dyntex::test {

inline int add_node(RigData& rig, glm::dvec2 p, bool fixed = false) {
    rig.nodes.push_back({"n" + std::to_string(rig.nodes.size()), p, fixed});
    return static_cast<int>(rig.nodes.size()) - 1;
}

// A chain of `count` bones of `len` px from node `from`, direction angle `a` (rad, image axes),
// bending by `curl` rad per bone. Returns the node indices (from first).
inline std::vector<int> add_chain(RigData& rig, int from, double a, double len, int count, int group, double curl = 0) {
    std::vector<int> out{from};
    glm::dvec2 p = rig.nodes[from].pos;
    for (int i = 0; i < count; ++i) {
        p += len * glm::dvec2(std::cos(a), std::sin(a));
        const int n = add_node(rig, p);
        rig.bones.push_back({"b" + std::to_string(rig.bones.size()), out.back(), n, group, 0, {}});
        out.push_back(n);
        a += curl;
    }
    return out;
}

/// A straight vertical branch of `bones` bones, `length_px` long, one group.
inline RigData single_branch(int bones, double length_px, double f0, double tau0, double A0) {
    RigData rig;
    rig.layer_names = {"blade"};
    rig.groups.push_back({"blade", f0, tau0, A0, std::nullopt, 4, false});
    const int root = add_node(rig, {500, 1000}, true);
    add_chain(rig, root, -std::numbers::pi / 2, length_px / bones, bones, 0);
    build_topology(rig);
    return rig;
}

/// A bamboo-like clump: culms of 40 bones, side branches of 6, two leaves of 3 at each branch
/// (about 1000 bones), three groups.
inline RigData bamboo_like(int culms = 6) {
    RigData rig;
    rig.layer_names = {"culm", "branch", "leaf"};
    rig.groups.push_back({"culm", 0.6, 3.0, 0.05, std::nullopt, 4, false});
    rig.groups.push_back({"branch", 1.5, 1.5, 0.08, std::nullopt, 4, false});
    rig.groups.push_back({"leaf", 3.0, 0.8, 0.15, std::nullopt, 4, false});
    for (int c = 0; c < culms; ++c) {
        const int root = add_node(rig, {300.0 + 120.0 * c, 1040}, true);
        const double lean = -std::numbers::pi / 2 + 0.05 * (c - culms / 2.0);
        const std::vector<int> culm = add_chain(rig, root, lean, 20, 40, 0, 0.004 * (c % 2 ? 1 : -1));
        for (int i = 12; i <= 39; i += 4) {
            const double side = (i / 4) % 2 ? 1.0 : -1.0;
            const double a = lean + side * 0.9;
            const std::vector<int> br = add_chain(rig, culm[i], a, 12, 6, 1, -side * 0.05);
            for (int at : {3, 6}) {
                add_chain(rig, br[at], a + side * 0.6, 8, 3, 2, side * 0.1);
                add_chain(rig, br[at], a - side * 0.5, 8, 3, 2, -side * 0.1);
            }
        }
    }
    for (auto& b : rig.bones) b.layer = b.group;
    build_topology(rig);
    return rig;
}

/// Closed-form drag (eq. 4 without C_d) of a spatially uniform wind along `dir_rad`:
/// U(t) = mean + sum_h amp_h cos(2 pi k_h t / T + phase_h); q = 1/2 rho U_n |U_n|.
struct Gust { int k; double amp, phase; };
inline std::vector<double> uniform_wind_drag(const RigData& rig, int n_times, double period, double mean,
                                             std::vector<Gust> gusts, double dir_rad = 0, double rho = 1.2) {
    std::vector<double> out(rig.bones.size() * n_times);
    const glm::dvec2 wdir(std::cos(dir_rad), std::sin(dir_rad));
    for (std::size_t b = 0; b < rig.bones.size(); ++b) {
        glm::dvec2 d = rig.nodes[rig.bones[b].to].pos - rig.nodes[rig.bones[b].from].pos;
        d /= std::sqrt(d.x * d.x + d.y * d.y);
        const glm::dvec2 n(-d.y, d.x);
        for (int j = 0; j < n_times; ++j) {
            const double t = j * period / n_times;
            double u = mean;
            for (const Gust& g : gusts) u += g.amp * std::cos(2 * std::numbers::pi * g.k * t / period + g.phase);
            const double un = u * (wdir.x * n.x + wdir.y * n.y);
            out[b * n_times + j] = 0.5 * rho * un * std::abs(un);
        }
    }
    return out;
}

}  // namespace dyntex::test
