#pragma once
// Colour management through OpenColorIO: which config, colour-space conversions of premultiplied
// working images, EXR chromaticities and display/texture encodings.
#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

#include "dyntex/core/image.hpp"
#include "dyntex/core/status.hpp"

namespace dyntex {

class ColourConfig {
public:
    /// explicit_path if not empty, else $OCIO if set, else dyntex's bundled config
    /// (formats/colour/data/config.ocio, found via the compile definition DYNTEX_DATA_DIR).
    static Result<ColourConfig> load(const std::string& explicit_path);

    /// The config file in use.
    const std::string& path() const;
    /// OpenColorIO's cache id of the config: changes whenever what the config does changes
    /// (its contents, the files and environment it reads), for keys of what a render made.
    std::string cache_id() const;
    /// True if `name` is a colour space, alias or role of the config.
    bool has_space(const std::string& name) const;
    /// The colour space `name` (a space, alias or role) stands for, by its own name ("" if none):
    /// the role aces_interchange is "ACES2065-1" in most configs.
    std::string space_name(const std::string& name) const;
    /// True if the config declares `name` scene-linear (OCIO encoding "scene-linear") or data,
    /// i.e. premultiplied values may be blended and filtered in it. False for display-referred
    /// encodings (sdr-video, log, ...), for spaces that declare no encoding, and unknown names.
    bool is_scene_linear(const std::string& name) const;
    /// The OCIO encoding a space declares ("scene-linear", "sdr-video", "log", ...; "" if none).
    std::string encoding_of(const std::string& name) const;

    /// Converts a premultiplied image in place from one colour space to another (unpremultiply
    /// around non-linear spaces).
    Status convert(ImageRGBA& img, const std::string& from, const std::string& to) const;
    /// Straight (non-premultiplied) RGB triples in place.
    Status convert_rgb(float* rgb, std::size_t count, const std::string& from, const std::string& to) const;
    /// Straight RGB triples in place from the device RGB of an ICC profile (the bytes of one
    /// embedded in an image file) to `to`: OpenColorIO's ICC reader (RGB matrix/TRC profiles
    /// only) takes them to CIE XYZ D65 (Bradford from the profile's D50), and the config's
    /// `cie_xyz_d65_interchange` role on to `to`. Errors: a profile OCIO cannot apply (grey,
    /// CMYK, LUT-based), a config without that role.
    Status convert_rgb_from_icc(float* rgb, std::size_t count, const std::vector<unsigned char>& icc,
                                const std::string& to) const;
    /// Largest difference, over a grid of straight RGB colours, between decoding them through the
    /// ICC profile and through colour space `space` (both to the XYZ role): ~0 when the profile
    /// is `space` (e.g. "sRGB IEC61966-2.1" and "sRGB - Texture").
    Result<double> icc_distance(const std::vector<unsigned char>& icc, const std::string& space) const;
    /// EXR chromaticities of a space: red xy, green xy, blue xy, white xy.
    Result<std::array<float, 8>> chromaticities(const std::string& space) const;
    /// Whether `display` is one of the config's displays and `view` one of its views; the error
    /// lists what there is (its `where` is "/colour/display" or "/colour/view"). With `from` (a
    /// colour space), also that OCIO can make the transform from it to the view: a view whose
    /// LUT file is missing or broken fails here, at "/colour/view", not at the first preview.
    /// With `looks` (OCIO's look list: names split by ',' or ':', each optionally '+' forward or
    /// '-' inverse), also that every look is the config's (else at "/colour/look").
    Status check_display_view(const std::string& display, const std::string& view, const std::string& from = {},
                              const std::string& looks = {}) const;
    /// The config's default view of `display` ("" when the display is not in the config).
    std::string default_view(const std::string& display) const;
    /// Display-referred 8-bit straight RGBA (for preview PNGs and glTF/USD textures) through display/view.
    /// Non-empty `looks` replace the view's own looks (OCIO's looks override, as a viewer's
    /// per-shot look does): each applied in its process space before the view.
    Status to_display_rgba8(const ImageRGBA& img, const std::string& from, const std::string& display,
                            const std::string& view, std::vector<unsigned char>& out, const std::string& looks = {}) const;
    /// What an 8-bit encoding clipped: of the pixels with any alpha, how many had an encoded
    /// colour channel outside 0..1 (beyond half a code value), and the lowest and highest value.
    struct Clipped {
        long painted = 0, clipped = 0;
        float lo = 0, hi = 1;
    };
    /// sRGB-encoded 8-bit straight RGBA of a working-space image (for textures): the inverse of the
    /// load conversion. With `clipped`: what did not fit (scene-linear values above white, colours
    /// outside the sRGB gamut).
    Status to_srgb_texture_rgba8(const ImageRGBA& img, const std::string& from, std::vector<unsigned char>& out,
                                 Clipped* clipped = nullptr) const;

    struct Impl;

private:
    std::shared_ptr<const Impl> impl_;  // shared: a loaded config is immutable and cheap to copy
};

}  // namespace dyntex
