#include "psd_deep.hpp"

#include <zlib.h>

#include <algorithm>
#include <bit>
#include <cstdint>
#include <fstream>

namespace dyntex::detail {

namespace {

/// A channel's rows of `row` bytes each, `h` rows, undone from its coding: raw, RLE (per-row
/// byte counts, then PackBits), or zlib (ZIP, and ZIP with prediction before its differences are
/// undone). False when the data do not hold that many bytes.
bool unpack_rows(const unsigned char* p, std::size_t n, int code, std::size_t row, int h, bool psb,
                 std::vector<unsigned char>& bytes) {
    const std::size_t size = row * static_cast<std::size_t>(h);
    bytes.clear();
    if (code == 0) {
        if (n < size) return false;
        bytes.assign(p, p + size);
        return true;
    }
    if (code == 1) {
        const std::size_t cb = psb ? 4 : 2, count_bytes = cb * static_cast<std::size_t>(h);
        if (n < count_bytes) return false;
        std::size_t at = count_bytes;
        if (size / 128 > n + 1) return false;  // PackBits expands two bytes to 128 at the most
        bytes.reserve(size);
        for (int y = 0; y < h; ++y) {
            std::size_t len = 0;
            for (std::size_t k = 0; k < cb; ++k) len = (len << 8) | p[static_cast<std::size_t>(y) * cb + k];
            const std::size_t end = at + len, row_start = bytes.size();
            if (end > n) return false;
            while (at < end) {
                const auto c = static_cast<std::int8_t>(p[at++]);
                if (c >= 0) {  // c + 1 literal bytes
                    const std::size_t m = static_cast<std::size_t>(c) + 1;
                    if (at + m > end) return false;
                    bytes.insert(bytes.end(), p + at, p + at + m);
                    at += m;
                } else if (c != -128) {  // the next byte 1 - c times
                    if (at >= end) return false;
                    bytes.insert(bytes.end(), static_cast<std::size_t>(1 - c), p[at++]);
                }
            }
            if (bytes.size() - row_start != row) return false;
        }
        return true;
    }
    if (code == 2 || code == 3) {
        // Deflate cannot expand data more than ~1032 times: a size beyond that is a damaged
        // record, refused before it is allocated.
        if (size / 1032 > n + 1) return false;
        bytes.resize(size);
        uLongf got = static_cast<uLongf>(size);
        return size == 0 || (uncompress(bytes.data(), &got, p, static_cast<uLong>(n)) == Z_OK && got == size);
    }
    return false;
}

/// Channel k of record r: its bytes (after the compression code), where scan_psd found them in
/// the file. False when they lie past the file's end or cannot be read.
bool read_channel_bytes(std::ifstream& f, std::uint64_t file_size, const PsdLayerRecord& r, std::size_t k,
                        std::vector<unsigned char>& bytes) {
    const std::uint64_t at = r.channel_data[k], n = r.channel_bytes[k];
    if (at + n > file_size) return false;
    bytes.resize(static_cast<std::size_t>(n));
    f.seekg(static_cast<std::streamoff>(at));
    return static_cast<bool>(f.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(n)));
}

}  // namespace

bool decode_psd_channel16(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                          std::vector<std::uint16_t>& out) {
    std::vector<unsigned char> bytes;
    if (!unpack_rows(p, n, code, static_cast<std::size_t>(w) * 2, h, psb, bytes)) return false;
    out.resize(static_cast<std::size_t>(w) * static_cast<std::size_t>(h));
    for (std::size_t i = 0; i < out.size(); ++i)
        out[i] = static_cast<std::uint16_t>((bytes[2 * i] << 8) | bytes[2 * i + 1]);
    if (code == 3)  // each sample is the difference from the one before it in the row, modulo 2^16
        for (int y = 0; y < h; ++y) {
            std::uint16_t* r = &out[static_cast<std::size_t>(y) * static_cast<std::size_t>(w)];
            for (int x = 1; x < w; ++x) r[x] = static_cast<std::uint16_t>(r[x] + r[x - 1]);
        }
    return true;
}

bool decode_psd_channel8(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                         std::vector<std::uint8_t>& out) {
    if (!unpack_rows(p, n, code, static_cast<std::size_t>(w), h, psb, out)) return false;
    if (code == 3)
        for (int y = 0; y < h; ++y) {
            std::uint8_t* r = &out[static_cast<std::size_t>(y) * static_cast<std::size_t>(w)];
            for (int x = 1; x < w; ++x) r[x] = static_cast<std::uint8_t>(r[x] + r[x - 1]);
        }
    return true;
}

bool decode_psd_channel32(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb,
                          std::vector<float>& out) {
    std::vector<unsigned char> bytes;
    const auto W = static_cast<std::size_t>(w);
    if (!unpack_rows(p, n, code, W * 4, h, psb, bytes)) return false;
    out.resize(W * static_cast<std::size_t>(h));
    for (int y = 0; y < h; ++y) {
        unsigned char* r = &bytes[static_cast<std::size_t>(y) * W * 4];
        for (std::size_t x = 0; x < W; ++x) {
            std::uint32_t v = 0;
            if (code == 3) {
                // A row is stored as its samples' first bytes, then their second, third and
                // fourth bytes, each byte a difference from the one before it (modulo 256).
                if (x == 0)
                    for (std::size_t i = 1; i < W * 4; ++i) r[i] = static_cast<unsigned char>(r[i] + r[i - 1]);
                v = static_cast<std::uint32_t>(r[x]) << 24 | static_cast<std::uint32_t>(r[W + x]) << 16 |
                    static_cast<std::uint32_t>(r[2 * W + x]) << 8 | r[3 * W + x];
            } else {
                const unsigned char* q = r + 4 * x;
                v = static_cast<std::uint32_t>(q[0]) << 24 | static_cast<std::uint32_t>(q[1]) << 16 |
                    static_cast<std::uint32_t>(q[2]) << 8 | q[3];
            }
            out[static_cast<std::size_t>(y) * W + x] = std::bit_cast<float>(v);
        }
    }
    return true;
}

namespace {

/// A channel's w x h samples of `depth` bits as values: 8- and 16-bit integers scaled to 0..1,
/// 32-bit floats as they are. False when the data do not decode (or the depth is not one of those).
bool decode_channel_values(const unsigned char* p, std::size_t n, int code, int w, int h, bool psb, int depth,
                           std::vector<float>& out) {
    // Integer samples (of zero's type), decoded by `decode`, over `full` (their largest value).
    const auto scaled = [&](auto decode, auto zero, float full) {
        std::vector<decltype(zero)> v;
        if (!decode(p, n, code, w, h, psb, v)) return false;
        out.resize(v.size());
        for (std::size_t i = 0; i < v.size(); ++i) out[i] = static_cast<float>(v[i]) / full;
        return true;
    };
    if (depth == 8) return scaled(decode_psd_channel8, std::uint8_t{0}, 255.0f);
    if (depth == 16) return scaled(decode_psd_channel16, std::uint16_t{0}, 65535.0f);
    if (depth == 32) return decode_psd_channel32(p, n, code, w, h, psb, out);
    return false;
}

}  // namespace

Result<std::vector<float>> decode_psd_user_mask(const std::string& path, const PsdScan& scan, const PsdLayerRecord& r,
                                                int depth) {
    const PsdUserMask& m = r.user_mask;
    const std::string where = "layer '" + r.name + "'";
    const int w = m.right - m.left, h = m.bottom - m.top;
    std::vector<float> out;
    if (w <= 0 || h <= 0) return out;
    if (w > 300000 || h > 300000 || static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) > (1ull << 31))
        return Error{path, where, "its layer mask's bounds are past Photoshop's limits (damaged file?)"};
    const auto k = static_cast<std::size_t>(
        std::find(r.channel_id.begin(), r.channel_id.end(), m.channel) - r.channel_id.begin());
    if (k >= r.channel_id.size()) return Error{path, where, "its layer mask has no channel data"};
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    if (!f) return Error{path, "", "cannot open the file"};
    const auto file_size = static_cast<std::uint64_t>(f.tellg());
    std::vector<unsigned char> bytes;
    bool ok = read_channel_bytes(f, file_size, r, k, bytes);
    const int code = r.compression[k];
    ok = ok && decode_channel_values(bytes.data(), bytes.size(), code, w, h, scan.version == 2, depth, out);
    if (!ok)
        return Error{path, where,
                     "its layer mask (channel " + std::to_string(m.channel) + ", " + psd_compression_name(code) +
                         ") does not decode to its " + std::to_string(w) + "x" + std::to_string(h) + " px (damaged file?)"};
    return out;
}

Result<std::vector<RawSubimage>> decode_psd_layers(const std::string& path, const PsdScan& scan,
                                                   const std::vector<PsdLayerRecord>& records, int depth) {
    if (depth != 8 && depth != 16 && depth != 32) return Error{path, "", std::to_string(depth) + "-bit layer data"};
    const bool f32 = depth == 32;
    // Only the channels' own bytes are read (scan_psd found where they lie), not the file again.
    std::ifstream f(path, std::ios::binary | std::ios::ate);
    if (!f) return Error{path, "", "cannot open the file"};
    const auto file_size = static_cast<std::uint64_t>(f.tellg());
    std::vector<unsigned char> bytes;
    const bool grey = scan.mode == 1;
    std::vector<RawSubimage> out;
    for (const PsdLayerRecord& r : records) {
        RawSubimage s;
        s.name = r.name;
        s.x = r.left;
        s.y = r.top;
        s.full_width = scan.width;
        s.full_height = scan.height;
        const int w = r.right - r.left, h = r.bottom - r.top;
        // Group markers and layers without pixels (adjustments) stay zero-sized, as OIIO gives
        // them; a fill layer's stored rendering is kept, as OIIO keeps it in 8-bit files.
        if (w <= 0 || h <= 0 || r.section != 0) {
            out.push_back(std::move(s));
            continue;
        }
        // Photoshop's limit is 300,000 px a side (PSB); a record past it is damaged.
        if (w > 300000 || h > 300000 || static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) > (1ull << 31))
            return Error{path, "layer '" + r.name + "'",
                         "its bounds (" + std::to_string(w) + "x" + std::to_string(h) + " px) are past Photoshop's limits (damaged file?)"};
        s.width = w;
        s.height = h;
        // Colour channels 0..2 (grey: 0) and transparency -1; masks (-2, -3) have rects of their own.
        std::vector<float> planes[4];
        bool have[4] = {false, false, false, false};
        for (std::size_t k = 0; k < r.channel_id.size(); ++k) {
            const int id = r.channel_id[k];
            const int slot = id == -1 ? 3 : (id >= 0 && id < (grey ? 1 : 3) ? id : -1);
            if (slot < 0) continue;
            const bool ok = read_channel_bytes(f, file_size, r, k, bytes) &&
                            decode_channel_values(bytes.data(), bytes.size(), r.compression[k], w, h, scan.version == 2,
                                                  depth, planes[slot]);
            if (!ok)
                return Error{path, "layer '" + r.name + "'",
                             "channel " + std::to_string(id) + " (" + psd_compression_name(r.compression[k]) +
                                 ") does not decode to the layer's " + std::to_string(w) + "x" + std::to_string(h) + " " +
                                 std::to_string(depth) + "-bit samples (damaged file?)"};
            have[slot] = true;
        }
        if (grey) have[1] = have[2] = have[0], planes[1] = planes[2] = planes[0];
        if (!have[0] || !have[1] || !have[2])
            return Error{path, "layer '" + r.name + "'", "a colour channel is missing from its layer data"};
        const int nch = have[3] ? 4 : 3;
        s.float_data = f32;  // Photoshop's 32-bit mode is linear light
        s.channels = {"R", "G", "B"};
        if (have[3]) s.channels.push_back("A");
        const std::size_t npx = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
        s.f32.resize(npx * static_cast<std::size_t>(nch));
        for (std::size_t i = 0; i < npx; ++i)
            for (int c = 0; c < nch; ++c) s.f32[i * static_cast<std::size_t>(nch) + static_cast<std::size_t>(c)] = planes[c][i];
        out.push_back(std::move(s));
    }
    return out;
}

}  // namespace dyntex::detail
