#pragma once
// Plain pixel buffers: what the readers hand to the rig and render rooms. No I/O here.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

namespace dyntex {

/// Premultiplied RGBA float, scene-linear in the working colour space, row-major, top row first.
struct ImageRGBA {
    int width = 0;
    int height = 0;
    std::vector<float> pixels;  ///< width*height*4

    float* at(int x, int y) { return &pixels[(static_cast<std::size_t>(y) * width + x) * 4]; }
    const float* at(int x, int y) const { return &pixels[(static_cast<std::size_t>(y) * width + x) * 4]; }
    float alpha(int x, int y) const { return at(x, y)[3]; }
};

/// The w x h pixels of `im` from (x, y) (inside it).
inline ImageRGBA crop(const ImageRGBA& im, int x, int y, int w, int h) {
    ImageRGBA out{w, h, std::vector<float>(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4)};
    for (int r = 0; r < h; ++r) std::copy_n(im.at(x, y + r), static_cast<std::size_t>(w) * 4, out.at(0, r));
    return out;
}

/// How a layer combines with what is below it: the W3C Compositing and Blending Level 1
/// separable modes (Photoshop's of the same names), premultiplied, in the working space; alpha
/// always composites as "over". With source (layer) colour cs and backdrop cb unpremultiplied,
/// alphas a_s and a_b, premultiplied Cs, Cb:
///   C = Cs (1 - a_b) + Cb (1 - a_s) + a_s a_b B(cb, cs)
/// with B from blend_separable(); normal is C = Cs + (1 - a_s) Cb, and add (Photoshop's Linear
/// Dodge) C = Cs + Cb, unclamped in scene-linear light.
enum class BlendMode {
    Normal, Multiply, Screen, Add,
    Darken, Lighten, Overlay, SoftLight, HardLight, ColorDodge, ColorBurn, LinearBurn, Difference, Exclusion,
    Subtract, VividLight, LinearLight, PinLight, HardMix, Divide,
    // Non-separable: B of a channel needs all three (blend_nonseparable()).
    Hue, Saturation, Color, Luminosity, DarkerColor, LighterColor,
};
/// How many modes BlendMode has (the last one's value + 1).
constexpr int kBlendModeCount = static_cast<int>(BlendMode::LighterColor) + 1;
/// Hue, saturation, color, luminosity, darker and lighter colour.
constexpr bool blend_is_nonseparable(BlendMode m) { return static_cast<int>(m) >= static_cast<int>(BlendMode::Hue); }

/// "normal", "multiply", "screen", "add", "darken", "lighten", "overlay", "soft-light",
/// "hard-light", "color-dodge", "color-burn", "linear-burn", "difference", "exclusion",
/// "subtract", "vivid-light", "linear-light", "pin-light", "hard-mix", "divide", "hue",
/// "saturation", "color", "luminosity", "darker-color", "lighter-color" (CSS mix-blend-mode's
/// names where it has the mode).
inline const char* blend_mode_name(BlendMode m) {
    switch (m) {
        case BlendMode::Multiply: return "multiply";
        case BlendMode::Screen: return "screen";
        case BlendMode::Add: return "add";
        case BlendMode::Darken: return "darken";
        case BlendMode::Lighten: return "lighten";
        case BlendMode::Overlay: return "overlay";
        case BlendMode::SoftLight: return "soft-light";
        case BlendMode::HardLight: return "hard-light";
        case BlendMode::ColorDodge: return "color-dodge";
        case BlendMode::ColorBurn: return "color-burn";
        case BlendMode::LinearBurn: return "linear-burn";
        case BlendMode::Difference: return "difference";
        case BlendMode::Exclusion: return "exclusion";
        case BlendMode::Subtract: return "subtract";
        case BlendMode::VividLight: return "vivid-light";
        case BlendMode::LinearLight: return "linear-light";
        case BlendMode::PinLight: return "pin-light";
        case BlendMode::HardMix: return "hard-mix";
        case BlendMode::Divide: return "divide";
        case BlendMode::Hue: return "hue";
        case BlendMode::Saturation: return "saturation";
        case BlendMode::Color: return "color";
        case BlendMode::Luminosity: return "luminosity";
        case BlendMode::DarkerColor: return "darker-color";
        case BlendMode::LighterColor: return "lighter-color";
        case BlendMode::Normal: break;
    }
    return "normal";
}

/// The mode of a blend_mode_name(); false for any other name.
inline bool blend_mode_from_name(const std::string& name, BlendMode& out) {
    for (int m = 0; m < kBlendModeCount; ++m)
        if (name == blend_mode_name(static_cast<BlendMode>(m))) {
            out = static_cast<BlendMode>(m);
            return true;
        }
    return false;
}

/// B(cb, cs) of a separable mode (W3C Compositing and Blending Level 1, section 10.1; the
/// Photoshop-only ones as psd-tools pins them against Photoshop's renders: linear burn
/// cb + cs - 1 and subtract cb - cs floored at 0, vivid light a burn by 2 cs or a dodge by
/// 2 cs - 1 without the backdrop's special cases, linear light cb + 2 cs - 1 within 0..1, pin
/// light min(cb, 2 cs) or max(cb, 2 cs - 1), hard mix 1 where cb + cs > 1 (or = 1 with cb > 0.5),
/// divide cb / cs up to 1): cb the backdrop's and cs the layer's unpremultiplied colour channel.
/// Normal gives cs, add cb + cs.
inline double blend_separable(BlendMode m, double cb, double cs) {
    const auto hard_light = [](double b, double s) {
        return s <= 0.5 ? b * 2 * s : b + (2 * s - 1) - b * (2 * s - 1);  // multiply / screen by 2s (- 1)
    };
    switch (m) {
        case BlendMode::Normal: return cs;
        case BlendMode::Multiply: return cb * cs;
        case BlendMode::Screen: return cb + cs - cb * cs;
        case BlendMode::Add: return cb + cs;
        case BlendMode::Darken: return cb < cs ? cb : cs;
        case BlendMode::Lighten: return cb > cs ? cb : cs;
        case BlendMode::Overlay: return hard_light(cs, cb);
        case BlendMode::HardLight: return hard_light(cb, cs);
        case BlendMode::SoftLight: {
            if (cs <= 0.5) return cb - (1 - 2 * cs) * cb * (1 - cb);
            const double d = cb <= 0.25 ? ((16 * cb - 12) * cb + 4) * cb : std::sqrt(cb);
            return cb + (2 * cs - 1) * (d - cb);
        }
        case BlendMode::ColorDodge:
            if (cb <= 0) return 0;
            if (cs >= 1) return 1;
            return cb / (1 - cs) < 1 ? cb / (1 - cs) : 1;
        case BlendMode::ColorBurn:
            if (cb >= 1) return 1;
            if (cs <= 0) return 0;
            return 1 - ((1 - cb) / cs < 1 ? (1 - cb) / cs : 1);
        case BlendMode::LinearBurn: return cb + cs - 1 > 0 ? cb + cs - 1 : 0;
        case BlendMode::Difference: return cb > cs ? cb - cs : cs - cb;
        case BlendMode::Exclusion: return cb + cs - 2 * cb * cs;
        case BlendMode::Subtract: return cb - cs > 0 ? cb - cs : 0;
        case BlendMode::VividLight:
            if (cs <= 0) return 0;
            if (cs >= 1) return 1;
            if (cs <= 0.5) return 1 - ((1 - cb) / (2 * cs) < 1 ? (1 - cb) / (2 * cs) : 1);
            return cb / (2 * (1 - cs)) < 1 ? cb / (2 * (1 - cs)) : 1;
        case BlendMode::LinearLight: {
            const double v = cb + 2 * cs - 1;
            return v < 0 ? 0 : v > 1 ? 1 : v;
        }
        case BlendMode::PinLight:
            if (cs > 0.5) return cb > 2 * cs - 1 ? cb : 2 * cs - 1;
            return cb < 2 * cs ? cb : 2 * cs;
        case BlendMode::HardMix: return (cb + cs > 1 || (cb + cs == 1 && cb > 0.5)) ? 1 : 0;
        case BlendMode::Divide:
            if (cs <= 0) return cb > 0 ? 1 : 0;
            return cb / cs < 1 ? cb / cs : 1;
        default: break;  // the non-separable modes: blend_nonseparable()
    }
    return cs;
}

/// B(cb, cs) of all three channels, for any mode: the non-separable ones by W3C Compositing and
/// Blending Level 1, section 10.2 (Lum with its weights 0.3, 0.59, 0.11, SetLum, ClipColor,
/// SetSat; darker and lighter colour pick the operand of lower or higher Lum, as Photoshop and
/// psd-tools do), the others channel by channel (blend_separable()).
inline void blend_rgb(BlendMode m, const double cb[3], const double cs[3], double out[3]) {
    if (!blend_is_nonseparable(m)) {
        for (int c = 0; c < 3; ++c) out[c] = blend_separable(m, cb[c], cs[c]);
        return;
    }
    const auto lum = [](const double* c) { return 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2]; };
    const auto clip_color = [&](double* c) {
        const double l = lum(c);
        const double n = std::min({c[0], c[1], c[2]}), x = std::max({c[0], c[1], c[2]});
        if (n < 0 && l - n > 0)
            for (int k = 0; k < 3; ++k) c[k] = l + (c[k] - l) * l / (l - n);
        if (x > 1 && x - l > 0)
            for (int k = 0; k < 3; ++k) c[k] = l + (c[k] - l) * (1 - l) / (x - l);
    };
    const auto set_lum = [&](const double* c, double l, double* o) {
        const double d = l - lum(c);
        for (int k = 0; k < 3; ++k) o[k] = c[k] + d;
        clip_color(o);
    };
    const auto sat = [](const double* c) { return std::max({c[0], c[1], c[2]}) - std::min({c[0], c[1], c[2]}); };
    // SetSat: the largest channel becomes s, the smallest 0, the middle one in proportion.
    const auto set_sat = [](const double* c, double s, double* o) {
        int hi = 0, lo = 0;
        for (int k = 1; k < 3; ++k) {
            if (c[k] > c[hi]) hi = k;
            if (c[k] < c[lo]) lo = k;
        }
        if (c[hi] <= c[lo]) { o[0] = o[1] = o[2] = 0; return; }
        const int mid = 3 - hi - lo;
        o[mid] = (c[mid] - c[lo]) * s / (c[hi] - c[lo]);
        o[hi] = s;
        o[lo] = 0;
    };
    double t[3];
    switch (m) {
        case BlendMode::Hue: set_sat(cs, sat(cb), t); set_lum(t, lum(cb), out); return;
        case BlendMode::Saturation: set_sat(cb, sat(cs), t); set_lum(t, lum(cb), out); return;
        case BlendMode::Color: set_lum(cs, lum(cb), out); return;
        case BlendMode::Luminosity: set_lum(cb, lum(cs), out); return;
        case BlendMode::DarkerColor: {
            const double* p = lum(cs) < lum(cb) ? cs : cb;
            for (int k = 0; k < 3; ++k) out[k] = p[k];
            return;
        }
        default: {
            const double* p = lum(cs) > lum(cb) ? cs : cb;
            for (int k = 0; k < 3; ++k) out[k] = p[k];
            return;
        }
    }
}

/// Premultiplied layer colour L (alpha L[3] > 0, already faded by any opacity) onto the
/// premultiplied backdrop C by the general form above, C = Cs (1 - a_b) + Cb (1 - a_s) +
/// a_s a_b B(cb, cs), alpha as "over". Any mode; the renderer's "over", multiply, screen and add
/// take shorter forms of the same.
inline void blend_general(BlendMode m, const float* L, float* C) {
    if (!(L[3] > 0)) return;
    const double as = L[3], ab = C[3];
    double cs[3], cb[3], B[3];
    for (int c = 0; c < 3; ++c) cs[c] = L[c] / as, cb[c] = ab > 0 ? C[c] / ab : 0.0;
    blend_rgb(m, cb, cs, B);
    for (int c = 0; c < 3; ++c) C[c] = static_cast<float>(L[c] * (1 - ab) + C[c] * (1 - as) + as * ab * B[c]);
    C[3] = static_cast<float>(as + (1 - as) * ab);
}

struct Layer {
    std::string name;
    std::string group_path;   ///< "Group/Subgroup" of the PSD layer groups it sits in, "" at top
    int x = 0;                ///< px, canvas position of the image's left column (may be < 0)
    int y = 0;                ///< px, canvas position of its top row
    bool visible = true;
    float opacity = 1.0f;     ///< 0..1, with the fades of the LayerGroups it is in
    BlendMode blend = BlendMode::Normal;
    /// Stack index of the layer this one is clipped to (a PSD clipping mask: its image already
    /// holds the base's alpha at rest), or -1. Such a layer has no skeleton of its own by default:
    /// build_cards draws it on its base's card mesh, so it moves with its base and stays inside it.
    int clip_base = -1;
    ImageRGBA image;          ///< premultiplied linear float RGBA
};

/// A group of layers that composites as one picture (a PSD layer group with opacity below
/// 100 %, or an isolated one: a blend mode other than pass through).
/// - Pass through: its layers composite onto what is below (C_below), and the result replaces
///   C_below by the share `opacity`: C = C_below + opacity (C - C_below). With normal layers that
///   is the group's own composite, faded, laid "over".
/// - Isolated: its layers composite onto transparency into G; then G, faded by `opacity`,
///   combines with C_below by `blend` as a layer would.
/// Its layers' `opacity` includes the fade, for whoever draws a layer on its own (EXR layer
/// parts, glTF, USD).
struct LayerGroup {
    std::string name;     ///< "Group/Subgroup"
    int first = 0;        ///< stack index of its bottom layer
    int last = -1;        ///< stack index of its top layer (its layers are first..last)
    float opacity = 1.0f; ///< 0..1, the group's own
    bool isolated = false;
    BlendMode blend = BlendMode::Normal;  ///< how an isolated group combines with what is below
};

/// How a group combines with what is below, by name: "pass through", or its blend mode's
/// name when it is isolated (what inspect, the plates and the exports say).
inline const char* group_blend_name(const LayerGroup& g) { return g.isolated ? blend_mode_name(g.blend) : "pass through"; }

/// Layers bottom (index 0, drawn first) to top, on a canvas of canvas_width x canvas_height.
struct LayerStack {
    int canvas_width = 0;
    int canvas_height = 0;
    std::string working_space;  ///< OCIO colour space the pixels are in
    std::vector<Layer> layers;
    std::vector<LayerGroup> groups;  ///< faded groups, nested or apart (never partly overlapping)
    ImageRGBA composite;        ///< the file's own flattened picture if it has one (may be empty)
    std::vector<std::string> notes;  ///< what the reader skipped or approximated, and why (for the user)
};

}  // namespace dyntex
