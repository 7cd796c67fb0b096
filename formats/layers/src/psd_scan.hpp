#pragma once
// A structural pass over a PSD (Adobe Photoshop File Formats Specification): header, section
// lengths, layer records and compression codes. It tells what OpenImageIO 2.4 does not expose
// (visibility, opacity, blend mode, group dividers) and catches truncated files, unsupported
// colour modes and compressions before any decoder runs. No pixels are decoded here (the layers
// OpenImageIO does not read, and the masks, are decoded from what this finds in psd_deep.cpp).
#include <cstdint>
#include <string>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex::detail {

/// A layer's user mask, from its layer record's mask data: a grey picture over its own canvas
/// rectangle (channel -2, or -3, the "real" user mask, when a vector mask is present too) that
/// scales the layer's alpha, and `default_colour` (0 or 255) everywhere outside the rectangle.
struct PsdUserMask {
    bool present = false;
    int channel = -2;            ///< the channel id holding its pixels
    int top = 0, left = 0, bottom = 0, right = 0;  ///< canvas px
    int default_colour = 255;
    bool disabled = false;       ///< flags bit 1: the mask is switched off
    int density = 255;           ///< 0..255; parameters applied (flags bit 4)
    double feather_px = 0;       ///< not applied by dyntex (a note says so)
    /// flags bit 3: the mask "came from rendering other data" (Photoshop's own rasterisation of
    /// the vector mask), so the vector mask is not drawn over it again
    bool rendered = false;
    int vector_density = 255;        ///< the vector mask's density (parameters bit 2)
    double vector_feather_px = 0;    ///< the vector mask's feather (bit 3), not applied (a note says so)
};

struct PsdLayerRecord {
    std::string name;           ///< 'luni' Unicode name as UTF-8, else the Pascal name (legacy encoding)
    bool unicode_name = false;  ///< name came from 'luni'
    int top = 0, left = 0, bottom = 0, right = 0;
    int opacity = 255;          ///< 0..255
    int fill_opacity = 255;     ///< 0..255, 'iOpa': scales the layer's own pixels (not its effects)
    /// A layer style ('lfx2', 'lmfx' or the older 'lrFX': shadows, strokes, glows ...) that is
    /// switched on: Photoshop draws it around the pixels, dyntex does not.
    bool has_effects = false;
    bool hidden = false;        ///< flags bit 1
    std::string blend;          ///< four-character blend key ("norm", "mul ", "pass", ...)
    int section = 0;            ///< 'lsct' divider type: 0 layer, 1/2 group (open/closed), 3 group end marker
    PsdUserMask user_mask;      ///< applied by read_psd (OIIO ignores masks)
    bool has_vector_mask = false;  ///< 'vmsk'/'vsms': a path; a shape layer's pixels already hold it
    std::string vector_mask;       ///< that block's data (parse_psd_vector_mask() reads it)
    bool fill_content = false;     ///< 'SoCo', 'GdFl', 'PtFl' or 'vscg': a fill or shape layer, stored rendered
    /// A solid colour fill's ('SoCo') colour when its descriptor gives RGB ('RGBC': 0..255, in
    /// the document's encoding): a shape or fill layer saved without pixels is drawn from it.
    bool solid_rgb = false;
    double fill_rgb[3] = {0, 0, 0};
    bool clipped = false;       ///< clipping mask onto the layer below
    std::vector<int> compression;  ///< per channel: 0 raw, 1 RLE, 2 ZIP, 3 ZIP with prediction
    std::vector<int> channel_id;   ///< per channel: 0, 1, 2 colour, -1 transparency, -2/-3 masks
    std::vector<std::uint64_t> channel_data;   ///< per channel: file offset of its data (after the code)
    std::vector<std::uint64_t> channel_bytes;  ///< per channel: its data's length
};

struct PsdScan {
    int version = 1;  ///< 1 PSD, 2 PSB
    int channels = 0, width = 0, height = 0, depth = 0, mode = 0;
    bool records_ok = false;      ///< layer records parsed
    std::vector<PsdLayerRecord> records;  ///< bottom -> top, as in the file
    bool deep_layer_block = false;        ///< 'Lr16'/'Lr32' layers (16/32-bit files)
    int deep_depth = 0;                   ///< 16 or 32: which block deep_records came from
    bool deep_records_ok = false;
    std::vector<PsdLayerRecord> deep_records;  ///< that block's layers, bottom -> top
    int composite_compression = 0;
    bool has_real_merged_data = true;     ///< image resource 1057: false = no real flattened picture
};

/// "raw", "RLE", "ZIP", "ZIP with prediction".
std::string psd_compression_name(int c);

/// Colour mode name of the header's mode number.
std::string psd_mode_name(int mode);

/// Fails with a clear message on: not a PSD, unknown version, truncated sections or channel
/// data, compression codes outside 0..3.
Result<PsdScan> scan_psd(const std::string& path);

}  // namespace dyntex::detail
