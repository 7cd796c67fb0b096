#pragma once
// Layer stacks in: PSD (through OpenImageIO, in a time-bounded child process), a manifest of
// per-layer image files (schemas/layers.schema.json), or a multi-part EXR whose parts are layers.
// Every reader returns premultiplied linear float RGBA in the working space, layers bottom->top.
#include <string>

#include "dyntex/core/image.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/core/status.hpp"
#include "dyntex/formats/colour.hpp"

namespace dyntex {

struct LayerReadOptions {
    std::string colorspace = "sRGB - Texture";  ///< declared space of integer (8/16-bit) art
    /// A PSD's embedded ICC profile, where OpenColorIO can apply it and it is not `colorspace`
    /// already, decodes its integer art instead of `colorspace` (false: `colorspace` always).
    bool embedded_profile = true;
    std::string working_space = "ACEScg";       ///< space of the returned pixels
    /// When set, the space of the returned pixels for art stored as floats instead (a 32-bit PSD,
    /// a multi-part EXR): with colour.blend "painting" working_space is the art's encoded space,
    /// but float art is linear light and Photoshop blends 32-bit documents linearly.
    std::string float_working_space;
    Background background;                      ///< key colour -> alpha 0 (paper 5.1)
    double timeout_s = 20;                      ///< s, bound on decoding one file
    /// PSD: composite the layers as read and compare them with the file's own flattened picture;
    /// a note when they differ (what the layers lack will be missing from the plates). Costs a
    /// colour conversion of every layer: for init and inspect, not for every render.
    bool check_flattened = false;
    /// Test hook: decode through OIIO's ImageCache (the path that spins forever on some PSDs) to
    /// show that the time bound holds whichever way OIIO reads.
    bool through_image_cache = false;
};

Result<LayerStack> read_psd(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt);
Result<LayerStack> read_layer_manifest(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt);
/// EXR parts = layers, already linear (colour space from the part header's "colorspace"/"oiio:ColorSpace"
/// attribute, else the working space).
Result<LayerStack> read_multipart_exr(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt);
/// Dispatch on shot.layer_source, with the shot's colour space, working space and background
/// (`check_flattened`: LayerReadOptions::check_flattened).
Result<LayerStack> load_layer_stack(const ShotData& shot, const ColourConfig& cc, bool check_flattened = false);

}  // namespace dyntex
