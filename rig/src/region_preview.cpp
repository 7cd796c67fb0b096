// A region map as a picture, for checking the image <-> skeleton correspondence by eye
// (`dyntex rig --regions-png`): each bone its own colour, pixels the nearest-bone fill gave
// (outside every a1..a6 region, method.md 5) darker, background transparent.
#include <cmath>

#include "dyntex/rig/regions.hpp"

namespace dyntex {

namespace {

/// A colour per bone index: hues a golden-ratio step apart (neighbouring indices far apart on
/// the wheel), two brightness and saturation levels alternating, so nearby bones differ.
std::array<unsigned char, 3> bone_colour(int bone) {
    const double h = std::fmod(0.61803398875 * bone, 1.0) * 6.0;
    const double s = bone % 2 ? 0.55 : 0.85, v = (bone / 2) % 2 ? 0.8 : 0.98;
    const int i = static_cast<int>(h);
    const double f = h - i, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
    double r = v, g = t, b = p;
    switch (i % 6) {
        case 0: r = v, g = t, b = p; break;
        case 1: r = q, g = v, b = p; break;
        case 2: r = p, g = v, b = t; break;
        case 3: r = p, g = q, b = v; break;
        case 4: r = t, g = p, b = v; break;
        default: r = v, g = p, b = q; break;
    }
    auto u8 = [](double c) { return static_cast<unsigned char>(std::lround(255 * c)); };
    return {u8(r), u8(g), u8(b)};
}

}  // namespace

std::vector<unsigned char> region_map_rgba8(const RegionMap& m) {
    std::vector<unsigned char> out(static_cast<std::size_t>(m.width) * static_cast<std::size_t>(m.height) * 4, 0);
    if (m.bone.empty()) return out;
    for (std::size_t i = 0; i < m.bone.size(); ++i) {
        if (m.bone[i] < 0) continue;
        const auto c = bone_colour(m.bone[i]);
        const bool filled = m.in_region[i] == 0;
        for (int k = 0; k < 3; ++k) out[4 * i + k] = filled ? static_cast<unsigned char>(c[k] * 3 / 5) : c[k];
        out[4 * i + 3] = 255;
    }
    return out;
}

}  // namespace dyntex
