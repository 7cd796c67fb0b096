#pragma once
// Motion: the one interface between the dynamics and everything downstream. The renderer and
// the exporters never know whether a plant or a walker produced it; they evaluate it at any t.
#include <complex>
#include <string>
#include <vector>

#include <array>

#include "dyntex/core/pose.hpp"
#include "dyntex/core/rig.hpp"
#include "dyntex/core/status.hpp"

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
    /// The rig the motion was made for, as a motion file records it (node count -1 and no bones
    /// when not known, e.g. a motion made in memory): a motion only fits a rig of that topology.
    int rig_node_count = -1;
    std::vector<std::array<int, 2>> rig_bones;  ///< each bone's (from, to) nodes, in bone order

    /// Pose at time t (s). Channels not present stay at rest. Pose::bone_angle holds WORLD angles:
    /// a BoneLocalAngle channel's value is added to its parent bone's world angle (resolved
    /// parents first, whatever the channel order; a cycle of parents is cut where it closes).
    Pose evaluate(double t, std::size_t bone_count, std::size_t node_count) const;
};

/// The index of the first channel holding a value that is not a finite number (a solve driven
/// out of any physical range overflows), or -1 when every value is finite.
int first_non_finite_channel(const Motion& m);

/// Whether `m` can drive `rig`: the rig it records (rig_node_count, rig_bones) is this rig's
/// topology, and every channel's bone or node is one of the rig's. Otherwise an Error whose
/// `where` is a JSON pointer into the motion file (the caller names the file): a motion baked
/// for another rig, or for this one before its skeleton changed, would move the wrong bones.
Status motion_fits_rig(const Motion& m, const RigData& rig);

/// How many frames, from the shot's start frame, show a motion at `fps`: the one count that
/// render's default range, check's expected sequence, inspect and the glTF and USD keys share.
/// A loop: N = round(period x fps) frames (frame N is frame 0 again). A motion that does not loop
/// (a walk): frames k = 0..K at k / fps, K = ceil(period x fps), so that its end pose, which
/// falls between two frames unless period x fps is whole, is its last frame (evaluate() holds
/// the end pose after it). At least one frame.
long motion_frame_count(double period, double fps, bool periodic);

/// Value of one channel at t (s), honouring Motion::periodic for sampled channels.
double evaluate_channel(const Channel& c, double t, double period, bool periodic);

}  // namespace dyntex
