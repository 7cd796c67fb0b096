#pragma once
// Motion: the one interface between the dynamics and everything downstream. The renderer and
// the exporters never know whether a plant or a walker produced it; they evaluate it at any t.
#include <complex>
#include <string>
#include <vector>

#include "dyntex/core/pose.hpp"

namespace dyntex {

/// What a channel drives.
enum class ChannelKind {
    BoneAngle,   ///< rad, world rotation of a bone away from its rest direction (image axes, y down:
                 ///< positive turns +x towards +y, i.e. clockwise on screen)
    RootX,       ///< px, translation of a root node
    RootY,       ///< px
    RootScale,   ///< unitless, uniform scale of the root's tree about its rest root position
    RootMirror,  ///< +1 or -1: the card flipped horizontally about the root (walker turning back)
    BoneLocalAngle,  ///< rad, a bone's world rotation MINUS that of bone Channel::parent (added to it
                     ///< by Motion::evaluate, parents first): stores a bone's own sway without the
                     ///< motion it rides on, which needs far fewer harmonics
};

/// One animated value. Either a truncated Fourier series over the period,
///   v(t) = mean + sum_k Re( c_k exp(i 2 pi k t / period) ),  k = 1..harmonics.size()
/// (so c_k = 2 X_k / N of a DFT), or uniformly sampled values with Catmull-Rom interpolation.
struct Channel {
    ChannelKind kind = ChannelKind::BoneAngle;
    int index = 0;  ///< bone index (BoneAngle, BoneLocalAngle) or node index of the root (Root*)
    int parent = -1;  ///< BoneLocalAngle: the bone whose world angle this channel adds to
    // Fourier form
    double mean = 0;
    std::vector<std::complex<double>> harmonics;  ///< c_1..c_K
    /// > 0: the coefficients are quantised, every re and im an integer multiple of `step` (and
    /// `step` and `mean` exact in float32), so a writer may store them as integers (packed form).
    double step = 0;
    // Sampled form (used when samples is not empty)
    double t0 = 0;             ///< s, time of samples[0]
    double dt = 0;             ///< s, sample spacing
    std::vector<double> samples;
    bool is_sampled() const { return !samples.empty(); }
};

struct Motion {
    std::string source;     ///< "plant", "walk", "rest"
    double period = 10.0;   ///< s; the loop length (periodic) or the duration (not periodic)
    double fps = 24.0;      ///< frames per second the motion was made for
    bool periodic = true;   ///< evaluate(t) wraps t into [0, period)
    std::vector<Channel> channels;

    /// Pose at time t (s). Channels not present stay at rest. Pose::bone_angle holds WORLD angles:
    /// a BoneLocalAngle channel's value is added to its parent bone's world angle (resolved
    /// parents first, whatever the channel order; a cycle of parents is cut where it closes).
    Pose evaluate(double t, std::size_t bone_count, std::size_t node_count) const;
};

/// Value of one channel at t (s), honouring Motion::periodic for sampled channels.
double evaluate_channel(const Channel& c, double t, double period, bool periodic);

}  // namespace dyntex
