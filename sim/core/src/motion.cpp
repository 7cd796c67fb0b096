#include "dyntex/core/motion.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>

namespace dyntex {

double evaluate_channel(const Channel& c, double t, double period, bool periodic) {
    if (c.is_sampled()) {
        // Catmull-Rom through the samples; periodic channels wrap (the sample at t0 + period is
        // not stored: it equals samples[0]).
        const auto n = static_cast<long>(c.samples.size());
        if (n == 1) return c.samples[0];
        double u = (t - c.t0) / c.dt;
        if (periodic) {
            const double len = period / c.dt;
            u = std::fmod(u, len);
            if (u < 0) u += len;
        } else {
            u = std::clamp(u, 0.0, static_cast<double>(n - 1));
        }
        const long i1 = static_cast<long>(std::floor(u));
        const double f = u - static_cast<double>(i1);
        auto at = [&](long i) {
            if (periodic) return c.samples[static_cast<std::size_t>(((i % n) + n) % n)];
            return c.samples[static_cast<std::size_t>(std::clamp(i, 0L, n - 1))];
        };
        const double p0 = at(i1 - 1), p1 = at(i1), p2 = at(i1 + 1), p3 = at(i1 + 2);
        return 0.5 * ((2 * p1) + (-p0 + p2) * f + (2 * p0 - 5 * p1 + 4 * p2 - p3) * f * f +
                      (-p0 + 3 * p1 - 3 * p2 + p3) * f * f * f);
    }
    // v(t) = mean + sum_k Re(c_k e^{i k w t}), by the angle-addition recurrence (one sin/cos).
    const double w = 2.0 * std::numbers::pi * t / period;
    const std::complex<double> step(std::cos(w), std::sin(w));
    std::complex<double> e = step;
    double v = c.mean;
    for (const auto& h : c.harmonics) {
        v += h.real() * e.real() - h.imag() * e.imag();
        e *= step;
    }
    return v;
}

long motion_frame_count(double period, double fps, bool periodic) {
    const double frames = std::isfinite(period * fps) ? std::clamp(period * fps, 0.0, 1e9) : 0.0;
    if (periodic) return std::max(1L, std::lround(frames));
    // (- 1e-9: a whole number of frames that rounding left a hair above stays whole)
    return std::max(0L, static_cast<long>(std::ceil(frames - 1e-9))) + 1;
}

Pose Motion::evaluate(double t, std::size_t bone_count, std::size_t node_count) const {
    Pose p;
    p.bone_angle.assign(bone_count, 0.0);
    p.roots.assign(node_count, RootTransform{});
    std::vector<int> parent;  // per bone, for BoneLocalAngle channels; filled on first use
    for (const Channel& c : channels) {
        const double v = evaluate_channel(c, t, period, periodic);
        const auto i = static_cast<std::size_t>(c.index);
        switch (c.kind) {
            case ChannelKind::BoneAngle: if (i < bone_count) p.bone_angle[i] = v; break;
            case ChannelKind::BoneLocalAngle:
                if (i < bone_count) {
                    p.bone_angle[i] = v;
                    if (parent.empty()) parent.assign(bone_count, -1);
                    if (c.parent >= 0 && static_cast<std::size_t>(c.parent) < bone_count && c.parent != c.index)
                        parent[i] = c.parent;
                }
                break;
            case ChannelKind::RootX: if (i < node_count) p.roots[i].translation.x = v; break;
            case ChannelKind::RootY: if (i < node_count) p.roots[i].translation.y = v; break;
            case ChannelKind::RootScale: if (i < node_count) p.roots[i].scale = v; break;
            case ChannelKind::RootMirror: if (i < node_count) p.roots[i].mirror = v < 0 ? -1.0 : 1.0; break;
        }
    }
    if (!parent.empty()) {
        // world(b) = local(b) + world(parent(b)): walk up to a resolved bone, then add downwards.
        std::vector<char> done(bone_count);
        for (std::size_t b = 0; b < bone_count; ++b) done[b] = parent[b] < 0;
        std::vector<std::size_t> chain;
        for (std::size_t b = 0; b < bone_count; ++b) {
            chain.clear();
            std::size_t c = b;
            while (!done[c] && chain.size() <= bone_count) {
                chain.push_back(c);
                c = static_cast<std::size_t>(parent[c]);
            }
            if (!done[c]) done[c] = 1;  // a cycle: its first bone stands as it is
            for (auto it = chain.rbegin(); it != chain.rend(); ++it) {
                const std::size_t u = *it;
                if (done[u]) continue;
                p.bone_angle[u] += p.bone_angle[static_cast<std::size_t>(parent[u])];
                done[u] = 1;
            }
        }
    }
    return p;
}

int first_non_finite_channel(const Motion& m) {
    for (std::size_t i = 0; i < m.channels.size(); ++i) {
        const Channel& c = m.channels[i];
        bool ok = std::isfinite(c.mean) && std::isfinite(c.t0) && std::isfinite(c.dt);
        for (const auto& h : c.harmonics) ok = ok && std::isfinite(h.real()) && std::isfinite(h.imag());
        for (double v : c.samples) ok = ok && std::isfinite(v);
        if (!ok) return static_cast<int>(i);
    }
    return -1;
}

Status motion_fits_rig(const Motion& m, const RigData& rig) {
    const auto n = [](std::size_t v) { return std::to_string(v); };
    const std::string again = ": bake the motion again from this shot (dyntex bake)";
    if (m.rig_node_count >= 0 &&
        (static_cast<std::size_t>(m.rig_node_count) != rig.nodes.size() || m.rig_bones.size() != rig.bones.size()))
        return Error{"", "/node_count", "the motion was made for a rig of " + n(static_cast<std::size_t>(m.rig_node_count)) +
                                            " nodes and " + n(m.rig_bones.size()) + " bones; the shot's rig has " +
                                            n(rig.nodes.size()) + " nodes and " + n(rig.bones.size()) + " bones" + again};
    if (m.rig_node_count >= 0)
        for (std::size_t b = 0; b < rig.bones.size(); ++b)
            if (m.rig_bones[b][0] != rig.bones[b].from || m.rig_bones[b][1] != rig.bones[b].to)
                return Error{"", "/bones/" + n(b),
                             "the motion's bone " + n(b) + " joins nodes " + n(static_cast<std::size_t>(m.rig_bones[b][0])) +
                                 " and " + n(static_cast<std::size_t>(m.rig_bones[b][1])) + ", the shot's bone '" +
                                 rig.bones[b].name + "' joins " + n(static_cast<std::size_t>(rig.bones[b].from)) + " and " +
                                 n(static_cast<std::size_t>(rig.bones[b].to)) + again};
    for (std::size_t i = 0; i < m.channels.size(); ++i) {
        const Channel& c = m.channels[i];
        const bool bone = c.kind == ChannelKind::BoneAngle || c.kind == ChannelKind::BoneLocalAngle;
        const std::size_t limit = bone ? rig.bones.size() : rig.nodes.size();
        const bool bad_parent = c.kind == ChannelKind::BoneLocalAngle &&
                                (c.parent < 0 || static_cast<std::size_t>(c.parent) >= rig.bones.size());
        if (c.index < 0 || static_cast<std::size_t>(c.index) >= limit || bad_parent)
            return Error{"", "/channels/" + n(i) + (bad_parent ? "/parent" : "/index"),
                         std::string("channel ") + n(i) + " drives " + (bone ? "bone " : "node ") +
                             std::to_string(bad_parent ? c.parent : c.index) + ", which the shot's rig (" +
                             n(rig.bones.size()) + " bones, " + n(rig.nodes.size()) + " nodes) does not have" + again};
    }
    return {};
}

}  // namespace dyntex
