// OpenColorIO behind dyntex's ColourConfig. Every OCIO exception is caught here and becomes an
// Error naming the config and the colour space.
#include "dyntex/formats/colour.hpp"

#include <OpenColorIO/OpenColorIO.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <unistd.h>

namespace OCIO = OCIO_NAMESPACE;

namespace dyntex {

struct ColourConfig::Impl {
    std::string path;
    OCIO::ConstConfigRcPtr config;
};

namespace {

#ifndef DYNTEX_DATA_DIR
#define DYNTEX_DATA_DIR ""
#endif

// Held while OCIO makes a processor. OpenColorIO 2.1 reads OCIO_OPTIMIZATION_FLAGS there
// (Processor::getOptimizedProcessor, through getDefaultCPUProcessor) into one process-wide
// static std::string and hands out its c_str(): two threads making processors at once (frames
// writing their previews or converting their plates in parallel) race on it, which
// ThreadSanitizer reports. Applying a processor needs no lock: OCIO's CPU processors are
// thread-safe.
std::mutex& ocio_processor_mutex() {
    static std::mutex m;
    return m;
}

Error colour_error(const std::string& config_path, const std::string& message) {
    return Error{config_path, "", message, 1};
}

std::string space_list(const OCIO::ConstConfigRcPtr& cfg) {
    std::string out;
    for (int i = 0; i < cfg->getNumColorSpaces(); ++i) {
        if (!out.empty()) out += ", ";
        out += std::string("'") + cfg->getColorSpaceNameByIndex(i) + "'";
    }
    return out;
}

/// Known primaries and white (CIE xy) by canonical space name.
struct Chroma {
    const char* name;
    std::array<float, 8> xy;
};
constexpr std::array<float, 8> kAP1 = {0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f};
constexpr std::array<float, 8> kAP0 = {0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.077f, 0.32168f, 0.33767f};
constexpr std::array<float, 8> kRec709 = {0.64f, 0.33f, 0.30f, 0.60f, 0.15f, 0.06f, 0.3127f, 0.3290f};
// CIE XYZ as OpenEXR spells it (ImfChromaticities.h): X, Y, Z at (1, 0), (0, 1), (0, 0), and
// the white of equal X, Y, Z at (1/3, 1/3).
constexpr std::array<float, 8> kXYZ = {1.0f, 0.0f, 0.0f, 1.0f, 0.0f, 0.0f, 1.0f / 3, 1.0f / 3};
constexpr Chroma kKnown[] = {
    {"ACEScg", kAP1},
    {"ACES2065-1", kAP0},
    {"Linear Rec.709 (sRGB)", kRec709},
    {"sRGB - Texture", kRec709},
    {"sRGB - Display", kRec709},
    {"Utility - Linear - sRGB", kRec709},
    {"Utility - sRGB - Texture", kRec709},
    {"lin_srgb", kRec709},
    {"CIE XYZ-D65", kXYZ},
};

bool is_linear_or_data(const OCIO::ConstColorSpaceRcPtr& cs) {
    if (cs->isData()) return true;
    const std::string enc = cs->getEncoding() ? cs->getEncoding() : "";
    return enc == "scene-linear" || enc == "data";
}

std::uint8_t to_u8(float v) {
    if (!(v > 0.0f)) return 0;  // also NaN
    if (v >= 1.0f) return 255;
    return static_cast<std::uint8_t>(std::lround(v * 255.0f));
}

}  // namespace

Result<ColourConfig> ColourConfig::load(const std::string& explicit_path) {
    std::string path = explicit_path;
    std::string origin = "--ocio-config / shot colour.ocio_config";
    if (path.empty()) {
        const char* env = std::getenv("OCIO");
        if (env && *env) {
            path = env;
            origin = "$OCIO";
        } else {
            path = std::string(DYNTEX_DATA_DIR) + "/config.ocio";
            origin = "dyntex's bundled config";
        }
    }
    std::error_code ec;
    // OpenColorIO's built-in configs ("ocio://cg-config-...") came with 2.2: CreateFromFile
    // takes them there; an older library is told of rather than "not found".
    const bool builtin = path.rfind("ocio://", 0) == 0;
#if OCIO_VERSION_HEX < 0x02020000
    if (builtin)
        return colour_error(path, std::string("OpenColorIO ") + OCIO::GetVersion() +
                                      " has no built-in configs (ocio://, from OpenColorIO 2.2): give the config's "
                                      ".ocio file (from " + origin + ")");
#endif
    if (!builtin && !std::filesystem::is_regular_file(path, ec))
        return colour_error(path, "OCIO config not found (from " + origin + ")");
    try {
        auto cfg = OCIO::Config::CreateFromFile(path.c_str());
        cfg->validate();
        auto impl = std::make_shared<Impl>();
        impl->path = path;
        impl->config = cfg;
        ColourConfig out;
        out.impl_ = std::move(impl);
        return out;
    } catch (const std::exception& e) {
        return colour_error(path, std::string("invalid OCIO config (from ") + origin + "): " + e.what());
    }
}

std::string ColourConfig::cache_id() const { return impl_ ? impl_->config->getCacheID() : std::string(); }

const std::string& ColourConfig::path() const {
    static const std::string empty;
    return impl_ ? impl_->path : empty;
}

bool ColourConfig::has_space(const std::string& name) const {
    if (!impl_ || name.empty()) return false;
    return impl_->config->getColorSpace(name.c_str()) != nullptr;  // names, aliases and roles
}

std::string ColourConfig::space_name(const std::string& name) const {
    if (!impl_ || name.empty()) return {};
    const OCIO::ConstColorSpaceRcPtr cs = impl_->config->getColorSpace(name.c_str());
    return cs ? std::string(cs->getName()) : std::string();
}

namespace {

Result<OCIO::ConstColorSpaceRcPtr> find_space(const ColourConfig::Impl* impl, const std::string& name) {
    if (!impl) return Error{"", "", "no OCIO config loaded", 1};
    auto cs = impl->config->getColorSpace(name.c_str());
    if (!cs)
        return colour_error(impl->path, "colour space '" + name + "' is not in this OCIO config (it has " +
                                            space_list(impl->config) + ")");
    return cs;
}

Result<OCIO::ConstCPUProcessorRcPtr> cpu_processor(const ColourConfig::Impl* impl, const std::string& from,
                                                   const std::string& to) {
    auto a = find_space(impl, from);
    if (!a) return a.error();
    auto b = find_space(impl, to);
    if (!b) return b.error();
    try {
        const std::lock_guard<std::mutex> lock(ocio_processor_mutex());
        return impl->config->getProcessor(a.value(), b.value())->getDefaultCPUProcessor();
    } catch (const std::exception& e) {
        return colour_error(impl->path, "cannot convert '" + from + "' to '" + to + "': " + e.what());
    }
}

/// Applies `p` to `count` packed RGB triples; `what` heads the error.
Status apply_rgb(const OCIO::ConstCPUProcessorRcPtr& p, float* rgb, std::size_t count, const std::string& config_path,
                 const std::string& what) {
    if (count == 0) return {};
    try {
        OCIO::PackedImageDesc desc(rgb, static_cast<long>(count), 1, 3);
        p->apply(desc);
    } catch (const std::exception& e) {
        return colour_error(config_path, what + ": " + e.what());
    }
    return {};
}

/// Applies `p` to straight RGBA pixels of a premultiplied image: unpremultiply, convert,
/// premultiply. Pixels with alpha 0 are converted as they are (emission-only / empty).
void apply_unpremultiplied(const OCIO::ConstCPUProcessorRcPtr& p, std::vector<float>& px, long w, long h) {
    const std::size_t n = px.size() / 4;
    for (std::size_t i = 0; i < n; ++i) {
        float* q = &px[i * 4];
        if (q[3] > 0.0f) {
            const float inv = 1.0f / q[3];
            q[0] *= inv, q[1] *= inv, q[2] *= inv;
        }
    }
    OCIO::PackedImageDesc desc(px.data(), w, h, 4);
    p->apply(desc);
    for (std::size_t i = 0; i < n; ++i) {
        float* q = &px[i * 4];
        if (q[3] > 0.0f) q[0] *= q[3], q[1] *= q[3], q[2] *= q[3];
    }
}

constexpr const char* kXyzRole = "cie_xyz_d65_interchange";

/// A processor from an ICC profile's device RGB to `to` (see convert_rgb_from_icc()). OCIO reads
/// profiles from files only, so the bytes go to a private temporary file for the time it takes.
Result<OCIO::ConstCPUProcessorRcPtr> icc_processor(const ColourConfig::Impl* impl, const std::vector<unsigned char>& icc,
                                                   const std::string& to) {
    if (!impl) return Error{"", "", "no OCIO config loaded", 1};
    if (icc.empty()) return colour_error(impl->path, "the ICC profile is empty");
    auto dst = find_space(impl, to);
    if (!dst) return dst.error();
    if (!impl->config->getColorSpace(kXyzRole))
        return colour_error(impl->path, std::string("the config has no '") + kXyzRole +
                                            "' role, which an embedded ICC profile is brought in through");
    // The name: this process, a call counter (threads never share a file) and the profile's bytes
    // (FNV-1a), so OCIO's file cache keyed by the path can never hand one profile's ops to another.
    static std::atomic<unsigned long> calls{0};
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char b : icc) h = (h ^ b) * 1099511628211ull;
    namespace fs = std::filesystem;
    const fs::path file = fs::temp_directory_path() / ("dyntex-" + std::to_string(::getpid()) + "-" +
                                                       std::to_string(calls.fetch_add(1)) + "-" + std::to_string(h) + ".icc");
    {
        std::ofstream out(file, std::ios::binary | std::ios::trunc);
        out.write(reinterpret_cast<const char*>(icc.data()), static_cast<std::streamsize>(icc.size()));
        if (!out) return colour_error(impl->path, "cannot write the ICC profile to " + file.string());
    }
    try {
        auto group = OCIO::GroupTransform::Create();
        auto ft = OCIO::FileTransform::Create();
        ft->setSrc(file.c_str());
        ft->setInterpolation(OCIO::INTERP_LINEAR);
        ft->setDirection(OCIO::TRANSFORM_DIR_INVERSE);  // OCIO's ICC "forward" is XYZ -> device
        group->appendTransform(ft);
        auto cs = OCIO::ColorSpaceTransform::Create();
        cs->setSrc(kXyzRole);
        cs->setDst(dst.value()->getName());
        group->appendTransform(cs);
        std::unique_lock<std::mutex> lock(ocio_processor_mutex());
        auto p = impl->config->getProcessor(group)->getDefaultCPUProcessor();
        lock.unlock();
        std::error_code ec;
        fs::remove(file, ec);
        return p;
    } catch (const std::exception& e) {
        std::error_code ec;
        fs::remove(file, ec);
        return colour_error(impl->path, std::string("cannot apply the embedded ICC profile: ") + e.what());
    }
}

}  // namespace

Status ColourConfig::convert_rgb_from_icc(float* rgb, std::size_t count, const std::vector<unsigned char>& icc,
                                          const std::string& to) const {
    auto p = icc_processor(impl_.get(), icc, to);
    if (!p) return p.error();
    return apply_rgb(p.value(), rgb, count, path(), "applying the embedded ICC profile");
}

Result<double> ColourConfig::icc_distance(const std::vector<unsigned char>& icc, const std::string& space) const {
    // 5 levels a channel: the greys, the primaries and secondaries, and mixes, in 0..1.
    std::vector<float> a;
    for (int r = 0; r < 5; ++r)
        for (int g = 0; g < 5; ++g)
            for (int b = 0; b < 5; ++b) a.insert(a.end(), {static_cast<float>(r) / 4.0f, static_cast<float>(g) / 4.0f, static_cast<float>(b) / 4.0f});
    std::vector<float> b = a;
    if (Status st = convert_rgb_from_icc(a.data(), a.size() / 3, icc, kXyzRole); !st) return st.error();
    if (Status st = convert_rgb(b.data(), b.size() / 3, space, kXyzRole); !st) return st.error();
    double d = 0;
    for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, std::abs(static_cast<double>(a[i]) - b[i]));
    return d;
}

bool ColourConfig::is_scene_linear(const std::string& name) const {
    auto cs = find_space(impl_.get(), name);
    return cs && is_linear_or_data(cs.value());
}

std::string ColourConfig::encoding_of(const std::string& name) const {
    auto cs = find_space(impl_.get(), name);
    if (!cs || !cs.value()->getEncoding()) return "";
    return cs.value()->getEncoding();
}

Status ColourConfig::convert(ImageRGBA& img, const std::string& from, const std::string& to) const {
    auto a = find_space(impl_.get(), from);
    if (!a) return a.error();
    auto b = find_space(impl_.get(), to);
    if (!b) return b.error();
    if (std::string(a.value()->getName()) == b.value()->getName() || img.pixels.empty()) return {};
    auto p = cpu_processor(impl_.get(), from, to);
    if (!p) return p.error();
    try {
        if (is_linear_or_data(a.value()) && is_linear_or_data(b.value())) {
            // Linear maps commute with premultiplication: convert the premultiplied values directly.
            OCIO::PackedImageDesc desc(img.pixels.data(), img.width, img.height, 4);
            p.value()->apply(desc);
        } else {
            apply_unpremultiplied(p.value(), img.pixels, img.width, img.height);
        }
    } catch (const std::exception& e) {
        return colour_error(path(), "converting '" + from + "' to '" + to + "': " + e.what());
    }
    return {};
}

Status ColourConfig::convert_rgb(float* rgb, std::size_t count, const std::string& from, const std::string& to) const {
    auto p = cpu_processor(impl_.get(), from, to);
    if (!p) return p.error();
    return apply_rgb(p.value(), rgb, count, path(), "converting '" + from + "' to '" + to + "'");
}

Result<std::array<float, 8>> ColourConfig::chromaticities(const std::string& space) const {
    auto cs = find_space(impl_.get(), space);
    if (!cs) return cs.error();
    const std::string canonical = cs.value()->getName();
    // Data (raw) has no primaries: its values are whatever they were (OCIO leaves data alone).
    if (cs.value()->isData())
        return colour_error(path(), "colour space '" + space + "' is data: it has no chromaticities");
    for (const auto& k : kKnown)
        if (canonical == k.name) return k.xy;
    for (std::size_t i = 0; i < cs.value()->getNumAliases(); ++i)
        for (const auto& k : kKnown)
            if (std::string(cs.value()->getAlias(i)) == k.name) return k.xy;
    // A space of some other config: send its primaries and white to ACES2065-1 (the
    // aces_interchange role) and read their xy through AP0's RGB->XYZ matrix. The white comes out
    // as the config adapts it, which is the best a config without chromaticity metadata tells.
    auto ref = find_space(impl_.get(), "aces_interchange");
    if (!ref) ref = find_space(impl_.get(), "ACES2065-1");
    if (!ref)
        return colour_error(path(), "cannot derive chromaticities of colour space '" + space +
                                        "': the config has no aces_interchange role");
    float rgb[12] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 1, 1, 1};
    if (auto st = convert_rgb(rgb, 4, space, ref.value()->getName()); !st) return st.error();
    // ACES AP0 RGB -> CIE XYZ (SMPTE ST 2065-1).
    const double m[9] = {0.9525523959, 0.0, 0.0000936786, 0.3439664498, 0.7281660966, -0.0721325464,
                         0.0, 0.0, 1.0088251844};
    std::array<float, 8> out{};
    for (int k = 0; k < 4; ++k) {
        const float* c = &rgb[k * 3];
        const double X = m[0] * c[0] + m[1] * c[1] + m[2] * c[2];
        const double Y = m[3] * c[0] + m[4] * c[1] + m[5] * c[2];
        const double Z = m[6] * c[0] + m[7] * c[1] + m[8] * c[2];
        const double s = X + Y + Z;
        if (std::abs(s) < 1e-12)
            return colour_error(path(), "cannot derive chromaticities of colour space '" + space + "'");
        out[static_cast<std::size_t>(2 * k)] = static_cast<float>(X / s);
        out[static_cast<std::size_t>(2 * k + 1)] = static_cast<float>(Y / s);
    }
    return out;
}

namespace {

Status to_rgba8(const OCIO::ConstCPUProcessorRcPtr& p, const ImageRGBA& img, const std::string& cfg_path,
                std::vector<unsigned char>& out, ColourConfig::Clipped* clipped = nullptr) {
    std::vector<float> px = img.pixels;
    const std::size_t n = px.size() / 4;
    for (std::size_t i = 0; i < n; ++i) {  // straight colour for the encoding
        float* q = &px[i * 4];
        if (q[3] > 0.0f) {
            const float inv = 1.0f / q[3];
            q[0] *= inv, q[1] *= inv, q[2] *= inv;
        }
    }
    try {
        if (n) {
            OCIO::PackedImageDesc desc(px.data(), img.width, img.height, 4);
            p->apply(desc);
        }
    } catch (const std::exception& e) {
        return colour_error(cfg_path, std::string("display conversion: ") + e.what());
    }
    out.resize(n * 4);
    for (std::size_t i = 0; i < n * 4; ++i) out[i] = to_u8(px[i]);
    if (clipped) {
        constexpr float kHalfCode = 0.5f / 255;
        *clipped = {};
        for (std::size_t i = 0; i < n; ++i) {
            const float* q = &px[i * 4];
            if (!(img.pixels[i * 4 + 3] > 0.0f)) continue;
            ++clipped->painted;
            const float lo = std::min({q[0], q[1], q[2]}), hi = std::max({q[0], q[1], q[2]});
            clipped->lo = std::min(clipped->lo, lo);
            clipped->hi = std::max(clipped->hi, hi);
            if (lo < -kHalfCode || hi > 1 + kHalfCode) ++clipped->clipped;
        }
    }
    return {};
}

}  // namespace

namespace {
// The CPU processor from colour space `from` to display/view (OCIO caches it per config).
// With `looks`, they replace the view's own (OCIO's LegacyViewingPipeline looks override).
Result<OCIO::ConstCPUProcessorRcPtr> display_processor(const ColourConfig::Impl* impl, const std::string& from,
                                                       const std::string& display, const std::string& view,
                                                       const std::string& looks = {}) {
    auto a = find_space(impl, from);
    if (!a) return a.error();
    try {
        const std::lock_guard<std::mutex> lock(ocio_processor_mutex());
        if (looks.empty())
            return impl->config->getProcessor(a.value()->getName(), display.c_str(), view.c_str(), OCIO::TRANSFORM_DIR_FORWARD)
                ->getDefaultCPUProcessor();
        auto dvt = OCIO::DisplayViewTransform::Create();
        dvt->setSrc(a.value()->getName());
        dvt->setDisplay(display.c_str());
        dvt->setView(view.c_str());
        auto pipeline = OCIO::LegacyViewingPipeline::Create();
        pipeline->setDisplayViewTransform(dvt);
        pipeline->setLooksOverrideEnabled(true);
        pipeline->setLooksOverride(looks.c_str());
        return pipeline->getProcessor(impl->config)->getDefaultCPUProcessor();
    } catch (const std::exception& e) {
        return Error{impl->path, looks.empty() ? "/colour/view" : "/colour/look",
                     "display '" + display + "' / view '" + view + "'" + (looks.empty() ? "" : " with look '" + looks + "'") +
                         " of the OCIO config " + impl->path + " cannot be applied to '" + from + "': " + e.what()};
    }
}

// The look names of an OCIO look list ("a, +b:-c" gives a, b, c).
std::vector<std::string> look_names(const std::string& looks) {
    std::vector<std::string> out;
    std::string cur;
    auto flush = [&] {
        const auto b = cur.find_first_not_of(" \t+-"), e = cur.find_last_not_of(" \t");
        if (b != std::string::npos && e != std::string::npos && e >= b) out.push_back(cur.substr(b, e - b + 1));
        cur.clear();
    };
    for (char ch : looks) {
        if (ch == ',' || ch == ':') flush();
        else cur += ch;
    }
    flush();
    return out;
}
}  // namespace

std::string ColourConfig::default_view(const std::string& display) const {
    const OCIO::ConstConfigRcPtr& cfg = impl_->config;
    for (int i = 0; i < cfg->getNumDisplays(); ++i)
        if (display == cfg->getDisplay(i)) return cfg->getDefaultView(display.c_str());
    return {};
}

Status ColourConfig::check_display_view(const std::string& display, const std::string& view, const std::string& from,
                                        const std::string& looks) const {
    auto quoted = [](int n, auto&& name) {
        std::string out;
        for (int i = 0; i < n; ++i) out += std::string(i ? ", '" : "'") + name(i) + "'";
        return out;
    };
    const OCIO::ConstConfigRcPtr& cfg = impl_->config;
    bool found = false;
    for (int i = 0; i < cfg->getNumDisplays() && !found; ++i) found = display == cfg->getDisplay(i);
    if (!found)
        return Error{path(), "/colour/display",
                     "display '" + display + "' is not in the OCIO config " + path() + " (displays: " +
                         quoted(cfg->getNumDisplays(), [&](int i) { return cfg->getDisplay(i); }) + ")"};
    const char* d = display.c_str();
    bool has_view = false;
    for (int i = 0; i < cfg->getNumViews(d) && !has_view; ++i) has_view = view == cfg->getView(d, i);
    if (!has_view)
        return Error{path(), "/colour/view",
                     "view '" + view + "' is not a view of display '" + display + "' in the OCIO config " + path() +
                         " (views: " + quoted(cfg->getNumViews(d), [&](int i) { return cfg->getView(d, i); }) + ")"};
    for (const std::string& look : look_names(looks))
        if (!cfg->getLook(look.c_str()))
            return Error{path(), "/colour/look",
                         "look '" + look + "' is not in the OCIO config " + path() + " (looks: " +
                             (cfg->getNumLooks() == 0 ? std::string("none")
                                                      : quoted(cfg->getNumLooks(), [&](int i) { return cfg->getLookNameByIndex(i); })) +
                             ")"};
    if (from.empty()) return {};
    auto p = display_processor(impl_.get(), from, display, view, looks);
    if (!p) return p.error();
    return {};
}

Status ColourConfig::to_display_rgba8(const ImageRGBA& img, const std::string& from, const std::string& display,
                                      const std::string& view, std::vector<unsigned char>& out,
                                      const std::string& looks) const {
    if (Status st = check_display_view(display, view, {}, looks); !st) return st;
    auto p = display_processor(impl_.get(), from, display, view, looks);
    if (!p) return p.error();
    return to_rgba8(p.value(), img, path(), out);
}

Status ColourConfig::to_srgb_texture_rgba8(const ImageRGBA& img, const std::string& from,
                                           std::vector<unsigned char>& out, Clipped* clipped) const {
    std::string target;
    for (const char* name : {"sRGB - Texture", "srgb_texture", "Utility - sRGB - Texture", "texture_paint"})
        if (has_space(name)) {
            target = name;
            break;
        }
    if (target.empty())
        return colour_error(path(), "this OCIO config has no sRGB texture space ('sRGB - Texture', 'srgb_texture' "
                                    "or role texture_paint)");
    auto p = cpu_processor(impl_.get(), from, target);
    if (!p) return p.error();
    return to_rgba8(p.value(), img, path(), out, clipped);
}

}  // namespace dyntex
