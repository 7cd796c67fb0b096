#include "dyntex/formats/psd_writer.hpp"

#include <algorithm>
#include <bit>
#include <cmath>

#include "dyntex/formats/atomic_file.hpp"

namespace dyntex {
namespace {

// Big-endian byte sink (every PSD number is big-endian).
struct Sink {
    std::string bytes;
    void u8(unsigned v) { bytes.push_back(static_cast<char>(v & 0xFFu)); }
    void u16(unsigned v) { u8(v >> 8); u8(v); }
    void u32(std::uint32_t v) { u16(v >> 16); u16(v & 0xFFFFu); }
    void i32(std::int32_t v) { u32(static_cast<std::uint32_t>(v)); }
    void raw(const void* p, std::size_t n) { bytes.append(static_cast<const char*>(p), n); }
    void tag(const char* four) { raw(four, 4); }
    void pad_to(std::size_t multiple, std::size_t from) {
        while ((bytes.size() - from) % multiple != 0) u8(0);
    }
    /// Reserves a 32-bit length field; returns its offset for patch().
    std::size_t reserve32() { const std::size_t at = bytes.size(); u32(0); return at; }
    void patch32(std::size_t at, std::uint32_t v) {
        for (int i = 0; i < 4; ++i) bytes[at + static_cast<std::size_t>(i)] = static_cast<char>((v >> (24 - 8 * i)) & 0xFFu);
    }
};

// UTF-8 -> UTF-16 code units (invalid bytes become U+FFFD).
std::vector<std::uint16_t> utf16_from_utf8(const std::string& s) {
    std::vector<std::uint16_t> out;
    std::size_t i = 0;
    while (i < s.size()) {
        const auto c = static_cast<unsigned char>(s[i]);
        std::uint32_t cp = 0xFFFD;
        std::size_t n = 1;
        if (c < 0x80) cp = c;
        else if ((c >> 5) == 0x6) { cp = c & 0x1Fu; n = 2; }
        else if ((c >> 4) == 0xE) { cp = c & 0x0Fu; n = 3; }
        else if ((c >> 3) == 0x1E) { cp = c & 0x07u; n = 4; }
        if (n > 1) {
            if (i + n > s.size()) { cp = 0xFFFD; n = 1; }
            else for (std::size_t k = 1; k < n; ++k) cp = (cp << 6) | (static_cast<unsigned char>(s[i + k]) & 0x3Fu);
        }
        i += n;
        if (cp >= 0x10000) {
            cp -= 0x10000;
            out.push_back(static_cast<std::uint16_t>(0xD800 + (cp >> 10)));
            out.push_back(static_cast<std::uint16_t>(0xDC00 + (cp & 0x3FFu)));
        } else {
            out.push_back(static_cast<std::uint16_t>(cp));
        }
    }
    return out;
}

// One planar channel, PackBits per row: the row byte counts (u16 each) and the packed rows.
struct PackedChannel {
    std::vector<std::uint16_t> row_lengths;
    std::string data;
};

PackedChannel pack_channel(const std::uint8_t* rgba, int width, int height, int channel) {
    PackedChannel out;
    std::vector<std::uint8_t> row(static_cast<std::size_t>(width));
    for (int y = 0; y < height; ++y) {
        for (int x = 0; x < width; ++x)
            row[static_cast<std::size_t>(x)] = rgba[(static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 4 + static_cast<std::size_t>(channel)];
        const std::vector<std::uint8_t> packed = packbits_encode(row.data(), row.size());
        out.row_lengths.push_back(static_cast<std::uint16_t>(packed.size()));
        out.data.append(reinterpret_cast<const char*>(packed.data()), packed.size());
    }
    return out;
}

std::uint8_t to_u8(double v) {
    return static_cast<std::uint8_t>(std::clamp(std::lround(v * 255.0), 0L, 255L));
}

}  // namespace

std::vector<std::uint8_t> packbits_encode(const std::uint8_t* data, std::size_t size) {
    std::vector<std::uint8_t> out;
    std::size_t i = 0;
    while (i < size) {
        // A run of >= 3 equal bytes (<= 128) is stored as (1 - n, byte); two equal bytes
        // inside a literal cost the same as a run, so they stay literal.
        std::size_t run = 1;
        while (i + run < size && run < 128 && data[i + run] == data[i]) ++run;
        if (run >= 3) {
            out.push_back(static_cast<std::uint8_t>(257 - run));
            out.push_back(data[i]);
            i += run;
            continue;
        }
        // Literal: up to 128 bytes, ended before the next run of >= 3.
        std::size_t n = 0;
        while (i + n < size && n < 128) {
            if (i + n + 2 < size && data[i + n] == data[i + n + 1] && data[i + n] == data[i + n + 2]) break;
            ++n;
        }
        out.push_back(static_cast<std::uint8_t>(n - 1));
        out.insert(out.end(), data + i, data + i + n);
        i += n;
    }
    return out;
}

PsdLayer psd_group_end() {
    PsdLayer l;
    l.name = "</Layer group>";
    l.extra_blocks = {{"lsct", std::string("\0\0\0\3", 4)}};
    return l;
}

PsdLayer psd_group(const std::string& name, double opacity, const std::string& blend) {
    PsdLayer l;
    l.name = name;
    l.opacity = opacity;
    l.blend = blend;
    // Type 1 (open folder), then the signature and the group's blend key again.
    l.extra_blocks = {{"lsct", std::string("\0\0\0\1", 4) + "8BIM" + blend}};
    return l;
}

std::vector<std::uint8_t> flatten_layers(const PsdDocument& doc) {
    const std::size_t n = static_cast<std::size_t>(doc.width) * static_cast<std::size_t>(doc.height);
    std::vector<double> acc(n * 4, 0.0);  // premultiplied, encoded values, 0..1
    for (const PsdLayer& l : doc.layers) {
        if (!l.visible || l.width <= 0 || l.height <= 0) continue;
        for (int ly = 0; ly < l.height; ++ly) {
            const int cy = l.y + ly;
            if (cy < 0 || cy >= doc.height) continue;
            for (int lx = 0; lx < l.width; ++lx) {
                const int cx = l.x + lx;
                if (cx < 0 || cx >= doc.width) continue;
                const std::uint8_t* s = &l.rgba[(static_cast<std::size_t>(ly) * static_cast<std::size_t>(l.width) + static_cast<std::size_t>(lx)) * 4];
                double a = s[3] / 255.0 * l.opacity;
                if (l.mask && !l.mask->disabled) {
                    const PsdMask& m = *l.mask;
                    const int mx = cx - m.x, my = cy - m.y;
                    const bool in = mx >= 0 && my >= 0 && mx < m.width && my < m.height;
                    const double v = (in ? m.values[static_cast<std::size_t>(my) * static_cast<std::size_t>(m.width) + static_cast<std::size_t>(mx)]
                                         : m.default_colour) / 255.0;
                    a *= 1.0 - m.density / 255.0 * (1.0 - v);  // density 0: no masking
                }
                if (a <= 0) continue;
                double* d = &acc[(static_cast<std::size_t>(cy) * static_cast<std::size_t>(doc.width) + static_cast<std::size_t>(cx)) * 4];
                // Porter-Duff "over": C = a*c + (1-a)*C_below, A = a + (1-a)*A_below.
                for (int c = 0; c < 3; ++c) d[c] = a * (s[c] / 255.0) + (1 - a) * d[c];
                d[3] = a + (1 - a) * d[3];
            }
        }
    }
    std::vector<std::uint8_t> out(n * 4, 0);
    for (std::size_t i = 0; i < n; ++i) {
        const double a = acc[i * 4 + 3];
        for (int c = 0; c < 3; ++c) out[i * 4 + static_cast<std::size_t>(c)] = a > 0 ? to_u8(acc[i * 4 + static_cast<std::size_t>(c)] / a) : 0;
        out[i * 4 + 3] = to_u8(a);
    }
    return out;
}

Status write_psd(const std::string& path, const PsdDocument& doc) {
    if (doc.width < 1 || doc.height < 1 || doc.width > 30000 || doc.height > 30000)
        return Error{path, "", "PSD canvas must be 1..30000 px on each side, got " + std::to_string(doc.width) + "x" + std::to_string(doc.height)};
    if (doc.layers.size() > 32767) return Error{path, "", "too many layers for a PSD (max 32767)"};
    for (const PsdLayer& l : doc.layers) {
        const std::string where = "layer '" + l.name + "'";
        if (l.width < 0 || l.height < 0 || (l.width == 0) != (l.height == 0))
            return Error{path, where, "layer size must be both positive or both zero"};
        if (l.rgba.size() != static_cast<std::size_t>(l.width) * static_cast<std::size_t>(l.height) * 4)
            return Error{path, where, "pixel buffer holds " + std::to_string(l.rgba.size()) + " bytes, expected width*height*4"};
        if (!(l.opacity >= 0 && l.opacity <= 1)) return Error{path, where, "opacity must be within 0..1"};
        if (l.blend.size() != 4) return Error{path, where, "blend key '" + l.blend + "' is not four characters"};
        for (const auto& block : l.extra_blocks)
            if (block.first.size() != 4) return Error{path, where, "block key '" + block.first + "' is not four characters"};
        if (l.mask && (l.mask->width < 0 || l.mask->height < 0 ||
                       l.mask->values.size() != static_cast<std::size_t>(l.mask->width) * static_cast<std::size_t>(l.mask->height)))
            return Error{path, where, "mask values must hold width*height bytes"};
    }
    const std::size_t canvas_bytes = static_cast<std::size_t>(doc.width) * static_cast<std::size_t>(doc.height) * 4;
    if (!doc.composite.empty() && doc.composite.size() != canvas_bytes)
        return Error{path, "composite", "composite holds " + std::to_string(doc.composite.size()) + " bytes, expected canvas width*height*4"};
    std::vector<std::uint8_t> composite = doc.composite.empty() ? flatten_layers(doc) : doc.composite;
    bool composite_opaque = true;
    for (std::size_t i = 3; i < composite.size(); i += 4) composite_opaque = composite_opaque && composite[i] == 255;
    // Photoshop stores a transparent composite matted against white, c' = a*c + (1-a)*1, and
    // readers (OpenImageIO among them) undo that matte.
    if (!composite_opaque)
        for (std::size_t i = 0; i < composite.size(); i += 4) {
            const double a = composite[i + 3] / 255.0;
            for (std::size_t c = 0; c < 3; ++c) composite[i + c] = to_u8(a * (composite[i + c] / 255.0) + (1 - a));
        }

    Sink out;
    // File header: signature, version 1, 6 reserved bytes, channels, rows, columns, depth, mode 3 = RGB.
    out.tag("8BPS");
    out.u16(1);
    for (int i = 0; i < 6; ++i) out.u8(0);
    out.u16(composite_opaque ? 3 : 4);
    out.u32(static_cast<std::uint32_t>(doc.height));
    out.u32(static_cast<std::uint32_t>(doc.width));
    out.u16(8);
    out.u16(3);
    out.u32(0);  // colour mode data: none for RGB
    out.u32(0);  // image resources: none

    // Layer and mask information section.
    const std::size_t lmi_len = out.reserve32();
    const std::size_t lmi_start = out.bytes.size();
    const std::size_t li_len = out.reserve32();
    const std::size_t li_start = out.bytes.size();
    // A negative count says the composite's first alpha channel is its transparency.
    const int count = static_cast<int>(doc.layers.size());
    out.u16(static_cast<std::uint16_t>(static_cast<std::int16_t>(composite_opaque ? count : -count)));

    static constexpr int kChannelIds[4] = {-1, 0, 1, 2};  // transparency mask, R, G, B
    static constexpr int kChannelOfId[4] = {3, 0, 1, 2};  // their index in the RGBA buffer
    std::vector<std::vector<PackedChannel>> packed(doc.layers.size());
    for (std::size_t li = 0; li < doc.layers.size(); ++li) {
        const PsdLayer& l = doc.layers[li];
        for (int c = 0; c < 4; ++c) packed[li].push_back(pack_channel(l.rgba.data(), l.width, l.height, kChannelOfId[c]));
        if (l.mask) {  // channel -2: one grey plane, packed like a colour channel
            std::vector<std::uint8_t> grey;
            for (std::uint8_t v : l.mask->values) grey.insert(grey.end(), {v, v, v, v});
            packed[li].push_back(pack_channel(grey.data(), l.mask->width, l.mask->height, 0));
        }
    }
    // Layer records.
    for (std::size_t li = 0; li < doc.layers.size(); ++li) {
        const PsdLayer& l = doc.layers[li];
        out.i32(l.y);
        out.i32(l.x);
        out.i32(l.y + l.height);
        out.i32(l.x + l.width);
        const int nch = l.mask ? 5 : 4;
        out.u16(static_cast<std::uint16_t>(nch));
        for (int c = 0; c < nch; ++c) {
            out.u16(static_cast<std::uint16_t>(static_cast<std::int16_t>(c < 4 ? kChannelIds[c] : -2)));
            const PackedChannel& p = packed[li][static_cast<std::size_t>(c)];
            // 2 bytes compression + row byte counts + data.
            out.u32(static_cast<std::uint32_t>(2 + 2 * p.row_lengths.size() + p.data.size()));
        }
        out.tag("8BIM");
        out.tag(l.blend.c_str());
        out.u8(to_u8(l.opacity));
        out.u8(l.clipped ? 1 : 0);             // clipping: 0 base, 1 clipped to the layer below
        out.u8(l.visible ? 0x08 : 0x08 | 0x02);  // bit 1 = hidden; bit 3 = bit 4 meaningful
        out.u8(0);                             // filler
        const std::size_t extra_len = out.reserve32();
        const std::size_t extra_start = out.bytes.size();
        if (l.mask) {
            // Layer mask data: rectangle (top, left, bottom, right), default colour, flags (bit 1:
            // disabled; bit 4: parameters follow), then either two bytes of padding (20 bytes in
            // all) or the parameters: a byte of which follow (bit 0 density, bit 1 feather), the
            // density (1 byte), the feather (a big-endian double), padded to an even length.
            const PsdMask& m = *l.mask;
            const bool params = m.density != 255 || m.feather_px != 0;
            out.u32(params ? 28 : 20);
            out.i32(m.y);
            out.i32(m.x);
            out.i32(m.y + m.height);
            out.i32(m.x + m.width);
            out.u8(m.default_colour);
            out.u8((m.disabled ? 2u : 0u) | (params ? 16u : 0u));
            if (params) {
                out.u8(3);
                out.u8(m.density);
                const auto bits = std::bit_cast<std::uint64_t>(m.feather_px);
                for (int k = 7; k >= 0; --k) out.u8(static_cast<unsigned>((bits >> (8 * k)) & 0xffu));
            } else {
                out.u16(0);
            }
        } else {
            out.u32(0);  // layer mask data: none
        }
        out.u32(0);  // blending ranges: none
        // Pascal name (<= 255 bytes), padded so that length byte + name is a multiple of 4.
        const std::size_t pascal_start = out.bytes.size();
        const std::string pascal = l.name.substr(0, 255);
        out.u8(static_cast<unsigned>(pascal.size()));
        out.raw(pascal.data(), pascal.size());
        out.pad_to(4, pascal_start);
        // "luni": the full Unicode name (u32 count + UTF-16BE), padded to 4.
        out.tag("8BIM");
        out.tag("luni");
        const std::size_t luni_len = out.reserve32();
        const std::size_t luni_start = out.bytes.size();
        const std::vector<std::uint16_t> u16 = utf16_from_utf8(l.name);
        out.u32(static_cast<std::uint32_t>(u16.size()));
        for (std::uint16_t ch : u16) out.u16(ch);
        out.pad_to(4, luni_start);
        out.patch32(luni_len, static_cast<std::uint32_t>(out.bytes.size() - luni_start));
        for (const auto& [key, data] : l.extra_blocks) {
            out.tag("8BIM");
            out.tag(key.c_str());
            const std::size_t len = out.reserve32();
            const std::size_t start = out.bytes.size();
            out.raw(data.data(), data.size());
            out.pad_to(2, start);
            out.patch32(len, static_cast<std::uint32_t>(out.bytes.size() - start));
        }
        out.patch32(extra_len, static_cast<std::uint32_t>(out.bytes.size() - extra_start));
    }
    // Channel image data, in record order.
    for (std::size_t li = 0; li < doc.layers.size(); ++li) {
        for (const PackedChannel& p : packed[li]) {
            out.u16(1);  // PackBits
            for (std::uint16_t n : p.row_lengths) out.u16(n);
            out.bytes += p.data;
        }
    }
    out.pad_to(2, li_start);  // the layer info length is even
    out.patch32(li_len, static_cast<std::uint32_t>(out.bytes.size() - li_start));
    out.u32(0);  // global layer mask info: none
    out.patch32(lmi_len, static_cast<std::uint32_t>(out.bytes.size() - lmi_start));

    // Composite image data: PackBits, all row counts of all channels first, then the rows, planar.
    std::vector<PackedChannel> comp;
    for (int c = 0; c < (composite_opaque ? 3 : 4); ++c) comp.push_back(pack_channel(composite.data(), doc.width, doc.height, c));
    out.u16(1);
    for (const PackedChannel& p : comp)
        for (std::uint16_t n : p.row_lengths) out.u16(n);
    for (const PackedChannel& p : comp) out.bytes += p.data;

    return write_file_atomic(path, out.bytes);
}

}  // namespace dyntex
