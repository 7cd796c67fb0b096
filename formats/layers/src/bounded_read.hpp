#pragma once
// Reading every subimage of an image file through OpenImageIO in a forked child process with a
// deadline. OIIO 2.4 can spin forever on some PSDs (through the ImageCache) or crash on damaged
// files; the child is killed at the deadline and the parent only ever sees bytes on a pipe.
// OpenEXR files are the exception: they are decoded in-process (OpenEXR's global thread pool does
// not survive fork), unbounded but by a library that does not spin on them.
#include <string>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex::detail {

struct RawSubimage {
    std::string name;                     ///< oiio:subimagename ("" if none)
    int x = 0, y = 0, width = 0, height = 0;
    int full_width = 0, full_height = 0;  ///< display window size
    std::vector<std::string> channels;    ///< channel names
    bool is_uint8 = false;                ///< u8 holds the pixels, else f32
    bool float_data = false;              ///< the file stores floats (half/float): scene-linear by convention
    std::vector<unsigned char> u8;
    std::vector<float> f32;
    std::string colorspace;               ///< oiio:ColorSpace or a "colorspace" attribute
    std::vector<unsigned char> icc;       ///< an embedded ICC profile's bytes ("ICCProfile"), or empty
    std::string icc_name;                 ///< its description where OIIO gives one, or ""
};

struct RawImageFile {
    std::string format;  ///< OIIO format name ("psd", "png", "openexr", ...)
    std::vector<RawSubimage> subimages;
};

enum class ReadPath { ImageInput, ImageCache };

/// All subimages (or only the first if `first_only`), pixels in the file's order. Alpha stays
/// unassociated where the format stores it so (PSD, PNG: the "oiio:UnassociatedAlpha" hint).
Result<RawImageFile> read_image_file_bounded(const std::string& path, double timeout_s, bool first_only,
                                             ReadPath how = ReadPath::ImageInput);

}  // namespace dyntex::detail
