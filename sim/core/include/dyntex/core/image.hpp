#pragma once
// Plain pixel buffers: what the readers hand to the rig and render rooms. No I/O here.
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

/// How a layer combines with what is below it (W3C Compositing and Blending Level 1 separable
/// modes, premultiplied, in the linear working space; alpha always composites as "over"):
/// normal C = L + (1 - a_L) C; multiply C = L (1 - a_C) + C (1 - a_L) + L C; screen
/// C = L + C - L C; add (Photoshop's Linear Dodge) C = L + C, unclamped in scene-linear light.
enum class BlendMode { Normal, Multiply, Screen, Add };

/// "normal", "multiply", "screen", "add".
inline const char* blend_mode_name(BlendMode m) {
    switch (m) {
        case BlendMode::Multiply: return "multiply";
        case BlendMode::Screen: return "screen";
        case BlendMode::Add: return "add";
        case BlendMode::Normal: break;
    }
    return "normal";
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
