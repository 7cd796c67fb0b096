#pragma once
// Procedural, deterministic drawing for the bundled examples: a tiny PRNG (no std
// distributions: their output differs between standard libraries), anti-aliased variable-width
// strokes and the description of one example (layers + rig + shot settings).
#include <cstdint>
#include <string>
#include <vector>

#include <glm/vec2.hpp>

#include "dyntex/core/rig.hpp"
#include "dyntex/formats/psd_writer.hpp"

namespace dyntex::examples {

/// SplitMix64: a fixed, documented sequence for a given seed on every platform.
class Rng {
public:
    explicit Rng(std::uint64_t seed) : s_(seed) {}
    std::uint64_t next() {
        std::uint64_t z = (s_ += 0x9E3779B97F4A7C15ull);
        z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
        z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
        return z ^ (z >> 31);
    }
    /// Uniform in [0, 1) from the top 53 bits.
    double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }
    double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
    int integer(int lo, int hi) { return lo + static_cast<int>(uniform() * (hi - lo + 1)); }  ///< in [lo, hi]

private:
    std::uint64_t s_;
};

struct Rgb { double r = 0, g = 0, b = 0; };  ///< sRGB-encoded, 0..1
Rgb mix(const Rgb& a, const Rgb& b, double t);
Rgb scale(const Rgb& a, double k);

/// One point of a stroke's centreline with the stroke's half-width there.
struct StrokePoint {
    glm::dvec2 p;  ///< px
    double r;      ///< px, half-width
};

/// Colour of a stroke pixel: `t` arc-length fraction along the stroke (0 at its start), `across`
/// distance from the centreline / half-width (0..1), `to_node` px along the stroke to the
/// nearest centreline point (a node of the rig).
struct StrokeStyle {
    Rgb start, end;                ///< colour at t = 0 and t = 1
    double edge_darken = 0.25;     ///< fraction darker at the rim (rounded look)
    double ring_px = 0;            ///< > 0: darker band this wide around inner points (bamboo nodes)
    double ring_darken = 0.35;
    double highlight = 0.0;        ///< lighter streak on one side of the centreline
};

/// A canvas-sized premultiplied RGBA raster (sRGB-encoded values, 0..1).
class Raster {
public:
    Raster(int w, int h) : w_(w), h_(h), px_(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4, 0.0f) {}
    int width() const { return w_; }
    int height() const { return h_; }
    float* at(int x, int y) { return &px_[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)) * 4]; }
    const float* at(int x, int y) const { return &px_[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)) * 4]; }
    /// "over" of straight colour c with coverage a.
    void blend(int x, int y, const Rgb& c, double a);

    /// An anti-aliased stroke: the union of the tapered capsules between consecutive points
    /// (coverage = clamp(r - d + 0.5, 0, 1), d = distance of the pixel centre to the centreline).
    void stroke(const std::vector<StrokePoint>& pts, const StrokeStyle& style);
    /// Vertical gradient, opaque: top colour to horizon colour above `horizon_y`, then ground.
    void background(const Rgb& top, const Rgb& horizon, const Rgb& ground_top, const Rgb& ground_bottom, int horizon_y);

    /// Crops to the bounding box of non-transparent pixels and converts to straight 8-bit.
    PsdLayer to_layer(const std::string& name) const;

private:
    int w_, h_;
    std::vector<float> px_;
};

/// One bundled example: its layers (bottom to top), rig and shot settings.
struct Example {
    std::string name;
    int width = 0, height = 0;         ///< px canvas
    std::vector<PsdLayer> layers;      ///< bottom to top
    RigData rig;                       ///< bone.layer indexes rig.layer_names
    double pixels_per_metre = 500;     ///< px/m
    double ground_y = 0;               ///< px
    std::string dynamics = "plant";
    std::string description;
};

/// Rig building helpers: nodes are rounded to 1/100 px before anything is drawn along them,
/// so that the strokes follow exactly the centreline the rig file states.
int add_node(RigData& rig, const std::string& name, glm::dvec2 pos, bool fixed = false);
int add_bone(RigData& rig, const std::string& name, int from, int to, int group, int layer);

Example make_grass();
Example make_bamboo();
Example make_person();

}  // namespace dyntex::examples
