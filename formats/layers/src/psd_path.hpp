#pragma once
// A PSD layer's vector mask ('vmsk' / 'vsms' block: Adobe Photoshop File Formats Specification,
// "Vector mask setting" and "Path resource format"), parsed from the block's bytes and
// rasterised to coverage: the area of the path inside each pixel, exactly (no samples), filled
// by the even-odd rule, subpath components combined by their shape operations as Photoshop
// does (psd-tools reads the same undocumented operation field).
#include <cstdint>
#include <string>
#include <vector>

#include "dyntex/core/status.hpp"

namespace dyntex::detail {

struct PsdKnot {
    // (x, y) as fractions of the document's width and height (the file stores y first, 8.24
    // fixed point): the control point before the anchor, the anchor, the one after.
    double pre_x = 0, pre_y = 0, x = 0, y = 0, post_x = 0, post_y = 0;
};

struct PsdSubpath {
    bool closed = true;
    /// How this component combines with what the ones before it made: 0 exclude (xor),
    /// 1 combine (union), 2 subtract, 3 intersect; -1: part of the previous component (one
    /// even-odd fill with it).
    int operation = 1;
    std::vector<PsdKnot> knots;
};

struct PsdVectorMask {
    bool invert = false;    ///< flags bit 0
    bool disabled = false;  ///< flags bit 2: switched off
    bool fill_all = false;  ///< initial fill rule record 1: no path shows everything
    std::vector<PsdSubpath> paths;
};

/// The block's data (version 3, flags, 26-byte path records). An error's message says what is
/// wrong with the block in a few words ("version 2, where 3 is expected"); the caller names the
/// file and layer.
Result<PsdVectorMask> parse_psd_vector_mask(const std::string& block);

/// Coverage in 0..1 of the pixels [x0, x0 + w) x [y0, y0 + h) of a doc_w x doc_h canvas, rows top
/// first; inversion is applied, `disabled` is not looked at (the caller decides).
std::vector<float> psd_vector_mask_coverage(const PsdVectorMask& mask, int doc_w, int doc_h, int x0, int y0, int w,
                                            int h);

}  // namespace dyntex::detail
