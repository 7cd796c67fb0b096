#pragma once
// Adobe Photoshop (PSD v1) writer: RGB, 8 bits per channel, one pixel layer per PsdLayer with
// PackBits (RLE) channel data, a PackBits composite, Unicode layer names ("luni").
// Written so that OpenImageIO reads the composite as subimage 0 and the layers as subimages
// 1..N (bottom to top), named in "oiio:subimagename", placed by spec.x / spec.y.
#include <cstdint>
#include <string>
#include <optional>
#include <utility>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex {

/// A layer's user mask (Photoshop's layer mask): 8-bit values over its own canvas rectangle,
/// `default_colour` outside it; the layer's alpha is scaled by it.
struct PsdMask {
    int x = 0, y = 0;                ///< px, canvas position of the rectangle's top-left corner
    int width = 0, height = 0;       ///< px (0 x 0: the default colour everywhere)
    std::vector<std::uint8_t> values;  ///< width*height, rows top first
    std::uint8_t default_colour = 0;   ///< 0 (hide) or 255 (show) outside the rectangle
    bool disabled = false;             ///< switched off (flags bit 1): not applied
    std::uint8_t density = 255;        ///< Photoshop's mask density (255 = the mask as it is)
    double feather_px = 0;             ///< Photoshop's mask feather (written; dyntex does not apply it)
};

struct PsdLayer {
    std::string name;                ///< UTF-8
    int x = 0;                       ///< px, canvas column of the layer's left edge (may be negative)
    int y = 0;                       ///< px, canvas row of the layer's top edge (y down)
    int width = 0;                   ///< px (0 with height 0 = empty layer)
    int height = 0;                  ///< px
    std::vector<std::uint8_t> rgba;  ///< width*height*4, 8-bit straight (unassociated) RGBA, rows top first
    bool visible = true;
    double opacity = 1.0;            ///< 0..1, layer opacity
    std::string blend = "norm";      ///< Photoshop's four-character blend key ("norm", "mul ", "scrn", "lddg", ...)
    bool clipped = false;            ///< a clipping mask onto the layer below
    std::optional<PsdMask> mask;     ///< a layer mask (channel -2), applied by flatten_layers too
    /// Further additional-layer-information blocks, written as given after 'luni': key (four
    /// characters) and data (padded to an even length).
    std::vector<std::pair<std::string, std::string>> extra_blocks;
};

struct PsdDocument {
    int width = 0;                        ///< px, canvas
    int height = 0;                       ///< px, canvas
    std::vector<PsdLayer> layers;         ///< bottom to top
    std::vector<std::uint8_t> composite;  ///< width*height*4 straight RGBA; empty = flatten_layers(doc)
};

/// A layer group is written as Photoshop stores it, bottom to top: psd_group_end(), the group's
/// layers, then psd_group(name) (its record: name, opacity, blend key, mask). Both are empty
/// layers with a section divider block ('lsct': type 3 the end marker, type 1 an open folder).
PsdLayer psd_group_end();
PsdLayer psd_group(const std::string& name, double opacity = 1.0, const std::string& blend = "pass");

/// The visible layers composed bottom to top with Photoshop's "normal" blend (in the stored,
/// encoded values, as Photoshop does; every layer, whatever its blend key), each through its
/// mask, straight 8-bit RGBA of canvas size. (Groups are not composited as groups: a test of a
/// faded group gives PsdDocument::composite itself.)
std::vector<std::uint8_t> flatten_layers(const PsdDocument& doc);

/// PackBits-compresses one row (the PSD / TIFF run-length scheme).
std::vector<std::uint8_t> packbits_encode(const std::uint8_t* data, std::size_t size);

/// Writes `doc` to `path` atomically (temporary file, then rename). Errors name the file and,
/// for a malformed layer, the layer.
Status write_psd(const std::string& path, const PsdDocument& doc);

}  // namespace dyntex
