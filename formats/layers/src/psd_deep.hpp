#pragma once
// PSD layers that OpenImageIO 2.4 does not read: a 16- or 32-bit file's (they live in the 'Lr16' /
// 'Lr32' block, which that reader skips), and an 8-bit grayscale file's (it gives their alpha as
// zero). psd_scan finds the block's layer
// records and where each channel's data lies; this decodes the channels (raw, RLE, ZIP, ZIP with
// prediction, per the Adobe Photoshop File Formats Specification; zlib inflates) into the same
// RawSubimage form the OIIO reader gives, so read_psd treats both alike.
#include <cstdint>
#include <string>
#include <vector>

#include "bounded_read.hpp"
#include "psd_scan.hpp"

namespace dyntex::detail {

/// One channel's w x h 16-bit samples from its `n` bytes of data (after the compression code):
/// `code` 0 raw, 1 RLE (per-row byte counts, 2 bytes each, 4 in a PSB; then PackBits rows), 2 ZIP,
/// 3 ZIP with prediction (each row's samples are differences from the one before, modulo 2^16);
/// samples are big-endian. False when the data do not hold what the size says.
bool decode_psd_channel16(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                          std::vector<std::uint16_t>& out);

/// The same for 32-bit float samples: raw and RLE big-endian floats; ZIP with prediction stores
/// each row as its samples' first bytes, then their second, third and fourth bytes, each byte a
/// difference from the one before it in the row (modulo 256).
bool decode_psd_channel32(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                          std::vector<float>& out);

/// The same for 8-bit samples (ZIP with prediction: each byte a difference from the one before
/// it in the row, modulo 256).
bool decode_psd_channel8(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                         std::vector<std::uint8_t>& out);

/// Layer record r's user mask (r.user_mask, which must be present) as 0..1 values over its
/// rectangle, row by row, from its channel's bytes in the file: `depth` 8-, 16- or 32-bit samples
/// (the depth of the layer block the record came from). Errors name the file and the layer.
Result<std::vector<float>> decode_psd_user_mask(const std::string& path, const PsdScan& scan, const PsdLayerRecord& r,
                                                int depth);

/// One RawSubimage per layer record (scan.records for 8-bit samples, scan.deep_records with
/// scan.deep_depth for 16 and 32), bottom -> top: a zero-sized one for group markers and layers
/// without pixels, else straight RGB(A): 8- or 16-bit integer art in 0..1 (not float data), or
/// 32-bit floats (float data: Photoshop's 32-bit mode is linear); channels "R", "G", "B" and "A"
/// when the layer has transparency; grey files give R = G = B. Errors name the file, the layer
/// and the channel.
Result<std::vector<RawSubimage>> decode_psd_layers(const std::string& path, const PsdScan& scan,
                                                   const std::vector<PsdLayerRecord>& records, int depth);

}  // namespace dyntex::detail
