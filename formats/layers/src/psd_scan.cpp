#include "psd_scan.hpp"

#include <algorithm>
#include <cmath>
#include <bit>
#include <cstdint>
#include <fstream>
#include <iterator>
#include <string_view>

namespace dyntex::detail {

namespace {

/// Big-endian reads with bounds: a read past the end sets `short_by` instead of failing loudly,
/// so the caller can say which section is cut off.
struct Cursor {
    const std::string& d;
    std::size_t pos = 0;
    bool past_end = false;

    bool need(std::size_t n) {
        if (pos + n > d.size()) past_end = true;
        return !past_end;
    }
    std::uint64_t be(int n) {
        if (!need(static_cast<std::size_t>(n))) return 0;
        std::uint64_t v = 0;
        for (int i = 0; i < n; ++i) v = (v << 8) | static_cast<unsigned char>(d[pos++]);
        return v;
    }
    std::uint32_t u8() { return static_cast<std::uint32_t>(be(1)); }
    std::uint32_t u16() { return static_cast<std::uint32_t>(be(2)); }
    std::uint32_t u32() { return static_cast<std::uint32_t>(be(4)); }
    std::int32_t i32() { return static_cast<std::int32_t>(u32()); }
    std::string chars(std::size_t n) {
        if (!need(n)) return {};
        std::string s = d.substr(pos, n);
        pos += n;
        return s;
    }
    void skip(std::uint64_t n) {
        if (n > d.size() - std::min(pos, d.size())) {
            past_end = true;
            pos = d.size();
        } else {
            pos += static_cast<std::size_t>(n);
        }
    }
};

bool has_8byte_length(const std::string& key) {
    for (const char* k : {"LMsk", "Lr16", "Lr32", "Layr", "Mt16", "Mt32", "Mtrn", "Alph", "FMsk", "lnk2", "FEid",
                          "FXid", "PxSD"})
        if (key == k) return true;
    return false;
}

Error truncated(const std::string& path, const std::string& section, std::size_t size) {
    return Error{path, section,
                 "the file is truncated (" + std::to_string(size) + " bytes): this section runs past its end"};
}

const char* compression_name(int c) {
    switch (c) {
        case 0: return "raw";
        case 1: return "RLE";
        case 2: return "ZIP";
        case 3: return "ZIP with prediction";
        default: return "unknown";
    }
}

/// The layer information structure from c.pos (count, records, channel image data), the
/// file's own or the one inside an 'Lr16'/'Lr32' block: `records` gets each layer's flags and,
/// per channel, its id, compression code and where its data lies in the file.
Status parse_layer_info(Cursor& c, bool psb, const std::string& path, std::vector<PsdLayerRecord>& records,
                        bool& records_ok) {
    const auto len = [&](bool wide) { return wide ? c.be(8) : c.be(4); };
    int count = static_cast<std::int16_t>(c.u16());
    if (count < 0) count = -count;  // first alpha channel holds the merged transparency
    records_ok = true;
    std::vector<std::vector<std::uint64_t>> all_len;
    for (int i = 0; i < count && !c.past_end; ++i) {
        PsdLayerRecord r;
        r.top = c.i32(), r.left = c.i32(), r.bottom = c.i32(), r.right = c.i32();
        const int nch = static_cast<int>(c.u16());
        std::vector<std::uint64_t> ch_len;
        for (int k = 0; k < nch && !c.past_end; ++k) {
            r.channel_id.push_back(static_cast<std::int16_t>(c.u16()));
            ch_len.push_back(len(psb));
        }
        if (c.chars(4) != "8BIM") records_ok = false;
        r.blend = c.chars(4);
        r.opacity = static_cast<int>(c.u8());
        r.clipped = c.u8() != 0;
        r.hidden = (c.u8() & 2u) != 0;
        c.u8();
        const std::uint32_t extra = c.u32();
        const std::size_t extra_end = c.pos + extra;
        const std::uint32_t mask_len = c.u32();
        const std::size_t mask_start = c.pos;
        if (mask_len >= 18) {
            // Layer mask data (Adobe's specification, in the order Photoshop writes it, as psd-tools
            // reads it): rectangle, default colour, flags; from 36 bytes on, the "real" user mask's
            // flags, default colour and rectangle (its pixels are channel -3, present when a vector
            // mask is too); then the parameters, when flags bit 4 says so.
            PsdUserMask& m = r.user_mask;
            m.present = true;
            m.top = c.i32(), m.left = c.i32(), m.bottom = c.i32(), m.right = c.i32();
            m.default_colour = static_cast<int>(c.u8());
            const std::uint32_t flags = c.u8();
            m.disabled = (flags & 2u) != 0;
            m.rendered = (flags & 8u) != 0;
            if (mask_len >= 36 && std::find(r.channel_id.begin(), r.channel_id.end(), -3) != r.channel_id.end()) {
                m.channel = -3;
                m.disabled = (c.u8() & 2u) != 0;
                m.default_colour = static_cast<int>(c.u8());
                m.top = c.i32(), m.left = c.i32(), m.bottom = c.i32(), m.right = c.i32();
            } else if (mask_len >= 36) {
                c.skip(18);
            }
            if ((flags & 16u) != 0 && c.pos < mask_start + mask_len) {
                const std::uint32_t params = c.u8();
                if (params & 1u) m.density = static_cast<int>(c.u8());
                if (params & 2u) m.feather_px = std::bit_cast<double>(c.be(8));
                if (params & 4u) m.vector_density = static_cast<int>(c.u8());
                if (params & 8u) m.vector_feather_px = std::bit_cast<double>(c.be(8));
            }
            if (std::find(r.channel_id.begin(), r.channel_id.end(), m.channel) == r.channel_id.end()) m.present = false;
        }
        c.pos = mask_start;
        c.skip(mask_len);
        c.skip(c.u32());  // blending ranges
        const std::uint32_t nlen = c.u8();
        r.name = c.chars(nlen);
        // Additional layer information: signature, key, length, data.
        c.pos = std::min(c.pos + ((4 - (1 + nlen) % 4) % 4), c.d.size());
        while (!c.past_end && c.pos + 12 <= extra_end) {
            const std::string sig = c.chars(4);
            if (sig != "8BIM" && sig != "8B64") break;
            const std::string key = c.chars(4);
            const std::uint64_t n = len(psb && has_8byte_length(key));
            const std::size_t data_start = c.pos;
            // The block's data, as far as the file holds it.
            const std::string_view block(c.d.data() + data_start,
                                         static_cast<std::size_t>(std::min<std::uint64_t>(n, c.d.size() - data_start)));
            if (key == "lsct" || key == "lsdk") r.section = static_cast<int>(c.u32());
            if (key == "vmsk" || key == "vsms") {
                r.has_vector_mask = true;
                r.vector_mask = std::string(block);
            }
            if (key == "SoCo" || key == "GdFl" || key == "PtFl" || key == "vscg") r.fill_content = true;
            if (key == "SoCo") {
                // Its descriptor's colour: items 'Rd  ', 'Grn ', 'Bl  ' of an 'RGBC' object, each
                // the key, the type 'doub' and a big-endian double.
                const char* const items[3] = {"Rd  doub", "Grn doub", "Bl  doub"};
                r.solid_rgb = block.find("RGBC") != std::string_view::npos;
                for (int k = 0; k < 3 && r.solid_rgb; ++k) {
                    const std::size_t at = block.find(items[k]);
                    if (at == std::string_view::npos || at + 16 > block.size()) { r.solid_rgb = false; break; }
                    Cursor value{c.d, data_start + at + 8};
                    const double v = std::bit_cast<double>(value.be(8));
                    r.solid_rgb = std::isfinite(v);
                    r.fill_rgb[k] = std::clamp(v, 0.0, 255.0);
                }
            }
            if (key == "iOpa") r.fill_opacity = static_cast<int>(c.u8());
            if (key == "lfx2" || key == "lmfx" || key == "lrFX") {
                // An effects descriptor says whether the style is on: its 'masterFXSwitch' item, a
                // boolean (the item's key, its type 'bool', then one byte). Absent: on.
                const std::size_t at = block.find("masterFXSwitchbool");
                r.has_effects = r.has_effects || at == std::string_view::npos || at + 18 >= block.size() || block[at + 18] != 0;
            }
            if (key == "luni") {  // Unicode name: UTF-16BE code units -> UTF-8
                const std::uint32_t units = c.u32();
                std::string utf8;
                for (std::uint32_t u = 0; u < units && !c.past_end; ++u) {
                    std::uint32_t cp = c.u16();
                    if (cp >= 0xD800 && cp < 0xDC00 && u + 1 < units) {
                        cp = 0x10000 + ((cp - 0xD800) << 10) + (c.u16() - 0xDC00);
                        ++u;
                    }
                    if (cp == 0) continue;
                    if (cp < 0x80) utf8 += static_cast<char>(cp);
                    else if (cp < 0x800) utf8 += static_cast<char>(0xC0 | (cp >> 6)), utf8 += static_cast<char>(0x80 | (cp & 0x3F));
                    else if (cp < 0x10000)
                        utf8 += static_cast<char>(0xE0 | (cp >> 12)), utf8 += static_cast<char>(0x80 | ((cp >> 6) & 0x3F)),
                            utf8 += static_cast<char>(0x80 | (cp & 0x3F));
                    else
                        utf8 += static_cast<char>(0xF0 | (cp >> 18)), utf8 += static_cast<char>(0x80 | ((cp >> 12) & 0x3F)),
                            utf8 += static_cast<char>(0x80 | ((cp >> 6) & 0x3F)), utf8 += static_cast<char>(0x80 | (cp & 0x3F));
                }
                if (!utf8.empty()) r.name = utf8, r.unicode_name = true;
            }
            c.pos = data_start;
            c.skip(n);
        }
        if (extra_end > c.d.size()) c.past_end = true;
        else c.pos = extra_end;
        r.compression.assign(ch_len.size(), 0);
        r.channel_data.assign(ch_len.size(), 0);
        r.channel_bytes.assign(ch_len.size(), 0);
        all_len.push_back(std::move(ch_len));
        records.push_back(std::move(r));
    }
    if (c.past_end) return truncated(path, "layer records", c.d.size());
    // Channel image data, record by record, channel by channel: compression code + data.
    for (std::size_t i = 0; i < records.size(); ++i) {
        auto& r = records[i];
        // Rectangles past Photoshop's limits (300,000 px a side) are damage; caught here, before a
        // decoder (OpenImageIO's spins on a mask like that) tries to use them.
        const auto bad_rect = [](std::int64_t top, std::int64_t left, std::int64_t bottom, std::int64_t right) {
            return right < left || bottom < top || right - left > 300000 || bottom - top > 300000;
        };
        if (bad_rect(r.top, r.left, r.bottom, r.right))
            return Error{path, "layer '" + r.name + "'", "its bounds are not a rectangle within Photoshop's limits (damaged file?)"};
        if (r.user_mask.present && bad_rect(r.user_mask.top, r.user_mask.left, r.user_mask.bottom, r.user_mask.right))
            return Error{path, "layer '" + r.name + "'",
                         "its layer mask's bounds are not a rectangle within Photoshop's limits (damaged file?)"};
        for (std::size_t k = 0; k < r.compression.size(); ++k) {
            const std::uint64_t n = all_len[i][k];
            if (n < 2) {
                c.skip(n);
                continue;
            }
            r.compression[k] = static_cast<int>(c.u16());
            r.channel_data[k] = c.pos;
            r.channel_bytes[k] = n - 2;
            c.skip(n - 2);
            if (c.past_end) return truncated(path, "layer '" + r.name + "' channel data", c.d.size());
            if (r.compression[k] > 3)
                return Error{path, "layer '" + r.name + "'",
                             "unknown channel compression " + std::to_string(r.compression[k])};
        }
    }
    return {};
}

}  // namespace

std::string psd_mode_name(int mode) {
    switch (mode) {
        case 0: return "bitmap";
        case 1: return "grayscale";
        case 2: return "indexed";
        case 3: return "RGB";
        case 4: return "CMYK";
        case 7: return "multichannel";
        case 8: return "duotone";
        case 9: return "Lab";
        default: return "unknown (" + std::to_string(mode) + ")";
    }
}

Result<PsdScan> scan_psd(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) return Error{path, "", "cannot open the file"};
    const std::string d((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    Cursor c{d};
    PsdScan s;
    if (d.size() < 4 || d.compare(0, 4, "8BPS") != 0)
        return Error{path, "", "not a Photoshop file (it does not start with the PSD signature '8BPS')"};
    if (d.size() < 26) return truncated(path, "header", d.size());
    c.skip(4);
    s.version = static_cast<int>(c.u16());
    if (s.version != 1 && s.version != 2)
        return Error{path, "header", "unknown PSD version " + std::to_string(s.version) + " (1 = PSD, 2 = PSB)"};
    c.skip(6);
    s.channels = static_cast<int>(c.u16());
    s.height = static_cast<int>(c.u32());
    s.width = static_cast<int>(c.u32());
    s.depth = static_cast<int>(c.u16());
    s.mode = static_cast<int>(c.u16());
    const bool psb = s.version == 2;
    const auto len = [&](bool wide) { return wide ? c.be(8) : c.be(4); };

    c.skip(c.u32());  // colour mode data
    if (c.past_end) return truncated(path, "colour mode data", d.size());
    // Image resources: only 1057 (version info) matters here. Its hasRealMergedData byte is 0
    // when the file was saved without Maximize Compatibility: the flattened picture is a blank.
    {
        const std::uint32_t res_len = c.u32();
        const std::size_t res_start = c.pos, res_end = c.pos + res_len;
        while (!c.past_end && c.pos + 12 <= res_end && c.chars(4) == "8BIM") {
            const std::uint32_t id = c.u16();
            const std::uint32_t nlen = c.u8();
            c.skip(nlen + ((nlen + 1) % 2));  // Pascal name, padded to even
            const std::uint32_t n = c.u32();
            const std::size_t data_start = c.pos;
            if (id == 1057 && n >= 5) {
                c.u32();  // version
                s.has_real_merged_data = c.u8() != 0;
            }
            c.pos = data_start;
            c.skip(n + (n % 2));
        }
        c.pos = res_start;
        c.skip(res_len);
    }
    if (c.past_end) return truncated(path, "image resources", d.size());

    const std::uint64_t lm_len = len(psb);
    const std::size_t lm_end = c.pos + static_cast<std::size_t>(std::min<std::uint64_t>(lm_len, d.size()));
    if (c.past_end || c.pos + lm_len > d.size()) return truncated(path, "layer and mask information", d.size());
    if (lm_len > 0) {
        const std::uint64_t li_len = len(psb);
        const std::size_t li_end = c.pos + static_cast<std::size_t>(li_len);
        if (c.past_end || li_end > lm_end) return truncated(path, "layer information", d.size());
        if (li_len > 0) {
            if (Status st = parse_layer_info(c, psb, path, s.records, s.records_ok); !st) return st.error();
            if (c.pos > li_end) return truncated(path, "layer channel data", d.size());
            c.pos = li_end;
        }
        // Global layer mask information, then tagged blocks: a 16- or 32-bit file keeps its layers
        // in an 'Lr16' / 'Lr32' block here (its own layer information structure).
        c.pos = std::max(c.pos, li_end);
        if (c.pos + 4 <= lm_end) c.skip(c.u32());
        while (c.pos + 12 <= lm_end && !c.past_end) {
            const std::string sig = c.chars(4);
            if (sig != "8BIM" && sig != "8B64") break;
            const std::string key = c.chars(4);
            const std::uint64_t n = len(psb && has_8byte_length(key));
            const std::size_t start = c.pos;
            if (c.past_end || start + n > lm_end) break;
            if (key == "Lr16" || key == "Lr32") {
                s.deep_layer_block = true;
                s.deep_depth = key == "Lr16" ? 16 : 32;
                if (Status st = parse_layer_info(c, psb, path, s.deep_records, s.deep_records_ok); !st) return st.error();
                if (c.pos > start + n) return truncated(path, key + " layer data", d.size());
            }
            c.pos = start + static_cast<std::size_t>(n);
            // Blocks are padded to a multiple of 4 bytes (in practice; the specification says 2).
            while (c.pos < lm_end && c.pos + 4 <= d.size() && d.compare(c.pos, 4, "8BIM") != 0 && d.compare(c.pos, 4, "8B64") != 0 &&
                   c.pos < start + n + 3)
                ++c.pos;
        }
        if (!s.deep_layer_block && (d.find("8BIMLr16") != std::string::npos || d.find("8BIMLr32") != std::string::npos ||
                                    d.find("8B64Lr16") != std::string::npos || d.find("8B64Lr32") != std::string::npos))
            s.deep_layer_block = true;  // a block this pass could not reach: refused as before
        c.pos = lm_end;
    }
    // Composite image data.
    s.composite_compression = static_cast<int>(c.u16());
    if (c.past_end) return truncated(path, "composite image data", d.size());
    const std::uint64_t rows = static_cast<std::uint64_t>(s.channels) * static_cast<std::uint64_t>(s.height);
    if (s.composite_compression == 0) {
        const std::uint64_t row_bytes = s.depth == 1 ? (static_cast<std::uint64_t>(s.width) + 7) / 8
                                                     : static_cast<std::uint64_t>(s.width) * static_cast<std::uint64_t>(s.depth / 8);
        c.skip(rows * row_bytes);
    } else if (s.composite_compression == 1) {
        std::uint64_t total = 0;
        for (std::uint64_t i = 0; i < rows && !c.past_end; ++i) total += psb ? c.u32() : c.u16();
        c.skip(total);
    } else if (s.composite_compression > 3) {
        return Error{path, "composite image", "unknown compression " + std::to_string(s.composite_compression)};
    }
    if (c.past_end) return truncated(path, "composite image data", d.size());
    return s;
}

std::string psd_compression_name(int c) { return compression_name(c); }

}  // namespace dyntex::detail
