#include "dyntex/formats/plate_writer.hpp"

#include <OpenEXR/ImfAcesFile.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfChromaticities.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfFramesPerSecond.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfMultiPartOutputFile.h>
#include <OpenEXR/ImfOutputPart.h>
#include <OpenEXR/ImfPartType.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenEXR/ImfTimeCode.h>

#include <OpenImageIO/hash.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <set>
#include <utility>

#include <nlohmann/json.hpp>

#include "dyntex/core/identifier.hpp"
#include "dyntex/core/shot.hpp"
#include "dyntex/formats/atomic_file.hpp"

namespace dyntex {

namespace {

constexpr const char* kCompositePart = "composite";
const char* const kRGBA[4] = {"R", "G", "B", "A"};
const char* const kVectors[4] = {"forward.u", "forward.v", "backward.u", "backward.v"};

Imf::Compression exr_compression(PlateCompression c) {
    switch (c) {
        case PlateCompression::Zip: return Imf::ZIP_COMPRESSION;
        case PlateCompression::Piz: return Imf::PIZ_COMPRESSION;
        case PlateCompression::Dwaa: return Imf::DWAA_COMPRESSION;
        case PlateCompression::None: return Imf::NO_COMPRESSION;
        case PlateCompression::Zips: return Imf::ZIPS_COMPRESSION;
        case PlateCompression::Rle: return Imf::RLE_COMPRESSION;
        case PlateCompression::Dwab: return Imf::DWAB_COMPRESSION;
        case PlateCompression::B44: return Imf::B44_COMPRESSION;
        case PlateCompression::B44a: return Imf::B44A_COMPRESSION;
        case PlateCompression::Pxr24: return Imf::PXR24_COMPRESSION;
    }
    return Imf::ZIP_COMPRESSION;
}

// Each codec with its name, in the order users see them.
constexpr std::pair<PlateCompression, const char*> kCompressions[] = {
    {PlateCompression::Zip, "zip"},   {PlateCompression::Zips, "zips"}, {PlateCompression::Piz, "piz"},
    {PlateCompression::Rle, "rle"},   {PlateCompression::Dwaa, "dwaa"}, {PlateCompression::Dwab, "dwab"},
    {PlateCompression::B44, "b44"},   {PlateCompression::B44a, "b44a"}, {PlateCompression::Pxr24, "pxr24"},
    {PlateCompression::None, "none"},
};

Imf::Header base_header(int width, int height, const PlateOptions& o) {
    Imf::Header h(width, height);
    h.compression() = exr_compression(o.compression);
    // OpenEXR 3.1 takes the deflate level from the header object; no attribute records it.
    if (uses_zip_level(o.compression)) h.zipCompressionLevel() = o.zip_level;
    if (is_dwa(o.compression)) {
        // The level the codec uses (OpenEXR 3.1 takes it from the header object) and the
        // standard attribute that tells readers what it was.
        h.dwaCompressionLevel() = o.dwa_level;
        h.insert("dwaCompressionLevel", Imf::FloatAttribute(o.dwa_level));
    }
    if (o.chromaticities) {
        const auto& c = *o.chromaticities;
        Imf::addChromaticities(h, Imf::Chromaticities(Imath::V2f(c[0], c[1]), Imath::V2f(c[2], c[3]),
                                                      Imath::V2f(c[4], c[5]), Imath::V2f(c[6], c[7])));
    }
    Imf::addFramesPerSecond(h, Imf::guessExactFps(o.fps));
    // SMPTE time code (ST 12-1) of the frame number at the (rounded) frame rate, on a 24-hour
    // clock: a negative frame counts back from midnight (-1 is 23:59:59 and the last frame), as a
    // day's time code wraps. Its frame field counts to 29: above 30 fps (48, 50, 60) it counts
    // frame pairs and the field phase flag marks the second of a pair. Above 60 fps there is no
    // time code; the plate still has framesPerSecond and dyntex:frame. (Imf::TimeCode threw on a
    // frame field over 29: a 48 or 60 fps render failed in every second's second half.)
    //
    // Drop-frame (29.97 and 59.94 fps, with drop_frame): the labels count at 30 or 60 a second and
    // skip the first 2 (4 at 59.94) of every minute but each tenth, so that the label keeps to the
    // clock: frame n of the day gets label n + 9 k D + D ((m - D) / (M - D)) for m > D, where
    // D = 2 (4), M = 60 x rate labels a minute, 10-minute blocks of B = 10 M - 9 D frames,
    // k = n / B, m = n % B (else n + 9 k D). A day then holds 144 B frames.
    const int rate = std::max(1, static_cast<int>(std::lround(o.fps)));
    const bool drop = o.drop_frame && drop_frame_rate(o.fps);
    if (rate <= 60) {
        const long long D = rate / 15, M = 60LL * rate, B = 10 * M - 9 * D;
        const long long day = drop ? 144 * B : 86400LL * rate;
        long long n = ((static_cast<long long>(o.frame) + o.timecode_offset) % day + day) % day;
        if (drop) {
            const long long k = n / B, m = n % B;
            n += 9 * k * D + (m > D ? D * ((m - D) / (M - D)) : 0);
        }
        const long long secs = n / rate;
        const int in_second = static_cast<int>(n % rate);
        Imf::TimeCode tc(static_cast<int>(secs / 3600), static_cast<int>((secs / 60) % 60), static_cast<int>(secs % 60),
                         rate > 30 ? in_second / 2 : in_second);
        if (rate > 30) tc.setFieldPhase(in_second % 2 == 1);
        tc.setDropFrame(drop);
        Imf::addTimeCode(h, tc);
    }
    h.insert("dyntex:frame", Imf::IntAttribute(o.frame));
    h.insert("oiio:ColorSpace", Imf::StringAttribute(o.colour_space));
    h.insert("software", Imf::StringAttribute(o.software));
    if (o.scale != 1.0) h.insert("dyntex:scale", Imf::FloatAttribute(static_cast<float>(o.scale)));
    if (o.shutter) {
        Imf::addExpTime(h, static_cast<float>(o.shutter->angle / 360.0 / o.fps));
        h.insert("dyntex:shutterAngle", Imf::FloatAttribute(static_cast<float>(o.shutter->angle)));
        h.insert("dyntex:shutterOffset", Imf::FloatAttribute(static_cast<float>(o.shutter->offset)));
        h.insert("dyntex:shutterSamples", Imf::IntAttribute(o.shutter->samples));
    }
    for (const auto& [name, value] : o.metadata) h.insert(name, Imf::StringAttribute(value));
    return h;
}

}  // namespace

const std::vector<std::string>& plate_compression_names() {
    static const std::vector<std::string> names = [] {
        std::vector<std::string> v;
        for (const auto& [c, name] : kCompressions) v.emplace_back(name);
        return v;
    }();
    return names;
}

Result<PlateCompression> parse_plate_compression(const std::string& name) {
    for (const auto& [c, n] : kCompressions)
        if (name == n) return c;
    std::string list;
    for (const std::string& n : plate_compression_names()) list += (list.empty() ? "" : ", ") + n;
    return Error{"", "compression", "unknown EXR compression '" + name + "' (" + list + ")"};
}

std::string to_string(PlateCompression c) {
    for (const auto& [k, n] : kCompressions)
        if (k == c) return n;
    return "zip";
}

bool is_dwa(PlateCompression c) { return c == PlateCompression::Dwaa || c == PlateCompression::Dwab; }
bool uses_zip_level(PlateCompression c) { return c == PlateCompression::Zip || c == PlateCompression::Zips || is_dwa(c); }

std::vector<std::string> plate_part_names(const std::vector<std::string>& layer_names, bool single_part) {
    std::vector<std::string> out{kCompositePart};
    if (single_part) return out;
    // The glTF nodes' and USD prims' rule (core/identifier.hpp), "composite" taken by part 0.
    std::vector<std::string> taken{kCompositePart};
    for (const std::string& n : layer_names) out.push_back(sanitise_identifier(n, taken));
    return out;
}

namespace {

// SMPTE ST 2065-4 through OpenEXR's own ACES writer, which refuses what the container does not
// allow and sets the ACES chromaticities and adoptedNeutral. OpenEXR 3.1 has no
// acesImageContainerFlag of its own: it is added here (ST 2065-4 8.2: an int, 1). Single part,
// so the file's version field stays 2 (no multi-part or long-name flags).
Status write_aces_container(const std::string& path, const std::string& where, const ImageRGBA& comp, int ov,
                            const PlateOptions& o) {
    const int W = comp.width - 2 * ov, H = comp.height - 2 * ov;
    Imf::Header h = base_header(W, H, o);
    h.compression() = Imf::NO_COMPRESSION;
    h.erase("dwaCompressionLevel");  // base_header's, for a DWA codec the container does not use
    h.dataWindow() = Imath::Box2i({-ov, -ov}, {W + ov - 1, H + ov - 1});
    h.insert("acesImageContainerFlag", Imf::IntAttribute(1));
    if (!o.render_key.empty()) h.insert("dyntex:renderKey", Imf::StringAttribute(o.render_key));
    std::vector<Imf::Rgba> px(static_cast<std::size_t>(comp.width) * comp.height);
    for (std::size_t i = 0; i < px.size(); ++i)
        px[i] = Imf::Rgba(comp.pixels[i * 4], comp.pixels[i * 4 + 1], comp.pixels[i * 4 + 2], comp.pixels[i * 4 + 3]);
    if (Status s = make_parent_dirs(path); !s) return s;
    const std::string tmp = temporary_path_for(path);
    try {
        Imf::AcesOutputFile file(tmp, h, Imf::WRITE_RGBA, 0);
        // The frame buffer's origin is pixel (0, 0) of the data window's coordinates.
        const auto w = static_cast<std::ptrdiff_t>(comp.width);
        file.setFrameBuffer(px.data() + ov + ov * w, 1, static_cast<std::size_t>(w));
        file.writePixels(comp.height);
    } catch (const std::exception& e) {
        std::remove(tmp.c_str());
        return Error{path, where, std::string("cannot write the ACES container: ") + e.what()};
    }
    return commit_temporary(tmp, path);
}

}  // namespace

Status write_plate(const std::string& path, const PlateFrameView& frame, const PlateOptions& o) {
    const std::string where = "frame " + std::to_string(o.frame);
    for (const auto& [name, value] : o.metadata)
        if (const std::string why = plate_attribute_problem(name); !why.empty()) return Error{path, "metadata '" + name + "'", why};
    if (frame.composite == nullptr || frame.composite->width <= 0 || frame.composite->height <= 0)
        return Error{path, where, "nothing to write: the composite is empty"};
    if (uses_zip_level(o.compression) && (o.zip_level < 1 || o.zip_level > 9))
        return Error{path, where, "the zip level is 1 to 9, not " + std::to_string(o.zip_level)};
    const ImageRGBA& comp = *frame.composite;
    const int ov = frame.overscan;
    if (ov < 0 || comp.width <= 2 * ov || comp.height <= 2 * ov)
        return Error{path, where, "the overscan (" + std::to_string(ov) + " px) leaves no picture inside it"};
    if (o.aces_container) {
        if (o.cryptomatte_ranks > 0) return Error{path, where, "an ACES container holds R, G, B, A only: no ID mattes"};
        return write_aces_container(path, where, comp, ov, o);
    }
    const int W = comp.width - 2 * ov, H = comp.height - 2 * ov;  // the display window
    const auto npx = static_cast<std::size_t>(comp.width) * comp.height;
    const bool mv = o.motion_vectors && frame.forward && frame.backward && frame.forward->size() == npx * 2 &&
                    frame.backward->size() == npx * 2;
    const Imf::PixelType colour_type = o.half ? Imf::HALF : Imf::FLOAT;
    const std::size_t id_stride = static_cast<std::size_t>(std::max(0, o.cryptomatte_ranks)) * 2;
    if (o.cryptomatte_ranks > 0 && (frame.id_matte == nullptr || frame.id_matte->size() != npx * id_stride))
        return Error{path, where, "the ID mattes do not match the frame (" + std::to_string(o.cryptomatte_ranks) + " ranks asked for)"};

    std::vector<std::string> names;
    for (const auto& l : frame.layers) names.push_back(l.name);
    const std::vector<std::string> parts = plate_part_names(names, o.single_part);

    // Motion channels, v flipped to y-up: one plane per channel, n pixels of (dx, dy) pairs.
    using Planes = std::array<std::vector<float>, 4>;
    auto vector_planes = [](const std::vector<float>& fwd, const std::vector<float>& bwd, std::size_t n) {
        Planes v;
        for (auto& c : v) c.resize(n);
        for (std::size_t i = 0; i < n; ++i) {
            v[0][i] = fwd[i * 2];
            v[1][i] = -fwd[i * 2 + 1];
            v[2][i] = bwd[i * 2];
            v[3][i] = -bwd[i * 2 + 1];
        }
        return v;
    };
    // Per part (0: the composite): where its vectors come from (interleaved forward, backward
    // pairs, or nullptr for zeros) and over how many pixels; no vectors when n == 0. The planes
    // are made part by part as it is written, so a frame holds one part's, not every part's.
    struct VectorSource { const std::vector<float>* fwd = nullptr; const std::vector<float>* bwd = nullptr; std::size_t n = 0; };
    std::vector<VectorSource> vec(1 + frame.layers.size());
    if (mv) vec[0] = {frame.forward, frame.backward, npx};
    static const ImageRGBA kEmpty{1, 1, {0, 0, 0, 0}};

    std::vector<Imf::Header> headers;
    headers.push_back(base_header(W, H, o));
    for (const char* c : kRGBA) headers[0].channels().insert(c, Imf::Channel(colour_type));
    if (!o.layer_groups_json.empty()) headers[0].insert("dyntex:layerGroups", Imf::StringAttribute(o.layer_groups_json));
    if (!o.render_key.empty()) headers[0].insert("dyntex:renderKey", Imf::StringAttribute(o.render_key));
    if (mv)
        for (const char* c : kVectors) headers[0].channels().insert(c, Imf::Channel(Imf::FLOAT));
    const std::vector<std::string> id_channels = cryptomatte_channels(o.cryptomatte_type, o.cryptomatte_ranks);
    if (o.cryptomatte_ranks > 0) {
        for (const std::string& c : id_channels) headers[0].channels().insert(c, Imf::Channel(Imf::FLOAT));
        const std::string k = "cryptomatte/" + cryptomatte_key(o.cryptomatte_type) + "/";
        headers[0].insert(k + "name", Imf::StringAttribute(o.cryptomatte_type));
        headers[0].insert(k + "hash", Imf::StringAttribute("MurmurHash3_32"));
        headers[0].insert(k + "conversion", Imf::StringAttribute("uint32_to_float32"));
        headers[0].insert(k + "manifest", Imf::StringAttribute(cryptomatte_manifest(o.cryptomatte_names)));
    }
    struct PartData { const ImageRGBA* im; Imath::Box2i dw; };
    std::vector<PartData> data{{&comp, Imath::Box2i({-ov, -ov}, {W + ov - 1, H + ov - 1})}};
    headers[0].dataWindow() = data[0].dw;
    if (!o.single_part)
        for (std::size_t l = 0; l < frame.layers.size(); ++l) {
            const PlateLayerView& lv = frame.layers[l];
            const bool empty = lv.image == nullptr || lv.image->width <= 0 || lv.image->height <= 0;
            const ImageRGBA* im = empty ? &kEmpty : lv.image;
            const int x0 = empty ? 0 : lv.x - ov, y0 = empty ? 0 : lv.y - ov;
            Imf::Header h = base_header(W, H, o);
            h.dataWindow() = Imath::Box2i({x0, y0}, {x0 + im->width - 1, y0 + im->height - 1});
            for (const char* c : kRGBA) h.channels().insert(parts[l + 1] + "." + c, Imf::Channel(colour_type));
            if (mv && o.layer_vectors) {
                // The layer's own vectors; zero when it has none (an empty layer).
                const std::size_t m = static_cast<std::size_t>(im->width) * im->height;
                const bool given = !empty && lv.forward && lv.backward && lv.forward->size() == m * 2 &&
                                   lv.backward->size() == m * 2;
                vec[l + 1] = given ? VectorSource{lv.forward, lv.backward, m} : VectorSource{nullptr, nullptr, m};
                for (const char* c : kVectors) h.channels().insert(parts[l + 1] + "." + c, Imf::Channel(Imf::FLOAT));
            }
            // A part that is not "over" says how the composite took it, for the compositor's merge.
            if (!lv.blend.empty() && lv.blend != "normal") h.insert("dyntex:blend", Imf::StringAttribute(lv.blend));
            if (!lv.group.empty()) h.insert("dyntex:group", Imf::StringAttribute(lv.group));
            // The part is named after the layer made an identifier; the layer's own name, when that
            // changed it ("leaf 1", UTF-8), for a script that maps parts back to layers.
            if (lv.name != parts[l + 1]) h.insert("dyntex:layer", Imf::StringAttribute(lv.name));
            headers.push_back(h);
            data.push_back({im, h.dataWindow()});
        }
    for (std::size_t p = 0; p < headers.size(); ++p) {
        headers[p].setName(parts[p]);
        headers[p].setType(Imf::SCANLINEIMAGE);
    }

    if (Status s = make_parent_dirs(path); !s) return s;
    const std::string tmp = temporary_path_for(path);
    try {
        Imf::MultiPartOutputFile file(tmp.c_str(), headers.data(), static_cast<int>(headers.size()), false, 0);
        for (std::size_t p = 0; p < headers.size(); ++p) {
            Imf::OutputPart part(file, static_cast<int>(p));
            Imf::FrameBuffer fb;
            const PartData& d = data[p];
            const std::string prefix = p == 0 ? "" : parts[p] + ".";
            // OpenEXR does not convert float slices into half channels when writing: convert here.
            std::vector<Imath::half> halves;
            if (o.half) {
                halves.resize(d.im->pixels.size());
                for (std::size_t i = 0; i < halves.size(); ++i) halves[i] = Imath::half(d.im->pixels[i]);
                const std::size_t xs = 4 * sizeof(Imath::half), ys = xs * static_cast<std::size_t>(d.im->width);
                for (int c = 0; c < 4; ++c)
                    fb.insert(prefix + kRGBA[c], Imf::Slice::Make(Imf::HALF, halves.data() + c, d.dw, xs, ys));
            } else {
                const std::size_t xs = 4 * sizeof(float), ys = xs * static_cast<std::size_t>(d.im->width);
                for (int c = 0; c < 4; ++c)
                    fb.insert(prefix + kRGBA[c], Imf::Slice::Make(Imf::FLOAT, d.im->pixels.data() + c, d.dw, xs, ys));
            }
            Planes planes;
            if (vec[p].n > 0) {
                if (vec[p].fwd) planes = vector_planes(*vec[p].fwd, *vec[p].bwd, vec[p].n);
                else
                    for (auto& c : planes) c.assign(vec[p].n, 0.0f);
                for (int c = 0; c < 4; ++c)
                    fb.insert(prefix + kVectors[c], Imf::Slice::Make(Imf::FLOAT, planes[c].data(), d.dw, sizeof(float),
                                                                     sizeof(float) * static_cast<std::size_t>(d.im->width)));
            }
            // The ID mattes, in the composite part: (id, share) pairs strided in place; the
            // channels of an odd last rank's missing pair read zeros.
            std::vector<float> id_zeros;
            if (p == 0 && o.cryptomatte_ranks > 0) {
                const std::size_t xs = id_stride * sizeof(float), ys = xs * static_cast<std::size_t>(d.im->width);
                for (std::size_t c = 0; c < id_channels.size(); ++c) {
                    if (c < id_stride) {
                        fb.insert(id_channels[c], Imf::Slice::Make(Imf::FLOAT, frame.id_matte->data() + c, d.dw, xs, ys));
                    } else {
                        if (id_zeros.empty()) id_zeros.assign(npx, 0.0f);
                        fb.insert(id_channels[c], Imf::Slice::Make(Imf::FLOAT, id_zeros.data(), d.dw, sizeof(float),
                                                                   sizeof(float) * static_cast<std::size_t>(d.im->width)));
                    }
                }
            }
            part.setFrameBuffer(fb);
            part.writePixels(d.dw.max.y - d.dw.min.y + 1);
        }
    } catch (const std::exception& e) {
        std::remove(tmp.c_str());
        return Error{path, where, std::string("cannot write the plate: ") + e.what()};
    }
    return commit_temporary(tmp, path);
}

Result<long long> parse_timecode(const std::string& label, double fps, bool drop_frame) {
    const int rate = std::max(1, static_cast<int>(std::lround(fps)));
    const std::string where = "time code " + label;
    if (rate > 60) return Error{"", where, "there is no SMPTE time code above 60 fps (this loop runs at " + figure(fps, 6) + ")"};
    int hh = 0, mm = 0, ss = 0, ff = 0;
    char sep = 0;
    int used = 0;
    if (std::sscanf(label.c_str(), "%2d:%2d:%2d%c%2d%n", &hh, &mm, &ss, &sep, &ff, &used) != 5 ||
        used != static_cast<int>(label.size()) || (sep != ':' && sep != ';') || label.size() != 11)
        return Error{"", where, "a time code is HH:MM:SS:FF (HH:MM:SS;FF drop-frame)"};
    const bool drop = drop_frame && drop_frame_rate(fps);
    if (sep == ';' && !drop) return Error{"", where, "';' marks drop-frame time code, which this render does not count"};
    const int labels = rate > 30 ? rate / 2 : rate;  // frame field values a second
    if (hh > 23 || mm > 59 || ss > 59 || ff >= labels)
        return Error{"", where, "hours 0-23, minutes and seconds 0-59, frames 0-" + std::to_string(labels - 1) + " at " + figure(fps, 6) + " fps"};
    // Drop-frame: the first D labels of each minute but every tenth are skipped (base_header()).
    const long long D = rate / 15;
    if (drop && ss == 0 && mm % 10 != 0 && (rate > 30 ? 2 * ff : ff) < D)
        return Error{"", where, "drop-frame time code skips this label (frames 0-" + std::to_string((rate > 30 ? D / 2 : D) - 1) +
                                    " of each minute not a multiple of ten)"};
    const long long minutes = hh * 60LL + mm;
    long long n = (minutes * 60 + ss) * rate + (rate > 30 ? 2 * ff : ff);
    if (drop) n -= D * (minutes - minutes / 10);
    return n;
}

std::string plate_attribute_problem(const std::string& name) {
    static const std::set<std::string> taken = {
        "acesImageContainerFlag", "adoptedNeutral", "channels", "chromaticities", "chunkCount", "compression",
        "dataWindow", "displayWindow", "dwaCompressionLevel", "expTime", "framesPerSecond", "lineOrder", "name",
        "oiio:ColorSpace", "pixelAspectRatio", "screenWindowCenter", "screenWindowWidth", "software", "tiles",
        "timeCode", "type", "version"};
    const bool shape = !name.empty() && name.size() <= 31 && !(name[0] >= '0' && name[0] <= '9') &&
                       std::all_of(name.begin(), name.end(), [](char c) {
                           return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
                                  c == ':' || c == '.';
                       });
    if (!shape) return "an attribute name is 1 to 31 letters, digits, '_', ':' or '.', not starting with a digit";
    if (taken.count(name) || name.rfind("dyntex:", 0) == 0) return "is an attribute dyntex or OpenEXR writes itself";
    return {};
}

std::string plate_render_key(std::uint64_t input_key, std::uint64_t motion_key, int start_frame, long wrap_frames,
                             const std::string& colour_config_id, const PlateOptions& o) {
    // One buffer of every field, length-prefixed strings, hashed once.
    std::string b;
    auto add = [&b](const auto& v) { b.append(reinterpret_cast<const char*>(&v), sizeof v); };
    auto add_text = [&](const std::string& t) { add(t.size()); b += t; };
    add(input_key);
    add(motion_key);
    add(start_frame);
    add(wrap_frames);
    add_text(colour_config_id);
    add(o.half);
    add(o.compression);
    if (is_dwa(o.compression)) add(o.dwa_level);  // only a DWA codec reads it
    add(o.single_part);
    add(o.motion_vectors);
    add(o.layer_vectors);
    add(o.fps);
    add_text(o.colour_space);
    add(o.chromaticities.has_value());
    if (o.chromaticities) add(*o.chromaticities);
    add_text(o.software);
    add(o.scale);
    add_text(o.layer_groups_json);
    add(o.drop_frame);
    add(o.aces_container);
    if (o.timecode_offset != 0) add(o.timecode_offset);  // only then: plates without one keep their keys
    add(o.metadata.size());
    for (const auto& [k, v] : o.metadata) { add_text(k); add_text(v); }
    if (o.cryptomatte_ranks > 0) {  // only then, so the keys of plates without them stay as they were
        add(o.cryptomatte_ranks);
        add_text(o.cryptomatte_type);
        for (const std::string& n : o.cryptomatte_names) add_text(n);
    }
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(OIIO::xxhash::XXH64(b.data(), b.size(), 0)));
    return hex;
}

namespace {

// Decodes `channels` of part p over its data window (as float): throws where a chunk is damaged.
void read_part_pixels(Imf::MultiPartInputFile& in, int p, const std::vector<std::string>& channels) {
    Imf::InputPart part(in, p);
    const Imath::Box2i d = in.header(p).dataWindow();
    const std::size_t w = static_cast<std::size_t>(d.max.x - d.min.x + 1);
    const std::size_t rows = static_cast<std::size_t>(d.max.y - d.min.y + 1);
    std::vector<float> buf(w * rows * channels.size());
    Imf::FrameBuffer fb;
    for (std::size_t c = 0; c < channels.size(); ++c)
        fb.insert(channels[c], Imf::Slice::Make(Imf::FLOAT, buf.data() + c * w * rows, d, sizeof(float), sizeof(float) * w));
    part.setFrameBuffer(fb);
    part.readPixels(d.min.y, d.max.y);
}

}  // namespace

Result<PlateInfo> read_plate_info(const std::string& path, PlateRead depth) {
    PlateInfo info;
    try {
        Imf::MultiPartInputFile in(path.c_str(), 0);
        auto string_attr = [](const Imf::Header& h, const char* name) {
            const auto* a = h.findTypedAttribute<Imf::StringAttribute>(name);
            return a ? a->value() : std::string();
        };
        for (int p = 0; p < in.parts(); ++p) {
            const Imf::Header& h = in.header(p);
            PlateInfo::Part part;
            part.name = h.hasName() ? h.name() : "";
            for (auto it = h.channels().begin(); it != h.channels().end(); ++it)
                part.channels.push_back(std::string(it.name()) + (it.channel().type == Imf::HALF    ? " (half)"
                                                                  : it.channel().type == Imf::FLOAT ? " (float)"
                                                                                                    : " (uint)"));
            const Imath::Box2i dw = h.dataWindow();
            part.data_window = {dw.min.x, dw.min.y, dw.max.x, dw.max.y};
            part.layer = string_attr(h, "dyntex:layer");
            part.group = string_attr(h, "dyntex:group");
            part.blend = string_attr(h, "dyntex:blend");
            info.parts.push_back(std::move(part));
        }
        const Imf::Header& h = in.header(0);
        const Imath::Box2i disp = h.displayWindow();
        info.display_window = {disp.min.x, disp.min.y, disp.max.x, disp.max.y};
        for (const auto& [c, n] : kCompressions)
            if (exr_compression(c) == h.compression()) info.compression = n;
        info.colour_space = string_attr(h, "oiio:ColorSpace");
        info.software = string_attr(h, "software");
        info.render_key = string_attr(h, "dyntex:renderKey");
        if (const auto* f = h.findTypedAttribute<Imf::IntAttribute>("dyntex:frame")) info.frame = f->value();
        if (Imf::hasFramesPerSecond(h)) {
            const Imf::Rational r = Imf::framesPerSecond(h);
            info.fps = r.d ? static_cast<double>(r.n) / r.d : 0;
        }
        if (Imf::hasTimeCode(h)) {
            const Imf::TimeCode tc = Imf::timeCode(h);
            char label[16];
            std::snprintf(label, sizeof label, "%02d:%02d:%02d%c%02d", tc.hours(), tc.minutes(), tc.seconds(),
                          tc.dropFrame() ? ';' : ':', tc.frame());
            info.timecode = label;
        }
        if (Imf::hasExpTime(h)) info.exp_time = Imf::expTime(h);
        if (const auto* angle = h.findTypedAttribute<Imf::FloatAttribute>("dyntex:shutterAngle")) {
            PlateShutter sh;
            sh.angle = angle->value();
            if (const auto* off = h.findTypedAttribute<Imf::FloatAttribute>("dyntex:shutterOffset")) sh.offset = off->value();
            if (const auto* n = h.findTypedAttribute<Imf::IntAttribute>("dyntex:shutterSamples")) sh.samples = n->value();
            info.shutter = sh;
        }
        const auto* flag = h.findTypedAttribute<Imf::IntAttribute>("acesImageContainerFlag");
        info.aces_container = flag && flag->value() == 1;
        // Cryptomatte: every cryptomatte/<key>/name, its channel sets and its manifest's names.
        for (auto it = h.begin(); it != h.end(); ++it) {
            const std::string n = it.name();
            if (n.rfind("cryptomatte/", 0) != 0 || n.size() < 5 || n.compare(n.size() - 5, 5, "/name") != 0) continue;
            const auto* type = dynamic_cast<const Imf::StringAttribute*>(&it.attribute());
            if (!type) continue;
            PlateInfo::IdMattes m;
            m.type = type->value();
            for (int set = 0; h.channels().findChannel(cryptomatte_channels(m.type, 2 * set + 2)[4 * set]); ++set) m.ranks += 2;
            const std::string manifest = string_attr(h, (n.substr(0, n.size() - 4) + "manifest").c_str());
            const nlohmann::json j = nlohmann::json::parse(manifest, nullptr, false);
            if (j.is_object())
                for (const auto& [name, hex] : j.items()) m.names.push_back(name);
            info.id_mattes.push_back(std::move(m));
        }
        // With the file open: every part's chunks there, and (PlateRead::Pixels) decoding.
        if (depth != PlateRead::Headers) {
            try {
                for (int p = 0; p < in.parts(); ++p) {
                    const Imf::Header& ph = in.header(p);
                    if (!in.partComplete(p))
                        return Error{path, ph.hasName() ? "part '" + ph.name() + "'" : "", "is incomplete (missing chunks)"};
                    if (depth != PlateRead::Pixels) continue;
                    std::vector<std::string> channels;
                    for (auto it = ph.channels().begin(); it != ph.channels().end(); ++it) channels.emplace_back(it.name());
                    read_part_pixels(in, p, channels);
                }
            } catch (const std::exception& e) {
                return Error{path, "", std::string("not a complete, readable OpenEXR plate: ") + e.what()};
            }
        }
    } catch (const std::exception& e) {
        return Error{path, "", std::string("cannot read it as OpenEXR: ") + e.what()};
    }
    return info;
}

Status check_plate(const std::string& path, const PlateExpectation& ex) {
    try {
        Imf::MultiPartInputFile in(path.c_str(), 0);
        const int n = in.parts();
        if (n != static_cast<int>(ex.part_names.size()))
            return Error{path, "", "has " + std::to_string(n) + " parts, expected " + std::to_string(ex.part_names.size())};
        if (!ex.render_key.empty()) {
            const auto* key = in.header(0).findTypedAttribute<Imf::StringAttribute>("dyntex:renderKey");
            if (key == nullptr || key->value() != ex.render_key)
                return Error{path, "dyntex:renderKey",
                             "was made by a render of other inputs or options (" + (key ? key->value() : std::string("no key")) +
                                 ", this render's is " + ex.render_key + ")"};
        }
        for (int p = 0; p < n; ++p) {
            const Imf::Header& h = in.header(p);
            const std::string want = ex.part_names[p];
            const std::string where = "part '" + want + "'";
            if (n > 1 && (!h.hasName() || h.name() != want))
                return Error{path, where, "is missing or misnamed (" + (h.hasName() ? h.name() : std::string("no name")) + ")"};
            const Imath::Box2i dw = h.displayWindow();
            if (dw.min.x != 0 || dw.min.y != 0 || dw.max.x != ex.width - 1 || dw.max.y != ex.height - 1)
                return Error{path, where, "display window is not " + std::to_string(ex.width) + "x" + std::to_string(ex.height)};
            const Imath::Box2i data = h.dataWindow();
            const int ov = ex.overscan;
            if (p == 0 && (data.min.x != -ov || data.min.y != -ov || data.max.x != ex.width + ov - 1 ||
                           data.max.y != ex.height + ov - 1))
                return Error{path, where, "data window is not the display window grown by " + std::to_string(ov) +
                                              " px a side (this render's overscan)"};
            const std::string prefix = p == 0 ? "" : want + ".";
            std::vector<std::string> channels;
            for (const char* c : kRGBA) channels.push_back(prefix + c);
            if (ex.motion_vectors && (p == 0 || ex.layer_vectors))
                for (const char* c : kVectors) channels.push_back(prefix + c);
            if (p == 0)
                for (const std::string& c : cryptomatte_channels(ex.cryptomatte_type, ex.cryptomatte_ranks)) channels.push_back(c);
            for (const auto& c : channels)
                if (h.channels().findChannel(c) == nullptr) return Error{path, where, "has no channel " + c};
            // Exactly these channels: a plate made with other options (vectors on or off, layer
            // vectors, half or float) would leave a resumed sequence with mixed layouts.
            for (auto it = h.channels().begin(); it != h.channels().end(); ++it)
                if (std::find(channels.begin(), channels.end(), it.name()) == channels.end())
                    return Error{path, where, std::string("has channel ") + it.name() + ", which this render does not write"};
            if (ex.half)
                for (std::size_t c = 0; c < 4; ++c)
                    if (h.channels().findChannel(channels[c])->type != (*ex.half ? Imf::HALF : Imf::FLOAT))
                        return Error{path, where, "colour channel " + channels[c] + " is " + (*ex.half ? "32-bit float" : "half") +
                                                      ", this render writes " + (*ex.half ? "half" : "32-bit float")};
            if (ex.aces_container) {
                const auto* flag = h.findTypedAttribute<Imf::IntAttribute>("acesImageContainerFlag");
                if (flag == nullptr || flag->value() != 1 || h.compression() != Imf::NO_COMPRESSION)
                    return Error{path, where, "is not an ACES container (acesImageContainerFlag 1, uncompressed)"};
            }
            if (!in.partComplete(p)) return Error{path, where, "is incomplete (missing chunks)"};
            if (ex.read_pixels) read_part_pixels(in, p, channels);
        }
    } catch (const std::exception& e) {
        return Error{path, "", std::string("not a complete, readable OpenEXR plate: ") + e.what()};
    }
    return {};
}

Status write_preview_png(const std::string& path, int width, int height, const std::vector<unsigned char>& rgba8,
                         const std::string& key) {
    if (rgba8.size() != static_cast<std::size_t>(width) * height * 4)
        return Error{path, "", "preview pixels do not match the picture size"};
    if (Status s = make_parent_dirs(path); !s) return s;
    const std::string tmp = temporary_path_for(path);
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) return Error{path, "", "cannot create a PNG writer: " + OIIO::geterror()};
    OIIO::ImageSpec spec(width, height, 4, OIIO::TypeDesc::UINT8);
    if (!key.empty()) spec.attribute("dyntex:previewKey", key);  // a PNG text chunk
    if (!out->open(tmp, spec) || !out->write_image(OIIO::TypeDesc::UINT8, rgba8.data()) || !out->close()) {
        const std::string why = out->geterror();
        std::remove(tmp.c_str());
        return Error{path, "", "cannot write the preview: " + why};
    }
    return commit_temporary(tmp, path);
}

std::string preview_png_key(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) {
        (void)OIIO::geterror();  // a missing or broken preview: none, made again
        return {};
    }
    return in->spec().get_string_attribute("dyntex:previewKey");
}

Status burn_in_text(std::vector<unsigned char>& rgba8, int width, int height, const std::string& text) {
    if (rgba8.size() != static_cast<std::size_t>(width) * height * 4 || text.empty()) return {};
    OIIO::ImageBuf buf(OIIO::ImageSpec(width, height, 4, OIIO::TypeDesc::UINT8), rgba8.data());  // draws in place
    const int size = std::max(12, height / 28);
    const float white[4] = {1, 1, 1, 1}, black[4] = {0, 0, 0, 1};
    const int x = size / 2, y = height - size / 2, r = std::max(1, size / 16);
    // A black outline (the text drawn r px off in eight directions), then the text in white: it
    // reads over sky and over foliage alike.
    bool ok = true;
    for (int dy = -r; dy <= r; dy += r)
        for (int dx = -r; dx <= r; dx += r)
            if (dx != 0 || dy != 0) ok = ok && OIIO::ImageBufAlgo::render_text(buf, x + dx, y + dy, text, size, "DejaVuSans", black);
    ok = ok && OIIO::ImageBufAlgo::render_text(buf, x, y, text, size, "DejaVuSans", white);
    if (!ok)
        return Error{"", "burn-in", "cannot draw the burn-in text: " + buf.geterror() +
                                        " (it is drawn in DejaVu Sans: Debian's fonts-dejavu-core)"};
    return {};
}

GifTiming preview_gif_timing(double fps) {
    GifTiming t;
    if (!(fps > 0)) return t;
    t.every = std::max(1, static_cast<int>(std::ceil(2.0 * fps / 100.0 - 1e-9)));  // 100 k / fps >= 2
    t.delay_cs = static_cast<int>(std::min(65535.0, std::max(2.0, std::round(100.0 * t.every / fps))));
    return t;
}

Status write_preview_gif(const std::string& path, const std::vector<std::string>& pngs, double fps, int max_width,
                         GifTiming* timing) {
    if (pngs.empty()) return Error{path, "", "no preview frames to animate"};
    if (!(fps > 0) || max_width < 1) return Error{path, "", "the frame rate and width must be positive"};
    GifTiming plan = preview_gif_timing(fps);
    plan.frames = (static_cast<long>(pngs.size()) + plan.every - 1) / plan.every;
    if (timing) *timing = plan;
    // OpenImageIO 2.4 writes a delay of int(100 / FramesPerSecond) 1/100 s (no delay, and no loop,
    // when that is 0): a rate of 100 / (d + 0.5) gives exactly d.
    const auto gif_fps = static_cast<float>(100.0 / (plan.delay_cs + 0.5));
    if (Status s = make_parent_dirs(path); !s) return s;
    const std::string tmp = temporary_path_for(path);
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) return Error{path, "", "cannot create a GIF writer: " + OIIO::geterror()};
    auto fail = [&](const std::string& where, const std::string& why) -> Status {
        out->close();
        std::remove(tmp.c_str());
        return Error{path, where, why};
    };
    int w = 0, h = 0, src_w = 0, src_h = 0;
    for (std::size_t i = 0; i < pngs.size(); i += static_cast<std::size_t>(plan.every)) {
        OIIO::ImageBuf src(pngs[i]);
        if (!src.read(0, 0, true, OIIO::TypeDesc::UINT8) || src.nchannels() != 4)
            return fail("frame " + std::to_string(i) + " (" + pngs[i] + ")", "cannot read the preview PNG: " + src.geterror());
        if (i == 0) {
            src_w = src.spec().width, src_h = src.spec().height;
            w = std::min(max_width, src_w);
            h = std::max(1, static_cast<int>(std::lround(static_cast<double>(src_h) * w / src_w)));
        } else if (src.spec().width != src_w || src.spec().height != src_h) {
            return fail("frame " + std::to_string(i) + " (" + pngs[i] + ")", "its size differs from the first preview's");
        }
        // Straight RGBA over black, then filtered down (one thread: the same bytes every run).
        OIIO::ImageBuf flat;
        if (!OIIO::ImageBufAlgo::premult(flat, src, {}, 1))
            return fail("frame " + std::to_string(i), "cannot flatten the preview: " + flat.geterror());
        OIIO::ImageBuf small;
        if (w != src_w || h != src_h) {
            if (!OIIO::ImageBufAlgo::resize(small, flat, "", 0, OIIO::ROI(0, w, 0, h, 0, 1, 0, 4), 1))
                return fail("frame " + std::to_string(i), "cannot scale the preview: " + small.geterror());
        } else {
            small.copy(flat);
        }
        std::vector<unsigned char> rgb(static_cast<std::size_t>(w) * h * 3);
        small.get_pixels(OIIO::ROI(0, w, 0, h, 0, 1, 0, 3), OIIO::TypeDesc::UINT8, rgb.data());
        OIIO::ImageSpec spec(w, h, 3, OIIO::TypeDesc::UINT8);
        spec.attribute("FramesPerSecond", gif_fps);
        const bool opened = out->open(tmp, spec, i == 0 ? OIIO::ImageOutput::Create : OIIO::ImageOutput::AppendSubimage);
        if (!opened || !out->write_image(OIIO::TypeDesc::UINT8, rgb.data()))
            return fail("frame " + std::to_string(i), "cannot write the GIF: " + out->geterror());
    }
    if (!out->close()) {
        const std::string why = out->geterror();
        std::remove(tmp.c_str());
        return Error{path, "", "cannot write the GIF: " + why};
    }
    return commit_temporary(tmp, path);
}

Result<ImageRGBA> read_plate_composite(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
    if (!in) return Error{path, "", "cannot open the plate: " + OIIO::geterror()};
    const OIIO::ImageSpec& spec = in->spec();
    int idx[4] = {-1, -1, -1, -1};
    const char* names[4] = {"R", "G", "B", "A"};
    for (int c = 0; c < spec.nchannels; ++c)
        for (int k = 0; k < 4; ++k)
            if (spec.channelnames[static_cast<std::size_t>(c)] == names[k]) idx[k] = c;
    for (int k = 0; k < 4; ++k)
        if (idx[k] < 0) return Error{path, "composite part", std::string("has no ") + names[k] + " channel"};
    std::vector<float> all(static_cast<std::size_t>(spec.width) * spec.height * spec.nchannels);
    if (!in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, all.data()))
        return Error{path, "composite part", "cannot read its pixels: " + in->geterror()};
    // The display window (the canvas: a plate with overscan holds more); zero where the data
    // window does not reach.
    ImageRGBA im;
    im.width = spec.full_width;
    im.height = spec.full_height;
    im.pixels.assign(static_cast<std::size_t>(im.width) * im.height * 4, 0.0f);
    const auto nch = static_cast<std::size_t>(spec.nchannels);
    for (int y = 0; y < im.height; ++y)
        for (int x = 0; x < im.width; ++x) {
            const int dx = x + spec.full_x - spec.x, dy = y + spec.full_y - spec.y;
            if (dx < 0 || dy < 0 || dx >= spec.width || dy >= spec.height) continue;
            const std::size_t src = (static_cast<std::size_t>(dy) * spec.width + dx) * nch;
            for (int k = 0; k < 4; ++k)
                im.pixels[(static_cast<std::size_t>(y) * im.width + x) * 4 + static_cast<std::size_t>(k)] = all[src + static_cast<std::size_t>(idx[k])];
        }
    return im;
}

bool find_frame_token(const std::string& pattern, std::size_t& start, std::size_t& end) {
    // The last token in the pattern: '#' or '%' elsewhere (a folder "take#2", a name "p #3.####")
    // are the name's own characters.
    bool found = false;
    for (std::size_t i = 0; i < pattern.size(); ++i) {
        if (pattern[i] == '#') {
            std::size_t e = i;
            while (e < pattern.size() && pattern[e] == '#') ++e;
            start = i, end = e, found = true;
            i = e - 1;
        } else if (pattern[i] == '%') {
            std::size_t e = i + 1;
            while (e < pattern.size() && pattern[e] >= '0' && pattern[e] <= '9') ++e;
            if (e < pattern.size() && pattern[e] == 'd') start = i, end = e + 1, found = true;
        }
    }
    return found;
}

std::string with_frame_token(const std::string& pattern) {
    std::size_t a = 0, b = 0;
    if (find_frame_token(pattern, a, b)) return pattern;
    const auto dot = pattern.rfind('.');
    const auto slash = pattern.rfind('/');
    if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return pattern + ".####";
    return pattern.substr(0, dot) + ".####" + pattern.substr(dot);
}

std::string expand_frame_pattern(const std::string& given, int frame) {
    const std::string pattern = with_frame_token(given);
    std::size_t a = 0, b = 0;
    if (find_frame_token(pattern, a, b)) {
        // '#' x N as printf's %0Nd, so the two spellings name the same files: a negative frame
        // keeps its sign in front ("-001" for ####; zeros before it gave "00-1").
        int width = pattern[a] == '#' ? static_cast<int>(b - a) : 0;
        if (pattern[a] == '%' && b - a > 2) width = std::atoi(pattern.substr(a + 1, b - a - 2).c_str());
        const bool zeros = pattern[a] == '#' || (b - a > 2 && pattern[a + 1] == '0');
        char num[48];
        std::snprintf(num, sizeof num, zeros ? "%0*d" : "%*d", std::min(width, 16), frame);
        return pattern.substr(0, a) + num + pattern.substr(b);
    }
    return pattern;  // not reached: with_frame_token() gave it a token
}

std::string shutter_phrase(double angle_deg, double offset, int samples) {
    const std::string where = offset == 0    ? "centred on the frame"
                              : offset == 1  ? "opening on the frame"
                              : offset == -1 ? "closing on the frame"
                                             : "offset " + figure(offset, 3);
    return figure(angle_deg, 6) + " degree shutter (" + where + "), " + std::to_string(samples) + " samples";
}

}  // namespace dyntex
