// Layer stacks from PSD, manifest or multi-part EXR -> premultiplied linear float in the working
// space. Decoding runs in a bounded child process (bounded_read.hpp); PSD structure that
// OpenImageIO does not expose comes from psd_scan.hpp.
#include "dyntex/formats/layer_stack_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <optional>
#include <set>

#include "bounded_read.hpp"
#include "dyntex/core/composite.hpp"
#include "psd_deep.hpp"
#include "psd_path.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "psd_scan.hpp"

namespace fs = std::filesystem;

namespace dyntex {

namespace {

using detail::RawSubimage;

int find_channel(const std::vector<std::string>& names, const char* want) {
    const std::string w(want);
    for (std::size_t i = 0; i < names.size(); ++i) {
        const std::string& n = names[i];
        if (n == w || (n.size() > w.size() && n.compare(n.size() - w.size() - 1, std::string::npos, "." + w) == 0))
            return static_cast<int>(i);
    }
    return -1;
}

/// Straight RGBA float of a decoded subimage (values as stored: encoded for integer files).
ImageRGBA to_rgba(const RawSubimage& s) {
    ImageRGBA img;
    img.width = s.width, img.height = s.height;
    const std::size_t n = static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height);
    img.pixels.assign(n * 4, 0.0f);
    const int nch = static_cast<int>(s.channels.size());
    int r = find_channel(s.channels, "R"), g = find_channel(s.channels, "G"), b = find_channel(s.channels, "B");
    int a = find_channel(s.channels, "A");
    const int y = find_channel(s.channels, "Y");
    if (r < 0 && g < 0 && b < 0) {
        if (y >= 0) r = g = b = y;
        else if (nch >= 3) r = 0, g = 1, b = 2;
        else if (nch >= 1) r = g = b = 0;
        if (a < 0 && (nch == 2 || nch == 4)) a = nch - 1;
    }
    const auto get = [&](std::size_t px, int c) -> float {
        if (c < 0) return 0.0f;
        const std::size_t i = px * static_cast<std::size_t>(nch) + static_cast<std::size_t>(c);
        return s.is_uint8 ? static_cast<float>(s.u8[i]) / 255.0f : s.f32[i];
    };
    for (std::size_t p = 0; p < n; ++p) {
        float* q = &img.pixels[p * 4];
        q[0] = get(p, r), q[1] = get(p, g), q[2] = get(p, b);
        q[3] = a >= 0 ? get(p, a) : 1.0f;
    }
    return img;
}

/// Paper 5.1: pixels within `tolerance` of the key colour (per channel, in the file's encoding)
/// are background: alpha 0.
void apply_key(ImageRGBA& img, const Background& bg) {
    if (!bg.key) return;
    for (std::size_t p = 0; p + 3 < img.pixels.size(); p += 4) {
        float* q = &img.pixels[p];
        if (std::abs(q[0] - bg.key_rgb[0]) <= bg.tolerance && std::abs(q[1] - bg.key_rgb[1]) <= bg.tolerance &&
            std::abs(q[2] - bg.key_rgb[2]) <= bg.tolerance)
            q[0] = q[1] = q[2] = q[3] = 0.0f;
    }
}

/// The ICC profile embedded with `s` that should decode its integer art instead of `declared`
/// (empty: use `declared`): when `allowed` (nothing names a space), OpenColorIO can apply it, and
/// it is not `declared` already (an sRGB profile is read as "sRGB - Texture"). What was decided
/// goes into `notes` (`where`: "" for the whole file, else "layer 'x'").
std::vector<unsigned char> embedded_profile(const RawSubimage& s, const ColourConfig& cc, const std::string& declared,
                                            bool allowed, const std::string& where, std::vector<std::string>& notes) {
    if (s.icc.empty()) return {};
    // Within this of `declared` (CIE XYZ, 0..1) over a grid of colours: the same space.
    constexpr double kSameSpace = 2e-3;
    const std::string label = s.icc_name.empty() ? "an ICC profile" : "ICC profile '" + s.icc_name + "'";
    const std::string who = where.empty() ? "the file" : where;
    Result<double> d = cc.icc_distance(s.icc, declared);
    if (!d) {
        // (OCIO's own message names a temporary file and the reader's internals.)
        notes.push_back(who + " embeds " + label + ", which OpenColorIO cannot apply (it reads RGB matrix/TRC "
                        "profiles only): read as '" + declared + "'");
        return {};
    }
    if (d.value() <= kSameSpace) return {};
    if (!allowed) {
        notes.push_back(who + " embeds " + label + ", which is not '" + declared + "': '" + declared +
                        "' is used, as the shot or manifest names it");
        return {};
    }
    notes.push_back(who + " embeds " + label + ", which is not '" + declared +
                    "': decoded through the profile (naming a colour space in the shot or manifest overrides it)");
    return s.icc;
}

/// Straight encoded pixels in an ICC profile's device RGB -> premultiplied `to`.
Status profile_to_working(ImageRGBA& img, const ColourConfig& cc, const std::vector<unsigned char>& profile,
                          const std::string& to) {
    const std::size_t n = img.pixels.size() / 4;
    std::vector<float> rgb(n * 3);
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) rgb[i * 3 + c] = img.pixels[i * 4 + c];
    if (Status st = cc.convert_rgb_from_icc(rgb.data(), n, profile, to); !st) return st;
    for (std::size_t i = 0; i < n; ++i) {
        float* q = &img.pixels[i * 4];
        for (int c = 0; c < 3; ++c) q[c] = rgb[i * 3 + c] * q[3];
    }
    return {};
}

/// Photoshop's clipping mask: `l` (premultiplied) shows only where `base` has alpha, scaled by it.
/// Nothing of it shows outside the base, so it takes the base's box: its cards are the base's
/// (build_cards), and so their texture coordinates stay inside its image (glTF and USD clamp a
/// texture at its edges, which would smear a tighter image's border over the rest of the base).
void clip_to(Layer& l, const Layer& base) {
    ImageRGBA out;
    out.width = base.image.width;
    out.height = base.image.height;
    out.pixels.assign(static_cast<std::size_t>(out.width) * static_cast<std::size_t>(out.height) * 4, 0.0f);
    for (int y = 0; y < out.height; ++y)
        for (int x = 0; x < out.width; ++x) {
            const int lx = x + base.x - l.x, ly = y + base.y - l.y;
            if (lx < 0 || ly < 0 || lx >= l.image.width || ly >= l.image.height) continue;
            const float a = base.image.at(x, y)[3];
            const float* q = l.image.at(lx, ly);
            float* d = out.at(x, y);
            for (int c = 0; c < 4; ++c) d[c] = q[c] * a;
        }
    l.image = std::move(out);
    l.x = base.x;
    l.y = base.y;
}

/// A layer's or group's user mask, ready to apply: values over its rectangle (canvas px), its
/// default colour outside, and its density.
struct UserMask {
    int left = 0, top = 0, width = 0, height = 0;
    std::vector<float> values;  // width * height, 0..1
    float outside = 1.0f;
    float density = 1.0f;
};

/// "<mask> is feathered by N px in Photoshop; it is applied unfeathered", when it is.
void feather_note(const std::string& mask, double feather_px, std::vector<std::string>& notes) {
    if (!(feather_px > 0)) return;
    char px[32];
    std::snprintf(px, sizeof px, "%.3g", feather_px);
    notes.push_back(mask + " is feathered by " + px + " px in Photoshop; it is applied unfeathered");
}

/// Record `rec`'s vector mask, parsed; nothing (and a note) when dyntex cannot read it, which
/// leaves the layer's pixels whole.
std::optional<detail::PsdVectorMask> read_vector_mask(const detail::PsdLayerRecord& rec, const std::string& where,
                                                      std::vector<std::string>& notes) {
    auto vm = detail::parse_psd_vector_mask(rec.vector_mask);
    if (vm) return std::move(vm.value());
    notes.push_back(where + " has a vector mask dyntex cannot read (" + vm.error().message + "); it is not applied");
    return std::nullopt;
}

/// Record `rec`'s user mask, decoded once; nothing when it has none or it is switched off (a
/// note then says so). Feathering is not applied (noted).
Result<std::optional<UserMask>> load_user_mask(const std::string& path, const detail::PsdScan& scan,
                                               const detail::PsdLayerRecord& rec, int depth, const std::string& where,
                                               std::vector<std::string>& notes) {
    const detail::PsdUserMask& m = rec.user_mask;
    if (!m.present) return std::optional<UserMask>{};
    if (m.disabled) {
        notes.push_back(where + " has a layer mask that is switched off; it is not applied");
        return std::optional<UserMask>{};
    }
    auto values = detail::decode_psd_user_mask(path, scan, rec, depth);
    if (!values) return values.error();
    feather_note(where + "'s layer mask", m.feather_px, notes);
    UserMask u;
    u.left = m.left;
    u.top = m.top;
    u.width = values->empty() ? 0 : m.right - m.left;
    u.height = values->empty() ? 0 : m.bottom - m.top;
    u.values = std::move(values.value());
    u.outside = static_cast<float>(m.default_colour) / 255.0f;
    u.density = static_cast<float>(m.density) / 255.0f;
    return std::optional<UserMask>(std::move(u));
}

/// Record `rec`'s vector mask as a mask over the canvas box [x0, x0 + w) x [y0, y0 + h), as
/// Photoshop composites it (the path's coverage, its density); nothing when Photoshop's stored
/// pixels already hold it or it is off (a note then says so):
/// - a shape or fill layer's pixels are drawn through the path already;
/// - a "real" user mask (channel -3, present when a vector mask is too) holds the user mask and
///   the vector mask combined, as psd-tools reads it, and a mask flagged as rendered from other
///   data is Photoshop's own rasterisation of the path: both are applied as the layer mask.
std::optional<UserMask> load_vector_mask(const detail::PsdScan& scan,
                                        const detail::PsdLayerRecord& rec, const std::string& where, int x0, int y0,
                                        int w, int h, std::vector<std::string>& notes) {
    if (!rec.has_vector_mask || rec.fill_content) return std::nullopt;
    const detail::PsdUserMask& um = rec.user_mask;
    if (um.present && !um.disabled && (um.channel == -3 || um.rendered)) return std::nullopt;
    const std::optional<detail::PsdVectorMask> vm = read_vector_mask(rec, where, notes);
    if (!vm) return std::nullopt;
    if (vm->disabled) {
        notes.push_back(where + " has a vector mask that is switched off; it is not applied");
        return std::nullopt;
    }
    feather_note(where + "'s vector mask", um.vector_feather_px, notes);
    UserMask u;
    u.left = x0;
    u.top = y0;
    u.width = std::max(0, w);
    u.height = std::max(0, h);
    u.values = detail::psd_vector_mask_coverage(*vm, scan.width, scan.height, x0, y0, u.width, u.height);
    u.outside = 1.0f;  // never looked up: the box is the masked pixels' own
    u.density = static_cast<float>(um.vector_density) / 255.0f;
    return u;
}

/// A solid colour fill's pixels (rec.solid_rgb), as integer art in 0..1 (straight RGBA): its colour
/// over the box its vector mask covers (the path's coverage as alpha), or over the canvas when it
/// has none (or one that is switched off); nothing when that covers no pixel.
std::optional<detail::RawSubimage> solid_fill_pixels(const detail::PsdScan& scan, const detail::PsdLayerRecord& rec,
                                                     const std::string& where, std::vector<std::string>& notes) {
    const int W = scan.width, H = scan.height;
    if (W <= 0 || H <= 0) return std::nullopt;
    std::vector<float> cov(static_cast<std::size_t>(W) * static_cast<std::size_t>(H), 1.0f);
    if (rec.has_vector_mask) {
        const std::optional<detail::PsdVectorMask> vm = read_vector_mask(rec, where, notes);
        if (!vm) return std::nullopt;
        if (!vm->disabled) cov = detail::psd_vector_mask_coverage(*vm, W, H, 0, 0, W, H);
    }
    int x0 = W, y0 = H, x1 = 0, y1 = 0;
    for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x)
            if (cov[static_cast<std::size_t>(y) * W + x] > 0) x0 = std::min(x0, x), x1 = std::max(x1, x + 1), y0 = std::min(y0, y), y1 = std::max(y1, y + 1);
    if (x1 <= x0 || y1 <= y0) return std::nullopt;
    detail::RawSubimage s;
    s.name = rec.name;
    s.x = x0, s.y = y0, s.width = x1 - x0, s.height = y1 - y0;
    s.full_width = W, s.full_height = H;
    s.channels = {"R", "G", "B", "A"};
    s.f32.resize(static_cast<std::size_t>(s.width) * static_cast<std::size_t>(s.height) * 4);
    for (int y = y0; y < y1; ++y)
        for (int x = x0; x < x1; ++x) {
            float* p = &s.f32[(static_cast<std::size_t>(y - y0) * static_cast<std::size_t>(s.width) + static_cast<std::size_t>(x - x0)) * 4];
            for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(rec.fill_rgb[c] / 255.0);
            p[3] = cov[static_cast<std::size_t>(y) * W + x];
        }
    return s;
}

/// The mask on `l` (premultiplied): every channel times the mask's value at the pixel's canvas
/// position, with Photoshop's density (m' = 1 - density (1 - m)).
void apply_user_mask(Layer& l, const UserMask& m) {
    for (int y = 0; y < l.image.height; ++y)
        for (int x = 0; x < l.image.width; ++x) {
            const int mx = l.x + x - m.left, my = l.y + y - m.top;
            const bool in = mx >= 0 && my >= 0 && mx < m.width && my < m.height;
            const float v = in ? m.values[static_cast<std::size_t>(my) * static_cast<std::size_t>(m.width) + static_cast<std::size_t>(mx)] : m.outside;
            const float k = 1.0f - m.density * (1.0f - v);
            if (k == 1.0f) continue;
            float* q = l.image.at(x, y);
            for (int c = 0; c < 4; ++c) q[c] *= k;
        }
}

/// Every blend mode's name, for a message: "normal, multiply, ...".
std::string blend_mode_list() {
    std::string out;
    for (int m = 0; m < kBlendModeCount; ++m)
        out += (m ? ", " : "") + std::string(blend_mode_name(static_cast<BlendMode>(m)));
    return out;
}

/// The BlendMode of Photoshop's four-character blend key, if dyntex draws it.
std::optional<BlendMode> blend_of_key(const std::string& key) {
    if (key == "norm") return BlendMode::Normal;
    if (key == "mul ") return BlendMode::Multiply;
    if (key == "scrn") return BlendMode::Screen;
    if (key == "lddg") return BlendMode::Add;
    if (key == "dark") return BlendMode::Darken;
    if (key == "lite") return BlendMode::Lighten;
    if (key == "over") return BlendMode::Overlay;
    if (key == "sLit") return BlendMode::SoftLight;
    if (key == "hLit") return BlendMode::HardLight;
    if (key == "div ") return BlendMode::ColorDodge;
    if (key == "idiv") return BlendMode::ColorBurn;
    if (key == "lbrn") return BlendMode::LinearBurn;
    if (key == "diff") return BlendMode::Difference;
    if (key == "smud") return BlendMode::Exclusion;
    if (key == "fsub") return BlendMode::Subtract;
    if (key == "vLit") return BlendMode::VividLight;
    if (key == "lLit") return BlendMode::LinearLight;
    if (key == "pLit") return BlendMode::PinLight;
    if (key == "hMix") return BlendMode::HardMix;
    if (key == "fdiv") return BlendMode::Divide;
    if (key == "hue ") return BlendMode::Hue;
    if (key == "sat ") return BlendMode::Saturation;
    if (key == "colr") return BlendMode::Color;
    if (key == "lum ") return BlendMode::Luminosity;
    if (key == "dkCl") return BlendMode::DarkerColor;
    if (key == "lgCl") return BlendMode::LighterColor;
    return std::nullopt;
}

/// The file's own flattened picture against its layers as read (masks, clipping, opacity, blend
/// modes), both composited where Photoshop blends (`blend_space`: the art's encoding, or linear
/// light for 32-bit files): where they differ, something of the painting is not in the layers
/// (layer effects, adjustment layers, vector masks on pixel layers, unsupported blend modes), so
/// the rest plate will not look like the painting. A note says how much differs and where.
/// Photoshop flattens a document without transparency onto white, so the layers are too when
/// the picture is opaque everywhere; other painting programs flatten onto black, which is tried
/// when white does not match.
Status check_flattened(LayerStack& stack, const ColourConfig& cc, const std::string& blend_space) {
    const ImageRGBA& file_picture = stack.composite;
    const auto npx = static_cast<std::size_t>(stack.canvas_width) * static_cast<std::size_t>(stack.canvas_height);
    if (file_picture.width != stack.canvas_width || file_picture.height != stack.canvas_height || npx == 0) return {};
    ImageRGBA ref = file_picture;
    const bool convert = blend_space != stack.working_space;
    if (convert)
        if (Status st = cc.convert(ref, stack.working_space, blend_space); !st) return st;
    // A picture opaque everywhere over layers that are not: Photoshop flattened them onto white,
    // and blended them with it (a screen or add layer over the white is white).
    bool opaque = true;
    for (std::size_t i = 0; i < npx && opaque; ++i) opaque = ref.pixels[i * 4 + 3] >= 0.999f;
    // The layers composited onto a backdrop of colour `matte` (alpha 1) or, without one, onto
    // transparency. Layer by layer, so that only one converted copy is held at a time (a
    // painting's layers can be gigabytes).
    auto composite = [&](std::optional<float> matte, ImageRGBA& ours) -> Status {
        ours.width = stack.canvas_width;
        ours.height = stack.canvas_height;
        ours.pixels.assign(npx * 4, matte ? *matte : 0.0f);
        if (matte)
            for (std::size_t i = 0; i < npx; ++i) ours.pixels[i * 4 + 3] = 1.0f;
        Layer enc;
        Status failed;
        composite_stack(stack, ours, [&](std::size_t i) -> const Layer* {
            if (!convert || !failed) return nullptr;
            enc = stack.layers[i];
            if (Status st = cc.convert(enc.image, stack.working_space, blend_space); !st) {
                failed = st;
                enc.visible = false;
            }
            return &enc;
        });
        return failed;
    };
    constexpr float kTolerance = 3.0f / 255;  // the file's 8-bit rounding and blend-space subtleties
    struct Differences {
        std::size_t count = 0;
        float worst = 0;
        int wx = 0, wy = 0, x0 = 0, y0 = 0, x1 = -1, y1 = -1;
    };
    const int W = stack.canvas_width, H = stack.canvas_height;
    auto differences = [&](const ImageRGBA& ours) {
        Differences r;
        r.x0 = W, r.y0 = H;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                const float* a = ours.at(x, y);
                const float* b = ref.at(x, y);
                float d = 0;
                for (int c = 0; c < 4; ++c) {
                    const float dc = std::abs(a[c] - b[c]);
                    if (dc <= kTolerance || dc <= d) continue;
                    // An anti-aliased edge (vector masks, shapes): Photoshop's coverage of a pixel
                    // the edge crosses is its own, not ours. Where the difference is within the
                    // range of our picture around the pixel (3 x 3), it is that edge, not
                    // something missing.
                    float lo = a[c], hi = a[c];
                    for (int ny = std::max(0, y - 1); ny <= std::min(H - 1, y + 1); ++ny)
                        for (int nx = std::max(0, x - 1); nx <= std::min(W - 1, x + 1); ++nx) {
                            const float v = ours.at(nx, ny)[c];
                            lo = std::min(lo, v), hi = std::max(hi, v);
                        }
                    if (b[c] >= lo - kTolerance && b[c] <= hi + kTolerance && hi - lo > 0.25f) continue;
                    d = dc;
                }
                if (d <= kTolerance) continue;
                ++r.count;
                if (d > r.worst) r.worst = d, r.wx = x, r.wy = y;
                r.x0 = std::min(r.x0, x), r.y0 = std::min(r.y0, y), r.x1 = std::max(r.x1, x), r.y1 = std::max(r.y1, y);
            }
        return r;
    };
    // A few stray pixels are not worth a word.
    auto matches = [&](const Differences& d) { return d.count * 1000 <= npx; };
    ImageRGBA ours;
    if (Status st = composite(opaque ? std::optional<float>(1.0f) : std::nullopt, ours); !st) return st;
    Differences diff = differences(ours);
    if (!matches(diff) && opaque) {
        if (Status st = composite(0.0f, ours); !st) return st;
        if (Differences on_black = differences(ours); on_black.count < diff.count) diff = on_black;
    }
    if (matches(diff)) return {};
    char share[32];
    std::snprintf(share, sizeof share, "%.1f", 100.0 * static_cast<double>(diff.count) / static_cast<double>(npx));
    stack.notes.push_back("the layers do not add up to the file's flattened picture: " + std::string(share) +
                          " % of the canvas differs, by up to " + std::to_string(static_cast<int>(std::lround(diff.worst * 255))) +
                          "/255 (at " + std::to_string(diff.wx) + "," + std::to_string(diff.wy) + "; within " +
                          std::to_string(diff.x0) + "," + std::to_string(diff.y0) + "-" + std::to_string(diff.x1 + 1) + "," +
                          std::to_string(diff.y1 + 1) +
                          "), so the rest plate will not look like the painting. Likely: layer effects, adjustment "
                          "layers, vector masks or blend modes dyntex does not draw (rasterise or merge them in Photoshop), "
                          "or a file saved without Maximize Compatibility");
    return {};
}

/// Straight encoded pixels -> premultiplied `to`.
Status straight_to_working(ImageRGBA& img, const ColourConfig& cc, const std::string& from, const std::string& to,
                           bool already_premultiplied) {
    if (!already_premultiplied)
        for (std::size_t p = 0; p + 3 < img.pixels.size(); p += 4) {
            float* q = &img.pixels[p];
            q[0] *= q[3], q[1] *= q[3], q[2] *= q[3];
        }
    return cc.convert(img, from, to);
}

Status check_spaces(const ColourConfig& cc, const LayerReadOptions& opt, const std::string& file) {
    for (const std::string* s : {&opt.colorspace, &opt.working_space})
        if (!cc.has_space(*s))
            return Error{file, "", "colour space '" + *s + "' is not in the OCIO config " + cc.path()};
    return {};
}

/// Space of decoded data: float files are scene-linear (the working space unless they say),
/// integer files are in the declared encoding.
std::string data_space(const RawSubimage& s, const ColourConfig& cc, const std::string& declared,
                       const std::string& working, bool declared_explicitly) {
    if (declared_explicitly) return declared;
    if (s.float_data) return (!s.colorspace.empty() && cc.has_space(s.colorspace)) ? s.colorspace : working;
    return declared;
}

}  // namespace

Result<LayerStack> read_psd(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) return Error{path, "", "file not found"};
    if (auto st = check_spaces(cc, opt, path); !st) return st.error();
    auto scanned = detail::scan_psd(path);
    if (!scanned) return scanned.error();
    const detail::PsdScan& scan = scanned.value();
    if (scan.mode != 3 && scan.mode != 1)
        return Error{path, "header",
                     "colour mode " + detail::psd_mode_name(scan.mode) +
                         " is not supported (only RGB and grayscale): convert the document to RGB Color and save again"};
    if (scan.depth != 8 && scan.depth != 16 && scan.depth != 32)
        return Error{path, "header", std::to_string(scan.depth) + "-bit channels are not supported (8, 16 or 32)"};
    const auto zip_refusal = [&](const std::string& where, int c) {
        return Error{path, where,
                     detail::psd_compression_name(c) + "-compressed channel data, which OpenImageIO 2.4's PSD reader "
                     "cannot decode: save the file with RLE compression (Photoshop: Maximize Compatibility), or as 8 "
                     "bits/channel, or export the layers to files (a layer manifest)"};
    };
    if (scan.composite_compression >= 2) return zip_refusal("composite image", scan.composite_compression);
    for (const auto& r : scan.records)
        for (int c : r.compression)
            if (c >= 2) return zip_refusal("layer '" + r.name + "'", c);
    // A 16- or 32-bit file's layers are in its 'Lr16' / 'Lr32' block, which OIIO skips, and OIIO
    // gives a grayscale file's layers zero alpha: those are decoded here (psd_deep), and OIIO reads
    // only the flattened picture.
    const bool deep = scan.depth > 8 && scan.deep_depth == scan.depth && scan.deep_records_ok && !scan.deep_records.empty();
    const bool own8 = scan.depth == 8 && scan.mode == 1 && scan.records_ok && !scan.records.empty();
    const std::vector<detail::PsdLayerRecord>& records = deep ? scan.deep_records : scan.records;

    auto raw = detail::read_image_file_bounded(path, opt.timeout_s, own8,
                                               opt.through_image_cache ? detail::ReadPath::ImageCache
                                                                       : detail::ReadPath::ImageInput);
    if (!raw) return raw.error();
    auto& subs = raw->subimages;
    if (subs.empty()) return Error{path, "", "the file has no image in it"};
    if ((deep || own8) && subs.size() == 1) {
        auto layers = detail::decode_psd_layers(path, scan, records, deep ? scan.deep_depth : 8);
        if (!layers) return layers.error();
        for (auto& l : layers.value()) subs.push_back(std::move(l));
    }
    if (scan.depth > 8 && subs.size() == 1 && scan.deep_layer_block)
        return Error{path, "",
                     std::to_string(scan.depth) + "-bit PSD: its layers are stored in the file's Lr" +
                         std::to_string(scan.depth) + " block, which OpenImageIO 2.4 skips, so only the flattened "
                         "composite would arrive. Convert it to 8 bits/channel, or export the layers to files and "
                         "use a layer manifest"};

    LayerStack stack;
    const RawSubimage& comp = subs[0];
    // A 32-bit file is linear light, and Photoshop blends it so: it keeps the linear space when
    // the caller asks for the art's encoded space (colour.blend "painting").
    const std::string& working =
        comp.float_data && !opt.float_working_space.empty() ? opt.float_working_space : opt.working_space;
    stack.working_space = working;
    stack.canvas_width = comp.full_width > 0 ? comp.full_width : comp.width;
    stack.canvas_height = comp.full_height > 0 ? comp.full_height : comp.height;
    // The ICC profile the file embeds (OIIO gives it with the composite).
    const std::vector<unsigned char> profile =
        comp.float_data ? std::vector<unsigned char>{} : embedded_profile(comp, cc, opt.colorspace, opt.embedded_profile, "", stack.notes);
    const auto convert = [&](const RawSubimage& s, const std::string& layer) -> Result<ImageRGBA> {
        ImageRGBA img = to_rgba(s);
        apply_key(img, opt.background);
        if (!profile.empty() && !s.float_data) {
            if (Status st = profile_to_working(img, cc, profile, working); !st)
                return Error{path, layer, st.error().message};
            return img;
        }
        const std::string from = s.float_data ? (cc.has_space("lin_rec709") ? "lin_rec709" : working)
                                              : opt.colorspace;  // Photoshop's 32-bit mode is linear
        if (auto st = straight_to_working(img, cc, from, working, false); !st)
            return Error{path, layer, st.error().message};
        return img;
    };
    auto composite = convert(comp, "composite");
    if (!composite) return composite.error();
    stack.composite = std::move(composite.value());

    const bool aligned = (deep || scan.records_ok) && records.size() + 1 == subs.size();  // (deep: its records parsed)
    if (subs.size() > 1 && !aligned)
        stack.notes.push_back("layer flags could not be matched to the decoded layers: visibility and opacity are "
                              "taken as shown and fully opaque");
    if (subs.size() == 1) {
        Layer l;
        l.name = "Background";
        l.image = stack.composite;
        stack.layers.push_back(std::move(l));
        stack.notes.push_back("the file has no layers: its flattened picture is used as one layer 'Background'");
        return stack;
    }

    // Groups: in bottom->top order a group starts with its end-marker record ("</Layer group>",
    // 'lsct' type 3) and ends with the record that carries its name (type 1 or 2).
    std::vector<std::vector<std::size_t>> open_groups;
    long clip_base = -1;  // stack index of the latest unclipped layer: what a clipping mask clips to
    const int mask_depth = deep ? scan.deep_depth : 8;  // sample size of the records' mask channels
    for (std::size_t i = 1; i < subs.size(); ++i) {
        const RawSubimage& s = subs[i];
        const detail::PsdLayerRecord* rec = aligned ? &records[i - 1] : nullptr;
        const std::string name = (rec && rec->unicode_name) ? rec->name : s.name;
        const bool empty = s.width <= 0 || s.height <= 0;
        const bool opens = rec ? rec->section == 3 : (empty && s.name == "</Layer group>");
        const bool closes = rec ? (rec->section == 1 || rec->section == 2) : (empty && !open_groups.empty());
        if (opens) {
            open_groups.emplace_back();
            continue;
        }
        if (closes) {
            if (open_groups.empty()) {
                stack.notes.push_back("group '" + name + "' closes a group that never opened; ignored");
                continue;
            }
            std::vector<std::size_t> members = std::move(open_groups.back());
            open_groups.pop_back();
            // A group that is not "pass through" composites its layers on their own first, then
            // combines the result with what is below by its mode.
            const bool isolated = rec && rec->blend != "pass";
            const std::optional<BlendMode> group_blend = isolated ? blend_of_key(rec->blend) : BlendMode::Normal;
            if (!group_blend)
                stack.notes.push_back("group '" + name + "' uses blend mode '" + rec->blend + "'; it is drawn with normal blending");
            // A group's mask masks each of its layers (as it masks the group's composite).
            std::optional<UserMask> group_mask;
            if (rec) {
                auto gm = load_user_mask(path, scan, *rec, mask_depth, "group '" + name + "'", stack.notes);
                if (!gm) return gm.error();
                group_mask = std::move(gm.value());
            }
            // A group's vector mask, over the box of its layers.
            std::optional<UserMask> group_vmask;
            if (rec && rec->has_vector_mask && !members.empty()) {
                int bx0 = std::numeric_limits<int>::max(), by0 = bx0, bx1 = std::numeric_limits<int>::min(), by1 = bx1;
                for (std::size_t m : members) {
                    const Layer& l = stack.layers[m];
                    bx0 = std::min(bx0, l.x), by0 = std::min(by0, l.y);
                    bx1 = std::max(bx1, l.x + l.image.width), by1 = std::max(by1, l.y + l.image.height);
                }
                group_vmask = load_vector_mask(scan, *rec, "group '" + name + "'", bx0, by0, bx1 - bx0, by1 - by0, stack.notes);
            }
            // A faded or isolated group composites as one picture (LayerGroup): its layers are the
            // stack's last ones, pushed in order, so they are one run of indices. An isolated group
            // that is normal and opaque and holds only normal layers and groups is the same as
            // its layers passing through ("over" is associative), so it is not kept.
            if (!members.empty()) {
                const auto [lo, hi] = std::minmax_element(members.begin(), members.end());
                const int first = static_cast<int>(*lo), last = static_cast<int>(*hi);
                bool plain_inside = true;
                for (LayerGroup& inner : stack.groups)  // groups inside this one, named so far from it down
                    if (inner.first >= first && inner.last <= last) {
                        inner.name = name + "/" + inner.name;
                        plain_inside = plain_inside && inner.blend == BlendMode::Normal;
                    }
                for (std::size_t m : members) plain_inside = plain_inside && stack.layers[m].blend == BlendMode::Normal;
                const bool faded = rec && rec->opacity < 255;
                const BlendMode mode = group_blend.value_or(BlendMode::Normal);
                if (faded || (isolated && (mode != BlendMode::Normal || !plain_inside))) {
                    LayerGroup g;
                    g.name = name;
                    g.first = first;
                    g.last = last;
                    g.opacity = static_cast<float>(rec->opacity) / 255.0f;
                    g.isolated = isolated;
                    g.blend = mode;
                    stack.groups.push_back(std::move(g));
                }
            }
            for (std::size_t m : members) {
                Layer& l = stack.layers[m];
                l.group_path = l.group_path.empty() ? name : name + "/" + l.group_path;
                if (rec) {
                    l.visible = l.visible && !rec->hidden;
                    l.opacity *= static_cast<float>(rec->opacity) / 255.0f;
                    if (group_mask) apply_user_mask(l, *group_mask);
                    if (group_vmask) apply_user_mask(l, *group_vmask);
                }
            }
            if (!open_groups.empty())
                open_groups.back().insert(open_groups.back().end(), members.begin(), members.end());
            continue;
        }
        const std::string where = "layer '" + name + "'";
        // A solid colour shape or fill layer saved without pixels (a 32-bit file's shape layers)
        // is drawn from its colour, through its vector mask.
        std::optional<RawSubimage> drawn;
        if (empty && rec && rec->fill_content && rec->solid_rgb) {
            drawn = solid_fill_pixels(scan, *rec, where, stack.notes);
            if (drawn) stack.notes.push_back(where + " has no stored pixels: drawn from its solid colour" +
                                             (rec->has_vector_mask ? " through its vector mask" : ""));
        }
        if (empty && !drawn) {
            stack.notes.push_back(where + " skipped: it has no pixels (an adjustment, fill or empty layer)");
            continue;
        }
        const RawSubimage& src = drawn ? *drawn : s;
        auto img = convert(src, where);
        if (!img) return img.error();
        Layer l;
        l.name = name;
        l.x = src.x, l.y = src.y;
        l.image = std::move(img.value());
        if (rec) {
            l.visible = !rec->hidden;
            // Fill opacity scales the layer's own pixels; dyntex draws no layer effects, so the two multiply.
            l.opacity = static_cast<float>(rec->opacity) / 255.0f * (static_cast<float>(rec->fill_opacity) / 255.0f);
            // Photoshop's keys for the modes the renderer has (BlendMode); others are drawn normally.
            const std::optional<BlendMode> mode = blend_of_key(rec->blend);
            l.blend = mode.value_or(BlendMode::Normal);
            if (!mode) stack.notes.push_back(where + " uses blend mode '" + rec->blend + "'; it is drawn with normal blending");
            // Photoshop blends the encoded values of 8- and 16-bit art, and 32-bit art linearly.
            if (l.blend != BlendMode::Normal && !comp.float_data && cc.is_scene_linear(working))
                stack.notes.push_back(where + " blends by " + blend_mode_name(l.blend) +
                                      ", in linear light (Photoshop blends the encoded values: screen, add and the "
                                      "contrast and colour modes can look different, multiply nearly the same; "
                                      "colour.blend \"painting\" in the shot blends as Photoshop does)");
            auto mask = load_user_mask(path, scan, *rec, mask_depth, where, stack.notes);
            if (!mask) return mask.error();
            if (mask.value()) apply_user_mask(l, *mask.value());
            if (rec->has_effects)
                stack.notes.push_back(where + " has layer effects (a layer style: shadows, strokes, glows ...), which "
                                      "dyntex does not draw; to keep them, rasterise the style into the layer in "
                                      "Photoshop (Layer > Rasterize > Layer Style)");
            // A pixel layer's vector mask: its path's coverage (a shape or fill layer's stored
            // pixels are drawn through it already).
            if (auto vm = load_vector_mask(scan, *rec, where, l.x, l.y, l.image.width, l.image.height, stack.notes))
                apply_user_mask(l, *vm);
            if (rec->clipped) {
                // A clipping mask shows only over its base, the nearest unclipped layer below: its
                // pixels take the base's alpha here, at rest, and build_cards draws it on the base's
                // card mesh (unless the rig gives it bones of its own), so it stays inside the base
                // as the base moves.
                if (clip_base < 0) {
                    stack.notes.push_back(where + " is a clipping mask with no layer below it; drawn as an ordinary layer");
                } else {
                    const Layer& base = stack.layers[static_cast<std::size_t>(clip_base)];
                    clip_to(l, base);
                    l.visible = l.visible && base.visible;
                    l.clip_base = static_cast<int>(clip_base);
                    stack.notes.push_back(where + " is clipped to '" + base.name + "': it takes the base's alpha and moves "
                                          "with the base, unless the rig gives it bones of its own");
                }
            }
        }
        if (!rec || !rec->clipped) clip_base = static_cast<long>(stack.layers.size());
        if (!open_groups.empty()) open_groups.back().push_back(stack.layers.size());
        stack.layers.push_back(std::move(l));
    }
    if (!open_groups.empty()) stack.notes.push_back("a layer group is never closed; its layers are kept at the top level");
    // Rigs and plates name layers by name, and Photoshop lets two layers share one (often in
    // different groups: "tree_a/leaves", "tree_b/leaves"). The bottom one keeps it; each further
    // one, bottom to top, becomes "<name> #2", "#3", ... (a name no other layer has), so every
    // layer can be rigged and gets its own part.
    {
        std::set<std::string> taken;
        for (const auto& l : stack.layers) taken.insert(l.name);
        std::set<std::string> seen;
        for (auto& l : stack.layers) {
            if (seen.insert(l.name).second) continue;
            const std::string base = l.name;
            std::string name;
            for (int k = 2; name.empty() || taken.count(name); ++k) name = base + " #" + std::to_string(k);
            stack.notes.push_back("layer '" + base + "'" + (l.group_path.empty() ? "" : " in group '" + l.group_path + "'") +
                                  " shares its name with a layer below it: it is called '" + name +
                                  "' here (rename it in the painting to choose its name)");
            l.name = name;
            taken.insert(name);
            seen.insert(name);
        }
    }
    if (stack.layers.empty())
        return Error{path, "", "no layer with pixels (every layer is empty, an adjustment or a fill)"};
    if (opt.check_flattened && scan.has_real_merged_data)
        if (Status st = check_flattened(stack, cc, comp.float_data ? stack.working_space : opt.colorspace); !st)
            return Error{path, "", st.error().message};
    return stack;
}

Result<LayerStack> read_layer_manifest(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt) {
    auto doc = read_json_file(path);
    if (!doc) return doc.error();
    if (auto st = validate_against_schema(doc.value(), "layers", path); !st) return st.error();
    const nlohmann::json& j = doc.value();
    if (auto st = check_spaces(cc, opt, path); !st) return st.error();
    const fs::path dir = fs::path(path).parent_path();
    LayerStack stack;
    stack.working_space = opt.working_space;
    stack.canvas_width = j["canvas"][0].get<int>();
    stack.canvas_height = j["canvas"][1].get<int>();
    const bool doc_space = j.contains("colorspace");
    const std::string declared = j.value("colorspace", opt.colorspace);
    if (!cc.has_space(declared))
        return Error{path, "/colorspace", "colour space '" + declared + "' is not in the OCIO config " + cc.path()};
    const auto& layers = j["layers"];
    for (std::size_t i = 0; i < layers.size(); ++i) {
        const auto& e = layers[i];
        const std::string ptr = "/layers/" + std::to_string(i);
        Layer l;
        l.name = e["name"].get<std::string>();
        for (std::size_t k = 0; k < i; ++k)
            if (layers[k]["name"].get<std::string>() == l.name)
                return Error{path, ptr + "/name", "'" + l.name + "' is also the name of /layers/" + std::to_string(k) +
                                                     ": rigs and plates name layers by it, so each needs its own"};
        const std::string file = (dir / e["file"].get<std::string>()).lexically_normal().string();
        std::error_code ec;
        if (!fs::is_regular_file(file, ec)) return Error{path, ptr + "/file", "file not found: " + file};
        auto raw = detail::read_image_file_bounded(file, opt.timeout_s, true);
        if (!raw) return Error{path, ptr + " (layer '" + l.name + "')", raw.error().to_string()};
        if (raw->subimages.empty()) return Error{path, ptr + "/file", "no image in " + file};
        const RawSubimage& s = raw->subimages[0];
        const bool own = e.contains("colorspace");
        const std::string cs = data_space(s, cc, own ? e["colorspace"].get<std::string>() : declared, opt.working_space,
                                          own || (doc_space && !s.float_data));
        if (!cc.has_space(cs))
            return Error{path, ptr + "/colorspace", "colour space '" + cs + "' is not in the OCIO config " + cc.path()};
        ImageRGBA img = to_rgba(s);
        apply_key(img, opt.background);
        const std::vector<unsigned char> profile =
            s.float_data ? std::vector<unsigned char>{}
                         : embedded_profile(s, cc, cs, opt.embedded_profile && !own && !doc_space, "layer '" + l.name + "'",
                                            stack.notes);
        if (!profile.empty()) {
            if (Status st = profile_to_working(img, cc, profile, opt.working_space); !st)
                return Error{path, ptr, st.error().message};
        } else if (auto st = straight_to_working(img, cc, cs, opt.working_space, raw->format == "openexr"); !st) {
            return Error{path, ptr, st.error().message};
        }
        l.image = std::move(img);
        l.x = e.value("x", 0);
        l.y = e.value("y", 0);
        l.visible = e.value("visible", true);
        l.opacity = e.value("opacity", 1.0f);
        const std::string blend = e.value("blend", std::string("normal"));
        if (!blend_mode_from_name(blend, l.blend))
            return Error{path, ptr + "/blend", "'" + blend + "' is not a blend mode dyntex draws (" + blend_mode_list() + ")"};
        l.group_path = e.value("group", std::string());
        stack.layers.push_back(std::move(l));
    }
    return stack;
}

Result<LayerStack> read_multipart_exr(const std::string& path, const ColourConfig& cc, const LayerReadOptions& opt) {
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) return Error{path, "", "file not found"};
    if (auto st = check_spaces(cc, opt, path); !st) return st.error();
    auto raw = detail::read_image_file_bounded(path, opt.timeout_s, false);
    if (!raw) return raw.error();
    if (raw->format != "openexr")
        return Error{path, "", "not an OpenEXR file (OpenImageIO reads it as '" + raw->format + "')"};
    LayerStack stack;
    // Parts are linear light: they keep the linear space when asked (LayerReadOptions).
    const std::string& working = opt.float_working_space.empty() ? opt.working_space : opt.float_working_space;
    stack.working_space = working;
    const auto& subs = raw->subimages;
    if (subs.empty()) return Error{path, "", "the file has no parts"};
    stack.canvas_width = subs[0].full_width;
    stack.canvas_height = subs[0].full_height;
    for (std::size_t i = 0; i < subs.size(); ++i) {
        const RawSubimage& s = subs[i];
        const std::string name = s.name.empty() ? "part" + std::to_string(i) : s.name;
        const std::string where = "part " + std::to_string(i) + " ('" + name + "')";
        // Parts are scene-linear already; their header may name the space.
        const std::string cs = (!s.colorspace.empty() && cc.has_space(s.colorspace)) ? s.colorspace : working;
        ImageRGBA img = to_rgba(s);
        if (auto st = straight_to_working(img, cc, cs, working, true); !st)
            return Error{path, where, st.error().message};
        if (name == "composite" || name == "rgba") {
            stack.composite = std::move(img);
            continue;
        }
        if (s.width <= 0 || s.height <= 0) {
            stack.notes.push_back(where + " skipped: it has no pixels");
            continue;
        }
        Layer l;
        l.name = name;
        l.x = s.x, l.y = s.y;
        l.image = std::move(img);
        stack.layers.push_back(std::move(l));
    }
    if (stack.layers.empty()) return Error{path, "", "no layer parts (only a composite)"};
    return stack;
}

Result<LayerStack> load_layer_stack(const ShotData& shot, const ColourConfig& cc, bool check_flattened) {
    // Layers are blended, filtered and composited in the working space, so it must be linear
    // light. A space that declares no encoding (older configs) is taken at its word. (With
    // colour.blend "painting" the layers stay in their own encoded space instead, by request.)
    if (const std::string enc = cc.encoding_of(shot.working_space);
        !shot.blend_painting && !enc.empty() && !cc.is_scene_linear(shot.working_space))
        return Error{shot.shot_file, "/colour/working_space",
                     "colour space '" + shot.working_space + "' is not scene-linear (its OCIO encoding is '" + enc +
                         "'): layers are blended and filtered in the working space, so it must be linear light"};
    // The shot names the art's space: an unknown one is the shot's error, not the painting's.
    if (shot.layer_colorspace_set && !cc.has_space(shot.layer_colorspace))
        return Error{shot.shot_file, "/layer_colorspace",
                     "colour space '" + shot.layer_colorspace + "' is not in the OCIO config " + cc.path()};
    LayerReadOptions opt;
    opt.colorspace = shot.layer_colorspace;
    opt.embedded_profile = !shot.layer_colorspace_set;
    opt.working_space = shot.blend_painting ? shot.layer_colorspace : shot.working_space;
    if (shot.blend_painting) opt.float_working_space = shot.working_space;  // 32-bit art blends linearly
    opt.background = shot.background;
    opt.check_flattened = check_flattened;
    switch (shot.layer_source) {
        case LayerSource::Psd: return read_psd(shot.layers_path, cc, opt);
        case LayerSource::Manifest: return read_layer_manifest(shot.layers_path, cc, opt);
        case LayerSource::MultipartExr: return read_multipart_exr(shot.layers_path, cc, opt);
    }
    return Error{shot.shot_file, "/layers", "unknown layer source"};
}

}  // namespace dyntex
