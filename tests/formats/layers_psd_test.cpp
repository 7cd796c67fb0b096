// PSD reader on real files (psd-tools' test suite, made by Photoshop and GIMP): every file either
// loads with the right layers or is refused with a clear message, in bounded time.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>
#include <sys/stat.h>
#include <zlib.h>

#include <array>
#include <bit>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>

#include "../../formats/layers/src/bounded_read.hpp"
#include "../../formats/layers/src/psd_deep.hpp"
#include "dyntex/core/composite.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/psd_writer.hpp"
#include "dyntex/render/test_scene.hpp"
#include "bundled_colour.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

const fs::path kPsdDir = fs::path(DYNTEX_SHARED_DIR) / "testdata" / "psd-tools";

const ColourConfig& cc() { return test::bundled_colour_config(); }

Result<LayerStack> load(const std::string& name, LayerReadOptions opt = {}) {
    return read_psd((kPsdDir / name).string(), cc(), opt);
}

fs::path scratch() {
    auto d = fs::path(DYNTEX_BINARY_DIR) / "layers_psd_test";
    fs::create_directories(d);
    return d;
}

std::string bytes_of(const fs::path& p) {
    std::ifstream f(p, std::ios::binary);
    return {std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::string& b) { std::ofstream(p, std::ios::binary) << b; }

std::uint32_t be32(const std::string& d, std::size_t at) {
    std::uint32_t v = 0;
    for (int i = 0; i < 4; ++i) v = (v << 8) | static_cast<unsigned char>(d[at + i]);
    return v;
}

struct Expect {
    std::string name, group;
    int w, h, x, y;
    bool visible = true;
};

void expect_layers(const LayerStack& s, const std::vector<Expect>& want) {
    ASSERT_EQ(s.layers.size(), want.size());
    for (std::size_t i = 0; i < want.size(); ++i) {
        const Layer& l = s.layers[i];
        SCOPED_TRACE("layer " + std::to_string(i) + " '" + want[i].name + "'");
        EXPECT_EQ(l.name, want[i].name);
        EXPECT_EQ(l.group_path, want[i].group);
        EXPECT_EQ(l.image.width, want[i].w);
        EXPECT_EQ(l.image.height, want[i].h);
        EXPECT_EQ(l.x, want[i].x);
        EXPECT_EQ(l.y, want[i].y);
        EXPECT_EQ(l.visible, want[i].visible);
        EXPECT_EQ(l.image.pixels.size(), static_cast<std::size_t>(want[i].w) * want[i].h * 4);
    }
}

bool any_note(const LayerStack& s, const std::string& text) {
    for (const auto& n : s.notes)
        if (n.find(text) != std::string::npos) return true;
    return false;
}

}  // namespace

// Each file: loads (premultiplied, finite, alpha in 0..1, non-empty layers) or is refused with
// a message that names the file and says why. The refusals are exactly the files this
// OpenImageIO cannot deliver faithfully.
TEST(LayersPsd, EveryRealFileLoadsOrIsRefusedClearly) {
    const std::map<std::string, std::string> refused = {
        // (Its layers: an empty one, and a gradient fill whose 16-bit record holds no pixels, only
        // its mask: nothing painted.)
        {"colormodes__4x4_16bit_rgb.psd", "no layer with pixels"},
        // (transparentbg.psd, a 32-bit file whose one layer is a shape without stored pixels,
        // loads: it is drawn from its colour and path, PsdPath.ShapeLayerWithoutPixels...)
        {"colormodes__4x4_8bit_cmyk.psd", "CMYK"},
        {"colormodes__4x4_8bit_lab.psd", "Lab"},
    };
    int files = 0;
    for (const auto& e : fs::directory_iterator(kPsdDir)) {
        if (e.path().extension() != ".psd") continue;
        ++files;
        const std::string name = e.path().filename().string();
        SCOPED_TRACE(name);
        LayerReadOptions opt;
        opt.timeout_s = 30;
        auto r = read_psd(e.path().string(), cc(), opt);
        if (auto it = refused.find(name); it != refused.end()) {
            ASSERT_FALSE(r.is_ok());
            EXPECT_EQ(r.error().exit_code, 1);
            EXPECT_NE(r.error().to_string().find(e.path().string()), std::string::npos);
            EXPECT_NE(r.error().message.find(it->second), std::string::npos) << r.error().message;
            continue;
        }
        ASSERT_TRUE(r.is_ok()) << r.error().to_string();
        EXPECT_GT(r->canvas_width, 0);
        EXPECT_GT(r->canvas_height, 0);
        EXPECT_EQ(r->working_space, "ACEScg");
        ASSERT_FALSE(r->layers.empty());
        for (const auto& l : r->layers) {
            EXPECT_GT(l.image.width, 0) << l.name;
            EXPECT_GT(l.image.height, 0) << l.name;
            EXPECT_FALSE(l.name.empty());
            for (std::size_t p = 0; p < l.image.pixels.size(); p += 4) {
                const float* q = &l.image.pixels[p];
                ASSERT_TRUE(std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2])) << l.name;
                ASSERT_GE(q[3], 0.0f);
                ASSERT_LE(q[3], 1.0f);
                if (q[3] == 0.0f) {
                    ASSERT_EQ(q[0] * q[0] + q[1] * q[1] + q[2] * q[2], 0.0f) << "premultiplied";
                }
            }
        }
    }
    EXPECT_EQ(files, 24);
}

TEST(LayersPsd, TwoLayersNamesSizesOrigins) {
    auto r = load("2layers.psd");
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->canvas_width, 101);
    EXPECT_EQ(r->canvas_height, 55);
    expect_layers(*r, {{"Фон", "", 101, 55, 0, 0}, {"Слой", "", 85, 46, 8, 4}});
    EXPECT_EQ(r->composite.width, 101);
}

TEST(LayersPsd, GroupsAndHiddenLayers) {
    auto g = load("group.psd");
    ASSERT_TRUE(g.is_ok()) << g.error().to_string();
    expect_layers(*g, {{"Background", "", 100, 200, 0, 0}, {"Shape 1", "Group 1", 41, 74, 25, 24}});

    auto h = load("hidden-layer.psd");
    ASSERT_TRUE(h.is_ok());
    expect_layers(*h, {{"Background", "", 100, 150, 0, 0}, {"Shape 1", "", 48, 49, 20, 5},
                       {"Shape 2", "", 59, 17, 20, 58, false}});

    // A hidden group hides its layers.
    auto hg = load("hidden-groups.psd");
    ASSERT_TRUE(hg.is_ok());
    expect_layers(*hg, {{"Background", "", 100, 200, 0, 0}, {"Shape 1", "Group 1", 55, 54, 25, 34, false},
                        {"Shape 2", "Group 2", 43, 62, 40, 72}});

    // Negative origins, layers inside a group, adjustment layers skipped with a note.
    auto st = load("semi-transparent-layers.psd");
    ASSERT_TRUE(st.is_ok());
    expect_layers(*st, {{"Background", "", 100, 100, 0, 0}, {"Rectangle 1", "grp1", 115, 52, -7, 50},
                        {"Layer 1", "grp1", 70, 70, 14, 15}});
    auto adj = load("adjustments__huesaturation_colorize_rgb.psd");
    ASSERT_TRUE(adj.is_ok());
    ASSERT_EQ(adj->layers.size(), 5u);
    EXPECT_EQ(adj->layers[0].name, "orion");
    EXPECT_EQ(adj->layers[0].x, -5);
    EXPECT_EQ(adj->layers[0].y, -2);
    EXPECT_EQ(adj->layers[4].name, "Layer 8 copy 3");
    EXPECT_EQ(adj->layers[4].group_path, "color palettes");
    EXPECT_TRUE(any_note(*adj, "'Hue/Saturation 1' skipped"));

    // An empty layer and an empty group give no layer, the empty one a note.
    auto el = load("empty-layer.psd");
    ASSERT_TRUE(el.is_ok());
    expect_layers(*el, {{"Background", "", 100, 150, 0, 0}, {"normal", "group", 16, 16, 36, 57}});
    EXPECT_TRUE(any_note(*el, "'empty' skipped"));
}

TEST(LayersPsd, UnicodeNamesOpacityAndBlendNotes) {
    // OIIO gives '?' for this name; the layer's 'luni' record has the real one.
    auto r = load("layer-name-emoji.psd");
    ASSERT_TRUE(r.is_ok());
    ASSERT_EQ(r->layers.size(), 1u);
    EXPECT_EQ(r->layers[0].name, "\xF0\x9F\x91\xBD");  // U+1F47D
    EXPECT_NEAR(r->layers[0].opacity, 128.0f / 255.0f, 1e-6);
    // Its blend key is Linear Dodge ('lddg', as psd-tools reads it): the renderer's add.
    EXPECT_EQ(r->layers[0].blend, BlendMode::Add);
    EXPECT_TRUE(any_note(*r, "blends by add, in linear light"));

    // Opacity 171 and fill opacity 171 ('iOpa'), as psd-tools reads them: without layer effects
    // Photoshop draws the layer at their product.
    auto o = load("opacity-fill.psd");
    ASSERT_TRUE(o.is_ok());
    ASSERT_EQ(o->layers.size(), 1u);
    EXPECT_NEAR(o->layers[0].opacity, (171.0f / 255.0f) * (171.0f / 255.0f), 1e-6);
}

TEST(LayersPsd, TransparentGimpFile) {
    auto r = load("transparentbg-gimp.psd");
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->canvas_width, 40);
    expect_layers(*r, {{"Фон", "", 40, 40, 0, 0}});
    int clear = 0, opaque = 0;
    const auto& px = r->layers[0].image.pixels;
    for (std::size_t p = 3; p < px.size(); p += 4) clear += px[p] == 0.0f, opaque += px[p] == 1.0f;
    EXPECT_GT(clear, 0);
    EXPECT_GT(opaque, 0);
}

TEST(LayersPsd, FlatFileBecomesOneBackgroundLayer) {
    auto r = load("0layers.psd");
    ASSERT_TRUE(r.is_ok());
    expect_layers(*r, {{"Background", "", 1600, 1200, 0, 0}});
    EXPECT_TRUE(any_note(*r, "no layers"));
}

// The load conversion (sRGB 8-bit straight -> premultiplied ACEScg) inverted by the texture
// encoding gives back the file's own bytes, read independently with OIIO.
TEST(LayersPsd, PixelsMatchTheFileThroughTheColourPipeline) {
    auto r = load("2layers.psd");
    ASSERT_TRUE(r.is_ok());
    const Layer& top = r->layers[1];
    std::vector<unsigned char> enc;
    ASSERT_TRUE(cc().to_srgb_texture_rgba8(top.image, "ACEScg", enc).is_ok());

    OIIO::ImageSpec cfg;
    cfg.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open((kPsdDir / "2layers.psd").string(), &cfg);
    ASSERT_TRUE(in);
    ASSERT_TRUE(in->seek_subimage(2, 0));
    const auto spec = in->spec();
    ASSERT_EQ(spec.nchannels, 4);
    std::vector<unsigned char> file(spec.image_pixels() * 4);
    ASSERT_TRUE(in->read_image(2, 0, 0, 4, OIIO::TypeDesc::UINT8, file.data()));
    ASSERT_EQ(file.size(), enc.size());
    int compared = 0;
    for (std::size_t p = 0; p < file.size(); p += 4) {
        EXPECT_EQ(enc[p + 3], file[p + 3]);
        if (file[p + 3] < 16) continue;  // colour of nearly clear pixels is not recoverable in 8 bits
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(enc[p + c], file[p + c], 1) << p;
        ++compared;
    }
    EXPECT_GT(compared, 100);

    // A single opaque layer equals the file's composite.
    auto one = load("1layer.psd");
    ASSERT_TRUE(one.is_ok());
    ASSERT_EQ(one->layers[0].image.pixels.size(), one->composite.pixels.size());
    for (std::size_t i = 0; i < one->composite.pixels.size(); ++i)
        ASSERT_NEAR(one->layers[0].image.pixels[i], one->composite.pixels[i], 1e-6);
}

TEST(LayersPsd, KeyColourBecomesTransparent) {
    auto plain = load("2layers.psd");
    ASSERT_TRUE(plain.is_ok());
    // The background layer's top-left pixel colour, in the file's 8-bit encoding.
    std::vector<unsigned char> enc;
    ASSERT_TRUE(cc().to_srgb_texture_rgba8(plain->layers[0].image, "ACEScg", enc).is_ok());
    LayerReadOptions opt;
    opt.background.key = true;
    for (int c = 0; c < 3; ++c) opt.background.key_rgb[c] = enc[c] / 255.0f;
    opt.background.tolerance = 0.5f / 255.0f;
    auto keyed = load("2layers.psd", opt);
    ASSERT_TRUE(keyed.is_ok());
    const auto& k = keyed->layers[0].image;
    int cleared = 0, kept = 0;
    for (std::size_t p = 0; p < enc.size(); p += 4) {
        const bool match = enc[p] == enc[0] && enc[p + 1] == enc[1] && enc[p + 2] == enc[2];
        ASSERT_EQ(k.pixels[p + 3], match ? 0.0f : 1.0f) << p;
        (match ? cleared : kept)++;
    }
    EXPECT_GT(cleared, 0);
    EXPECT_GT(kept, 0);
}

TEST(LayersPsd, TruncatedUnsupportedCompressionAndNotAPsd) {
    const auto d = scratch();
    const std::string src = bytes_of(kPsdDir / "2layers.psd");
    for (std::size_t cut : {std::size_t(20), src.size() / 2, src.size() - 100}) {
        const auto p = d / ("cut" + std::to_string(cut) + ".psd");
        write_bytes(p, src.substr(0, cut));
        auto r = read_psd(p.string(), cc(), {});
        ASSERT_FALSE(r.is_ok()) << cut;
        EXPECT_EQ(r.error().file, p.string());
        EXPECT_NE(r.error().message.find("truncated"), std::string::npos) << r.error().to_string();
    }
    // Composite compression set to ZIP (2): header 26 bytes, then three length-prefixed sections.
    std::string zip = src;
    std::size_t at = 26;
    for (int s = 0; s < 3; ++s) at += 4 + be32(zip, at);
    ASSERT_EQ(zip[at], 0);
    ASSERT_EQ(zip[at + 1], 1);  // RLE in the original
    zip[at + 1] = 2;
    write_bytes(d / "zip.psd", zip);
    auto z = read_psd((d / "zip.psd").string(), cc(), {});
    ASSERT_FALSE(z.is_ok());
    EXPECT_NE(z.error().message.find("ZIP"), std::string::npos) << z.error().to_string();
    zip[at + 1] = 9;
    write_bytes(d / "bad.psd", zip);
    auto b = read_psd((d / "bad.psd").string(), cc(), {});
    ASSERT_FALSE(b.is_ok());
    EXPECT_NE(b.error().message.find("compression 9"), std::string::npos) << b.error().to_string();

    write_bytes(d / "text.psd", "this is not a Photoshop file at all\n");
    auto t = read_psd((d / "text.psd").string(), cc(), {});
    ASSERT_FALSE(t.is_ok());
    EXPECT_NE(t.error().message.find("not a Photoshop file"), std::string::npos);
    auto m = read_psd((d / "missing.psd").string(), cc(), {});
    ASSERT_FALSE(m.is_ok());
    EXPECT_NE(m.error().message.find("not found"), std::string::npos);
}

// Time bound: a read that blocks inside OIIO (a FIFO nobody writes: open() never returns) is
// stopped at the deadline with a clear message; the spinning file through the ImageCache path
// (the one oiiotool takes) returns too.
TEST(LayersPsd, ReadsAreBoundedInTime) {
    const auto fifo = scratch() / "blocked.psd";
    fs::remove(fifo);
    ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
    auto r = detail::read_image_file_bounded(fifo.string(), 1.0, false);
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().message.find("did not finish within 1 s"), std::string::npos) << r.error().to_string();
    fs::remove(fifo);

    LayerReadOptions opt;
    opt.through_image_cache = true;
    opt.timeout_s = 10;
    auto s = load("adjustments__huesaturation_colorize_rgb.psd", opt);
    if (s.is_ok()) EXPECT_EQ(s->layers.size(), 5u);
    else EXPECT_NE(s.error().message.find("did not finish"), std::string::npos) << s.error().to_string();
}

TEST(LayersPsd, UnknownColourSpaceIsAnError) {
    LayerReadOptions opt;
    opt.colorspace = "Adobe RGB";
    auto r = load("2layers.psd", opt);
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().message.find("'Adobe RGB'"), std::string::npos);
}

TEST(LayersPsd, ShotDispatch) {
    ShotData shot;
    shot.layer_source = LayerSource::Psd;
    shot.layers_path = (kPsdDir / "group.psd").string();
    shot.working_space = "lin_rec709";
    auto r = load_layer_stack(shot, cc());
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->working_space, "lin_rec709");
    EXPECT_EQ(r->layers.size(), 2u);
}

namespace {

// The ICC profile (image resource 1039) inside PSD bytes: its offset and size.
std::pair<std::size_t, std::size_t> icc_resource(const std::string& d) {
    std::size_t p = 26;
    p += 4 + be32(d, p);                  // colour mode data
    const std::size_t end = p + 4 + be32(d, p);
    p += 4;
    while (p + 12 <= end && d.compare(p, 4, "8BIM") == 0) {
        const unsigned id = (static_cast<unsigned char>(d[p + 4]) << 8) | static_cast<unsigned char>(d[p + 5]);
        std::size_t q = p + 6;
        const std::size_t name_len = static_cast<unsigned char>(d[q]);
        q += (name_len + 2) & ~std::size_t{1};  // Pascal string, padded to even
        const std::size_t size = be32(d, q);
        q += 4;
        if (id == 1039) return {q, size};
        p = q + ((size + 1) & ~std::size_t{1});
    }
    return {0, 0};
}

void put_be32(std::string& d, std::size_t at, std::uint32_t v) {
    for (int i = 0; i < 4; ++i) d[at + i] = static_cast<char>((v >> (24 - 8 * i)) & 0xffu);
}

// Adobe RGB (1998)'s colorants, adapted to the ICC's D50 PCS (as its own profile holds them).
constexpr double kAdobeColorants[3][3] = {{0.60974, 0.31111, 0.01947}, {0.20528, 0.62567, 0.06087}, {0.14919, 0.06322, 0.74457}};

// semi-transparent-layers.psd (white, a green rectangle, a soft red disc) with its embedded sRGB
// profile's colorants (rXYZ, gXYZ, bXYZ) replaced by Adobe RGB's: a profile with the sRGB curve
// and wider primaries. Returns the file's path.
fs::path wide_gamut_copy() {
    std::string d = bytes_of(kPsdDir / "semi-transparent-layers.psd");
    const auto [at, size] = icc_resource(d);
    EXPECT_GT(size, 132u);
    const std::uint32_t tags = be32(d, at + 128);
    int patched = 0;
    for (std::uint32_t t = 0; t < tags; ++t) {
        const std::size_t e = at + 132 + 12 * t;
        const std::string sig = d.substr(e, 4);
        const int k = sig == "rXYZ" ? 0 : sig == "gXYZ" ? 1 : sig == "bXYZ" ? 2 : -1;
        if (k < 0) continue;
        const std::size_t data = at + be32(d, e + 4);
        EXPECT_EQ(d.substr(data, 4), "XYZ ");
        for (int c = 0; c < 3; ++c)
            put_be32(d, data + 8 + 4 * c, static_cast<std::uint32_t>(static_cast<std::int32_t>(std::lround(kAdobeColorants[k][c] * 65536.0))));
        ++patched;
    }
    EXPECT_EQ(patched, 3);
    // One file per test: ctest runs the tests that use it in parallel processes.
    const fs::path out = scratch() / ("semi_transparent_adobe_primaries_" +
                                      std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + ".psd");
    write_bytes(out, d);
    return out;
}

double srgb_decode(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }

// CIE XYZ D65 of 8-bit (r, g, b) under the wide-gamut profile, in closed form: the sRGB curve, the
// Adobe colorants (D50), then Bradford to D65 (the matrix OpenColorIO's ICC reader uses).
std::array<float, 3> wide_gamut_xyz65(int r, int g, int b) {
    constexpr double kBradford[3][3] = {{0.955509474537, -0.023074829492, 0.063312392987},
                                        {-0.028327238868, 1.00994465504, 0.021055592145},
                                        {0.012329273379, -0.020536209966, 1.33072998567}};
    const double lin[3] = {srgb_decode(r / 255.0), srgb_decode(g / 255.0), srgb_decode(b / 255.0)};
    double xyz50[3] = {0, 0, 0};
    for (int k = 0; k < 3; ++k)
        for (int c = 0; c < 3; ++c) xyz50[c] += kAdobeColorants[k][c] * lin[k];
    std::array<float, 3> out{};
    for (int c = 0; c < 3; ++c)
        out[c] = static_cast<float>(kBradford[c][0] * xyz50[0] + kBradford[c][1] * xyz50[1] + kBradford[c][2] * xyz50[2]);
    return out;
}

}  // namespace

TEST(LayersPsd, EmbeddedSrgbProfileReadsAsSrgbTexture) {
    // group.psd embeds "sRGB IEC61966-2.1": the same as the declared space, so no note and the
    // same pixels as ignoring the profile.
    auto with = load("group.psd");
    LayerReadOptions off;
    off.embedded_profile = false;
    auto without = load("group.psd", off);
    ASSERT_TRUE(with && without);
    EXPECT_FALSE(any_note(*with, "ICC"));
    ASSERT_EQ(with->layers.size(), without->layers.size());
    for (std::size_t l = 0; l < with->layers.size(); ++l) EXPECT_EQ(with->layers[l].image.pixels, without->layers[l].image.pixels);

    // The profile against the bundled config's spaces (CIE XYZ over a grid of colours).
    std::string d = bytes_of(kPsdDir / "group.psd");
    const auto [at, size] = icc_resource(d);
    const std::vector<unsigned char> icc(d.begin() + static_cast<long>(at), d.begin() + static_cast<long>(at + size));
    auto same = cc().icc_distance(icc, "sRGB - Texture");
    ASSERT_TRUE(same) << same.error().to_string();
    EXPECT_LT(same.value(), 2e-3);
    auto other = cc().icc_distance(icc, "lin_rec709");
    ASSERT_TRUE(other);
    EXPECT_GT(other.value(), 0.1);
}

TEST(LayersPsd, EmbeddedWideGamutProfileDecodesTheArt) {
    const fs::path file = wide_gamut_copy();
    auto r = read_psd(file.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(any_note(*r, "decoded through the profile")) << (r->notes.empty() ? "" : r->notes[0]);
    // Closed form for every opaque pixel of the green rectangle (wide_gamut_xyz65), then the
    // config's XYZ-D65 -> ACEScg.
    OIIO::ImageSpec cfg;
    cfg.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(file.string(), &cfg);
    ASSERT_TRUE(in);
    const auto rect = std::find_if(r->layers.begin(), r->layers.end(), [](const Layer& l) { return l.name == "Rectangle 1"; });
    ASSERT_NE(rect, r->layers.end());
    const Layer& top = *rect;
    int sub = -1;
    for (int s = 1; in->seek_subimage(s, 0); ++s)
        if (in->spec().get_string_attribute("oiio:subimagename") == top.name) sub = s;
    ASSERT_GT(sub, 0) << top.name;
    ASSERT_TRUE(in->seek_subimage(sub, 0));
    const OIIO::ImageSpec spec = in->spec();
    ASSERT_EQ(spec.nchannels, 4);
    std::vector<unsigned char> px(spec.image_pixels() * 4);
    ASSERT_TRUE(in->read_image(sub, 0, 0, 4, OIIO::TypeDesc::UINT8, px.data()));
    ASSERT_EQ(px.size(), top.image.pixels.size());
    std::vector<float> want, got;
    for (std::size_t p = 0; p < px.size(); p += 4) {
        if (px[p + 3] != 255) continue;
        for (float v : wide_gamut_xyz65(px[p], px[p + 1], px[p + 2])) want.push_back(v);
        for (int c = 0; c < 3; ++c) got.push_back(top.image.pixels[p + c]);
    }
    ASSERT_GT(want.size(), 300u);
    ASSERT_TRUE(cc().convert_rgb(want.data(), want.size() / 3, "cie_xyz_d65_interchange", "ACEScg"));
    double worst = 0;
    for (std::size_t i = 0; i < want.size(); ++i) worst = std::max(worst, std::abs(double(want[i]) - got[i]));
    EXPECT_LT(worst, 2e-3);

    // Naming layer_colorspace overrides the profile (and says so).
    LayerReadOptions named;
    named.embedded_profile = false;
    auto plain = read_psd(file.string(), cc(), named);
    ASSERT_TRUE(plain);
    EXPECT_TRUE(any_note(*plain, "'sRGB - Texture' is used, as the shot or manifest names it"));
    auto srgb = load("semi-transparent-layers.psd");
    ASSERT_TRUE(srgb);
    ASSERT_EQ(srgb->layers.size(), r->layers.size());
    const auto i = static_cast<std::size_t>(rect - r->layers.begin());
    EXPECT_EQ(plain->layers[i].image.pixels, srgb->layers[i].image.pixels);
    // The wider primaries move the green: by more than a few 8-bit steps in ACEScg.
    double moved = 0;
    for (std::size_t p = 0; p < top.image.pixels.size(); ++p)
        moved = std::max(moved, std::abs(double(top.image.pixels[p]) - srgb->layers[i].image.pixels[p]));
    EXPECT_GT(moved, 0.05);
}

TEST(LayersPsd, ManifestLayerFilesProfileDecodesToo) {
    // A PNG layer of a manifest carrying the same wide-gamut profile (iCCP, written by OIIO): its
    // green lands where the PSD's does; a manifest that names its colour space keeps sRGB.
    const fs::path psd = wide_gamut_copy();
    std::string d = bytes_of(psd);
    const auto [at, size] = icc_resource(d);
    const std::vector<unsigned char> icc(d.begin() + static_cast<long>(at), d.begin() + static_cast<long>(at + size));
    const fs::path dir = scratch() / "manifest_icc";
    fs::create_directories(dir);
    std::vector<unsigned char> px(4 * 4 * 4);
    for (std::size_t p = 0; p < px.size(); p += 4) px[p] = 40, px[p + 1] = 200, px[p + 2] = 60, px[p + 3] = 255;
    for (const bool tagged : {true, false}) {
        const fs::path png = dir / (tagged ? "wide.png" : "plain.png");
        OIIO::ImageSpec spec(4, 4, 4, OIIO::TypeDesc::UINT8);
        if (tagged) spec.attribute("ICCProfile", OIIO::TypeDesc(OIIO::TypeDesc::UINT8, static_cast<int>(icc.size())), icc.data());
        auto out = OIIO::ImageOutput::create(png.string());
        ASSERT_TRUE(out && out->open(png.string(), spec));
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
        out->close();
    }
    auto manifest = [&](const std::string& extra) {
        const fs::path m = dir / "layers.json";
        std::ofstream(m) << R"({"canvas": [4, 4], )" + extra +
                                R"("layers": [{"name": "wide", "file": "wide.png"}, {"name": "plain", "file": "plain.png"}]})";
        return read_layer_manifest(m.string(), cc(), {});
    };
    auto r = manifest("");
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(any_note(*r, "layer 'wide' embeds")) << (r->notes.empty() ? "" : r->notes[0]);
    // The closed form, as for the PSD above.
    std::array<float, 3> want = wide_gamut_xyz65(40, 200, 60);
    ASSERT_TRUE(cc().convert_rgb(want.data(), 1, "cie_xyz_d65_interchange", "ACEScg"));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(r->layers[0].image.pixels[c], want[c], 2e-3) << c;
    float plain[3] = {40 / 255.0f, 200 / 255.0f, 60 / 255.0f};
    ASSERT_TRUE(cc().convert_rgb(plain, 1, "sRGB - Texture", "ACEScg"));
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(r->layers[1].image.pixels[c], plain[c], 1e-5) << c;

    auto named = manifest(R"("colorspace": "sRGB - Texture", )");
    ASSERT_TRUE(named);
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(named->layers[0].image.pixels[c], plain[c], 1e-5) << c;
    EXPECT_TRUE(any_note(*named, "as the shot or manifest names it"));
}

// The layers' composite, in `space`, against the composite the file stores (read by OIIO as
// float), within `tol`, pixel by pixel.
void expect_composite_is_the_files(const LayerStack& st, const std::string& file, const std::string& space, double tol) {
    ImageRGBA ours = composite_layers(st);
    ASSERT_TRUE(cc().convert(ours, st.working_space, space));
    auto in = OIIO::ImageInput::open((kPsdDir / file).string());
    ASSERT_TRUE(in);
    const auto n = static_cast<std::size_t>(ours.width) * static_cast<std::size_t>(ours.height);
    ASSERT_EQ(in->spec().image_pixels(), n);
    std::vector<float> px(n * 3);
    ASSERT_TRUE(in->read_image(0, 0, 0, 3, OIIO::TypeDesc::FLOAT, px.data()));
    for (std::size_t i = 0; i < n; ++i)
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(ours.pixels[i * 4 + c], px[i * 3 + c], tol) << file << " " << i << " " << c;
}

// A 16-bit file's layers come from its 'Lr16' block (ZIP with prediction here), which OIIO skips:
// names, sizes and offsets as psd-tools reads them, and the pixels: psd-tools gives 'Background
// copy 2' the 16-bit colour (12020, 50409, 26806) / 65535 = (0.183413, 0.769192, 0.409033), and
// the layers' composite is the file's own (all opaque, so blending space does not matter).
TEST(LayersPsd, SixteenBitLayersAreDecoded) {
    auto r = load("16bit5x5.psd");
    ASSERT_TRUE(r) << r.error().to_string();
    expect_layers(*r, {{"Background", "", 5, 5, 0, 0}, {"Background copy", "", 5, 5, 0, 0}, {"Background copy 2", "", 1, 3, 4, 1}});
    ImageRGBA top = r->layers[2].image;
    ASSERT_TRUE(cc().convert(top, "ACEScg", "sRGB - Texture"));
    const float want[3] = {12020 / 65535.0f, 50409 / 65535.0f, 26806 / 65535.0f};
    for (std::size_t p = 0; p < top.pixels.size(); p += 4) {
        EXPECT_FLOAT_EQ(top.pixels[p + 3], 1.0f);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(top.pixels[p + c], want[c], 2e-5) << p << " " << c;
    }
    expect_composite_is_the_files(*r, "16bit5x5.psd", "sRGB - Texture", 2e-5);
}

// The four channel codings of 16-bit layer data, on known bytes: PackBits by Apple's Technical
// Note TN1023 example (15 packed bytes unpack to 24), ZIP by zlib, and ZIP with prediction's
// row-wise differences (modulo 2^16).
TEST(LayersPsd, SixteenBitChannelCodings) {
    const std::vector<unsigned char> unpacked = {0xAA, 0xAA, 0xAA, 0x80, 0x00, 0x2A, 0xAA, 0xAA, 0xAA, 0xAA, 0x80, 0x00,
                                                 0x2A, 0x22, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA};
    std::vector<std::uint16_t> want;
    for (std::size_t i = 0; i < unpacked.size(); i += 2) want.push_back(static_cast<std::uint16_t>(unpacked[i] << 8 | unpacked[i + 1]));
    std::vector<std::uint16_t> got;
    ASSERT_TRUE(detail::decode_psd_channel16(unpacked.data(), unpacked.size(), 0, 12, 1, false, got));
    EXPECT_EQ(got, want);
    // RLE: one row of 15 bytes (its count first), as TN1023 packs it.
    const std::vector<unsigned char> rle = {0x00, 0x0F, 0xFE, 0xAA, 0x02, 0x80, 0x00, 0x2A, 0xFD, 0xAA, 0x03, 0x80, 0x00, 0x2A, 0x22, 0xF7, 0xAA};
    ASSERT_TRUE(detail::decode_psd_channel16(rle.data(), rle.size(), 1, 12, 1, false, got));
    EXPECT_EQ(got, want);
    // The same in a PSB: 4-byte row counts.
    std::vector<unsigned char> rle_psb = {0x00, 0x00};
    rle_psb.insert(rle_psb.end(), rle.begin(), rle.end());
    ASSERT_TRUE(detail::decode_psd_channel16(rle_psb.data(), rle_psb.size(), 1, 12, 1, true, got));
    EXPECT_EQ(got, want);
    // ZIP: zlib of the big-endian samples, two rows of six.
    std::vector<unsigned char> z(compressBound(static_cast<uLong>(unpacked.size())));
    uLongf zn = static_cast<uLongf>(z.size());
    ASSERT_EQ(compress(z.data(), &zn, unpacked.data(), static_cast<uLong>(unpacked.size())), Z_OK);
    ASSERT_TRUE(detail::decode_psd_channel16(z.data(), zn, 2, 6, 2, false, got));
    EXPECT_EQ(got, want);
    // ZIP with prediction: each row stored as its first sample and the differences after it.
    std::vector<unsigned char> delta(unpacked.size());
    for (int y = 0; y < 2; ++y)
        for (int x = 0; x < 6; ++x) {
            const std::size_t i = static_cast<std::size_t>(y * 6 + x);
            const auto v = static_cast<std::uint16_t>(want[i] - (x > 0 ? want[i - 1] : 0));
            delta[2 * i] = static_cast<unsigned char>(v >> 8);
            delta[2 * i + 1] = static_cast<unsigned char>(v & 0xFF);
        }
    zn = static_cast<uLongf>(z.size());
    ASSERT_EQ(compress(z.data(), &zn, delta.data(), static_cast<uLong>(delta.size())), Z_OK);
    ASSERT_TRUE(detail::decode_psd_channel16(z.data(), zn, 3, 6, 2, false, got));
    EXPECT_EQ(got, want);
    // Data that do not hold the size: refused, not read past.
    EXPECT_FALSE(detail::decode_psd_channel16(rle.data(), rle.size(), 1, 13, 1, false, got));
    EXPECT_FALSE(detail::decode_psd_channel16(unpacked.data(), unpacked.size() - 1, 0, 12, 1, false, got));
    EXPECT_FALSE(detail::decode_psd_channel16(z.data(), zn - 3, 3, 6, 2, false, got));
    // A size no deflate stream of these bytes can hold is refused before it is allocated.
    EXPECT_FALSE(detail::decode_psd_channel16(z.data(), zn, 2, 100000, 100000, false, got));
}

// A 32-bit file's layers come from its 'Lr32' block (ZIP with prediction, byte planes): the same
// picture as 16bit5x5.psd in Photoshop's linear 32-bit mode. psd-tools reads 'Background copy 2'
// as (0.028183414, 0.5529412, 0.13929962), linear Rec.709; the layers' composite is the file's own.
TEST(LayersPsd, ThirtyTwoBitLayersAreDecodedAsLinear) {
    auto r = load("32bit5x5.psd");
    ASSERT_TRUE(r) << r.error().to_string();
    expect_layers(*r, {{"Background", "", 5, 5, 0, 0}, {"Background copy", "", 5, 5, 0, 0}, {"Background copy 2", "", 1, 3, 4, 1}});
    ImageRGBA top = r->layers[2].image;
    ASSERT_TRUE(cc().convert(top, "ACEScg", "lin_rec709"));
    const float want[3] = {0.028183413669466972f, 0.5529412031173706f, 0.13929961621761322f};
    for (std::size_t p = 0; p < top.pixels.size(); p += 4) {
        EXPECT_FLOAT_EQ(top.pixels[p + 3], 1.0f);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(top.pixels[p + c], want[c], 1e-5) << p << " " << c;
    }
    expect_composite_is_the_files(*r, "32bit5x5.psd", "lin_rec709", 1e-5);
    // The 16-bit file holds the same picture, sRGB-encoded: within 16-bit steps of each other.
    auto r16 = load("16bit5x5.psd");
    ASSERT_TRUE(r16);
    for (std::size_t l = 0; l < 3; ++l)
        for (std::size_t p = 0; p < r->layers[l].image.pixels.size(); ++p)
            EXPECT_NEAR(r->layers[l].image.pixels[p], r16->layers[l].image.pixels[p], 1e-4) << l << " " << p;
}

// 32-bit channel codings: big-endian floats raw, and ZIP with prediction's byte planes.
TEST(LayersPsd, ThirtyTwoBitChannelCodings) {
    const std::vector<float> want = {0.25f, -1.5f, 3.0e-3f, 1.0f, 0.0f, 65504.0f};  // two rows of three
    std::vector<unsigned char> raw, planes;
    for (float v : want) {
        const auto u = std::bit_cast<std::uint32_t>(v);
        for (int b = 3; b >= 0; --b) raw.push_back(static_cast<unsigned char>(u >> (8 * b)));
    }
    std::vector<float> got;
    ASSERT_TRUE(detail::decode_psd_channel32(raw.data(), raw.size(), 0, 3, 2, false, got));
    EXPECT_EQ(got, want);
    // Per row: the three samples' first bytes, then second, third, fourth; then byte differences.
    for (int y = 0; y < 2; ++y) {
        std::vector<unsigned char> row;
        for (int b = 0; b < 4; ++b)
            for (int x = 0; x < 3; ++x) row.push_back(raw[static_cast<std::size_t>((y * 3 + x) * 4 + b)]);
        for (std::size_t i = row.size(); i-- > 1;) row[i] = static_cast<unsigned char>(row[i] - row[i - 1]);
        planes.insert(planes.end(), row.begin(), row.end());
    }
    std::vector<unsigned char> z(compressBound(static_cast<uLong>(planes.size())));
    uLongf zn = static_cast<uLongf>(z.size());
    ASSERT_EQ(compress(z.data(), &zn, planes.data(), static_cast<uLong>(planes.size())), Z_OK);
    ASSERT_TRUE(detail::decode_psd_channel32(z.data(), zn, 3, 3, 2, false, got));
    EXPECT_EQ(got, want);
}

// Photoshop's blend keys (the PSD format's own list, written out independently of the reader's)
// and the mode dyntex draws each with; dissolve is drawn as normal.
const std::pair<const char*, BlendMode> kPhotoshopBlendKeys[] = {
    {"norm", BlendMode::Normal},      {"mul ", BlendMode::Multiply},   {"scrn", BlendMode::Screen},
    {"lddg", BlendMode::Add},         {"dark", BlendMode::Darken},     {"lite", BlendMode::Lighten},
    {"over", BlendMode::Overlay},     {"sLit", BlendMode::SoftLight},  {"hLit", BlendMode::HardLight},
    {"div ", BlendMode::ColorDodge},  {"idiv", BlendMode::ColorBurn},  {"lbrn", BlendMode::LinearBurn},
    {"diff", BlendMode::Difference},  {"smud", BlendMode::Exclusion},  {"fsub", BlendMode::Subtract},
    {"vLit", BlendMode::VividLight},  {"lLit", BlendMode::LinearLight}, {"pLit", BlendMode::PinLight},
    {"hMix", BlendMode::HardMix},     {"fdiv", BlendMode::Divide},     {"hue ", BlendMode::Hue},
    {"sat ", BlendMode::Saturation},  {"colr", BlendMode::Color},      {"lum ", BlendMode::Luminosity},
    {"dkCl", BlendMode::DarkerColor}, {"lgCl", BlendMode::LighterColor}, {"diss", BlendMode::Normal}};

// Photoshop's blend keys become the renderer's modes (with a note that they blend in the working
// space); dissolve is drawn normally, with a note.
TEST(LayersPsd, BlendModesArrivePerLayer) {
    const auto& keys = kPhotoshopBlendKeys;
    PsdDocument doc;
    doc.width = doc.height = 8;
    for (const auto& [key, mode] : keys) {
        PsdLayer l;
        l.name = std::string("k_") + key;
        l.width = l.height = 4;
        l.rgba.assign(4 * 4 * 4, 200);
        l.blend = key;
        doc.layers.push_back(l);
    }
    const fs::path file = scratch() / "blend_keys.psd";
    ASSERT_TRUE(write_psd(file.string(), doc));
    auto r = read_psd(file.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), std::size(keys));
    for (std::size_t i = 0; i < std::size(keys); ++i) EXPECT_EQ(r->layers[i].blend, keys[i].second) << r->layers[i].name;
    EXPECT_TRUE(any_note(*r, "layer 'k_mul ' blends by multiply, in linear light"));
    EXPECT_TRUE(any_note(*r, "layer 'k_sLit' blends by soft-light, in linear light"));
    EXPECT_TRUE(any_note(*r, "layer 'k_diss' uses blend mode 'diss'; it is drawn with normal blending"));
    EXPECT_FALSE(any_note(*r, "layer 'k_norm'"));
}

// W3C Compositing and Blending Level 1, 10.2, written out again for the test: Lum, SetLum with
// ClipColor, SetSat; darker and lighter colour pick an operand by Lum.
static void w3c_nonseparable(BlendMode m, const double* cb, const double* cs, double* out) {
    const auto lum = [](const double* c) { return 0.3 * c[0] + 0.59 * c[1] + 0.11 * c[2]; };
    const auto set_lum = [&](const double* c, double l, double* o) {
        for (int k = 0; k < 3; ++k) o[k] = c[k] + (l - lum(c));
        const double L = lum(o), n = std::min({o[0], o[1], o[2]}), x = std::max({o[0], o[1], o[2]});
        for (int k = 0; k < 3; ++k) {
            if (n < 0) o[k] = L + (o[k] - L) * L / (L - n);
        }
        for (int k = 0; k < 3; ++k) {
            if (x > 1) o[k] = L + (o[k] - L) * (1 - L) / (x - L);
        }
    };
    const auto sat = [](const double* c) { return std::max({c[0], c[1], c[2]}) - std::min({c[0], c[1], c[2]}); };
    const auto set_sat = [](const double* c, double sv, double* o) {
        const int hi = static_cast<int>(std::max_element(c, c + 3) - c), lo = static_cast<int>(std::min_element(c, c + 3) - c);
        o[0] = o[1] = o[2] = 0;
        if (c[hi] > c[lo]) o[3 - hi - lo] = (c[3 - hi - lo] - c[lo]) * sv / (c[hi] - c[lo]), o[hi] = sv;
    };
    double t[3];
    if (m == BlendMode::Hue) set_sat(cs, sat(cb), t), set_lum(t, lum(cb), out);
    else if (m == BlendMode::Saturation) set_sat(cb, sat(cs), t), set_lum(t, lum(cb), out);
    else if (m == BlendMode::Color) set_lum(cs, lum(cb), out);
    else if (m == BlendMode::Luminosity) set_lum(cb, lum(cs), out);
    else std::copy_n((m == BlendMode::DarkerColor ? lum(cs) < lum(cb) : lum(cs) > lum(cb)) ? cs : cb, 3, out);
}

// Blended where Photoshop blends (the art's encoding: colour.blend "painting"), every
// mode dyntex draws adds up to the flattened picture Photoshop would store: an opaque layer over a gradient
// is B(cb, cs) of the encoded values, W3C's formulas (the closed forms here; psd-tools 1.26's
// composite of this file agrees within 1/255).
TEST(LayersPsd, BlendModesAddUpInThePaintingsEncoding) {
    const int W = 16;
    for (const auto& [key, mode] : kPhotoshopBlendKeys) {
        // Every mode but normal (dissolve too), multiply, screen and add, which have their own
        // closed-form tests in the renderer's.
        if (mode == BlendMode::Normal || mode == BlendMode::Multiply || mode == BlendMode::Screen || mode == BlendMode::Add)
            continue;
        SCOPED_TRACE(key);
        PsdDocument doc;
        doc.width = doc.height = W;
        PsdLayer base, top;
        base.name = "base";
        top.name = "top";
        base.width = base.height = top.width = top.height = W;
        top.blend = key;
        for (int y = 0; y < W; ++y)
            for (int x = 0; x < W; ++x) {
                // The backdrop ramps across, the layer down: pairs of levels in 16 steps, none summing
                // to exactly 255 (hard mix's tie, which float arithmetic cannot promise to keep).
                const auto b = static_cast<std::uint8_t>(x * 17), t = static_cast<std::uint8_t>(std::min(255, y * 17 + 5));
                base.rgba.insert(base.rgba.end(), {b, static_cast<std::uint8_t>(255 - b), 128, 255});
                top.rgba.insert(top.rgba.end(), {t, t, static_cast<std::uint8_t>(255 - t), 255});
            }
        doc.layers = {base, top};
        doc.composite.resize(static_cast<std::size_t>(W * W * 4));
        for (int i = 0; i < W * W; ++i) {
            for (int c = 0; c < 3; ++c) {
                const double cb = base.rgba[static_cast<std::size_t>(i * 4 + c)] / 255.0, cs = top.rgba[static_cast<std::size_t>(i * 4 + c)] / 255.0;
                double B = 0;
                switch (mode) {  // W3C Compositing and Blending Level 1, 10.1, written out again
                    case BlendMode::Darken: B = std::min(cb, cs); break;
                    case BlendMode::Lighten: B = std::max(cb, cs); break;
                    case BlendMode::Overlay: B = cb <= 0.5 ? cs * 2 * cb : 1 - (1 - cs) * (1 - (2 * cb - 1)); break;
                    case BlendMode::HardLight: B = cs <= 0.5 ? cb * 2 * cs : 1 - (1 - cb) * (1 - (2 * cs - 1)); break;
                    case BlendMode::SoftLight:
                        B = cs <= 0.5 ? cb - (1 - 2 * cs) * cb * (1 - cb)
                                      : cb + (2 * cs - 1) * ((cb <= 0.25 ? ((16 * cb - 12) * cb + 4) * cb : std::sqrt(cb)) - cb);
                        break;
                    case BlendMode::ColorDodge: B = cb == 0 ? 0 : cs == 1 ? 1 : std::min(1.0, cb / (1 - cs)); break;
                    case BlendMode::ColorBurn: B = cb == 1 ? 1 : cs == 0 ? 0 : 1 - std::min(1.0, (1 - cb) / cs); break;
                    case BlendMode::LinearBurn: B = std::max(0.0, cb + cs - 1); break;
                    case BlendMode::Difference: B = std::abs(cb - cs); break;
                    case BlendMode::Exclusion: B = cb + cs - 2 * cb * cs; break;
                    case BlendMode::Subtract: B = std::max(0.0, cb - cs); break;
                    // Photoshop's own, as psd-tools pins them against its renders:
                    case BlendMode::VividLight:
                        B = cs == 0 ? 0 : cs == 1 ? 1 : cs <= 0.5 ? 1 - std::min(1.0, (1 - cb) / (2 * cs)) : std::min(1.0, cb / (2 * (1 - cs)));
                        break;
                    case BlendMode::LinearLight: B = std::clamp(cb + 2 * cs - 1, 0.0, 1.0); break;
                    case BlendMode::PinLight: B = cs > 0.5 ? std::max(cb, 2 * cs - 1) : std::min(cb, 2 * cs); break;
                    case BlendMode::HardMix: B = cb + cs > 1 || (cb + cs == 1 && cb > 0.5) ? 1 : 0; break;
                    case BlendMode::Divide: B = cs == 0 ? (cb > 0 ? 1 : 0) : std::min(1.0, cb / cs); break;
                    default: break;  // non-separable: below
                }
                doc.composite[static_cast<std::size_t>(i * 4 + c)] = static_cast<std::uint8_t>(std::lround(255 * B));
            }
            doc.composite[static_cast<std::size_t>(i * 4 + 3)] = 255;
            if (blend_is_nonseparable(mode)) {
                double cb[3], cs[3], B[3];
                for (int c = 0; c < 3; ++c)
                    cb[c] = base.rgba[static_cast<std::size_t>(i * 4 + c)] / 255.0, cs[c] = top.rgba[static_cast<std::size_t>(i * 4 + c)] / 255.0;
                w3c_nonseparable(mode, cb, cs, B);
                for (int c = 0; c < 3; ++c) doc.composite[static_cast<std::size_t>(i * 4 + c)] = static_cast<std::uint8_t>(std::lround(255 * B[c]));
            }
        }
        const fs::path file = scratch() / ("blend_" + std::to_string(static_cast<int>(mode)) + ".psd");
        ASSERT_TRUE(write_psd(file.string(), doc));
        LayerReadOptions o;
        o.working_space = "sRGB - Texture";
        o.check_flattened = true;
        auto r = read_psd(file.string(), cc(), o);
        ASSERT_TRUE(r) << r.error().to_string();
        EXPECT_EQ(r->layers[1].blend, mode);
        EXPECT_FALSE(any_note(*r, "do not add up"));
        EXPECT_FALSE(any_note(*r, "in linear light"));  // blended as Photoshop does: nothing to say
        // And exactly: the composite of the layers as read against the picture.
        const ImageRGBA ours = composite_layers(*r);
        for (int i = 0; i < W * W; ++i)
            for (int c = 0; c < 3; ++c)
                ASSERT_NEAR(ours.pixels[static_cast<std::size_t>(i * 4 + c)], doc.composite[static_cast<std::size_t>(i * 4 + c)] / 255.0, 0.5 / 255 + 1e-6)
                    << "pixel " << i << " channel " << c;
    }
}

// A clipping mask (Photoshop's "Create Clipping Mask") shows only where its base, the nearest
// unclipped layer below, has alpha: at load its alpha (and premultiplied colour) is the product.
TEST(LayersPsd, ClippingMasksTakeTheirBasesAlpha) {
    PsdDocument doc;
    doc.width = doc.height = 8;
    PsdLayer base;
    base.name = "base";
    base.x = base.y = 2;
    base.width = base.height = 4;
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) base.rgba.insert(base.rgba.end(), {200, 200, 200, static_cast<std::uint8_t>(x < 2 ? 255 : 51)});
    PsdLayer shade;
    shade.name = "shade";
    shade.width = shade.height = 8;
    for (int i = 0; i < 64; ++i) shade.rgba.insert(shade.rgba.end(), {255, 0, 0, 255});
    shade.clipped = true;
    PsdLayer shade2 = shade;
    shade2.name = "shade2";  // a second clipped layer clips to the same base
    doc.layers = {base, shade, shade2};
    const fs::path file = scratch() / "clipping.psd";
    ASSERT_TRUE(write_psd(file.string(), doc));
    auto r = read_psd(file.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 3u);
    // Nothing shows outside the base, so each clipped layer takes the base's box (2, 2)-(6, 6).
    for (std::size_t k = 1; k < 3; ++k) {
        const Layer& l = r->layers[k];
        EXPECT_EQ(l.x, 2);
        EXPECT_EQ(l.y, 2);
        ASSERT_EQ(l.image.width, 4);
        ASSERT_EQ(l.image.height, 4);
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 4; ++x) {
                const float want = x < 2 ? 1.0f : 51 / 255.0f;
                EXPECT_NEAR(l.image.at(x, y)[3], want, 1e-6) << k << " " << x << "," << y;
            }
    }
    EXPECT_TRUE(any_note(*r, "layer 'shade' is clipped to 'base': it takes the base's alpha and moves with the base"));
    EXPECT_TRUE(any_note(*r, "layer 'shade2' is clipped to 'base': it takes the base's alpha"));
    EXPECT_EQ(r->layers[0].clip_base, -1);
    EXPECT_EQ(r->layers[1].clip_base, 0);
    EXPECT_EQ(r->layers[2].clip_base, 0);
}

// A copy of psd-tools' mask.psd with its user mask switched off: flags bit 1, the byte after the
// mask's rectangle (23, 10)-(94, 67) and its default colour. Empty if the rectangle is not found
// exactly once.
static fs::path mask_switched_off() {
    std::string d = bytes_of(kPsdDir / "mask.psd");
    const std::string rect = std::string("\0\0\0\x0a\0\0\0\x17\0\0\0\x43\0\0\0\x5e", 16);
    const std::size_t at = d.find(rect);
    if (at == std::string::npos || d.find(rect, at + 1) != std::string::npos) return {};
    d[at + 17] = static_cast<char>(d[at + 17] | 2);
    const fs::path off = scratch() / "mask_off.psd";
    std::ofstream(off, std::ios::binary) << d;
    return off;
}

// mask.psd (psd-tools' suite): 'Background copy' has a user mask over (23, 10)-(94, 67), black
// outside it (as psd-tools reads the record). The layer shows only through it, and the stack,
// composited as Photoshop does (normal blending of the encoded values), gives the file's own
// flattened picture; with the mask ignored it would not.
TEST(LayersPsd, UserMasksAreApplied) {
    LayerReadOptions o;
    o.working_space = "sRGB - Texture";
    auto r = load("mask.psd", o);
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 3u);
    const Layer& copy = r->layers[1];
    ASSERT_EQ(copy.name, "Background copy");
    long inside_opaque = 0;
    for (int y = 0; y < copy.image.height; ++y)
        for (int x = 0; x < copy.image.width; ++x) {
            const int cx = copy.x + x, cy = copy.y + y;
            const bool in = cx >= 23 && cx < 94 && cy >= 10 && cy < 67;
            if (!in) {
                ASSERT_EQ(copy.image.at(x, y)[3], 0.0f) << cx << "," << cy;
            } else if (copy.image.at(x, y)[3] > 0.99f) {
                ++inside_opaque;
            }
        }
    EXPECT_GT(inside_opaque, 500);
    EXPECT_FALSE(any_note(*r, "'Background copy' has a layer mask"));
    // 'Shape 1' is a shape layer: its stored pixels are its path's rendering, so its vector mask
    // needs no word.
    EXPECT_FALSE(any_note(*r, "vector mask"));
    const ImageRGBA ours = composite_layers(*r);
    ASSERT_EQ(ours.pixels.size(), r->composite.pixels.size());
    double worst = 0;
    for (std::size_t i = 0; i < ours.pixels.size(); ++i)
        worst = std::max(worst, std::abs(double(ours.pixels[i]) - r->composite.pixels[i]));
    EXPECT_LE(worst, 1.5 / 255);
    // The same file with the mask switched off: nothing is masked, with a note, and the picture
    // is no longer the file's.
    const fs::path off = mask_switched_off();
    ASSERT_FALSE(off.empty());
    auto u = read_psd(off.string(), cc(), o);
    ASSERT_TRUE(u) << u.error().to_string();
    EXPECT_TRUE(any_note(*u, "'Background copy' has a layer mask that is switched off"));
    const ImageRGBA plain = composite_layers(*u);
    double apart = 0;
    for (std::size_t i = 0; i < plain.pixels.size(); ++i)
        apart = std::max(apart, std::abs(double(plain.pixels[i]) - r->composite.pixels[i]));
    EXPECT_GT(apart, 20.0 / 255);
}

// OpenImageIO 2.4 gives a grayscale PSD's layers zero alpha; dyntex decodes them itself. In
// colormodes__4x4_8bit_grayscale.psd, 'Gradient Fill 1' stores (as psd-tools' record shows) an
// opaque transparency channel and grey samples 0x18 0x32 0x5f 0xac / 0x32 0x17 ... 0x18, row by
// row; the layers then add up to the file's own picture.
TEST(LayersPsd, GrayscaleLayersKeepTheirAlpha) {
    LayerReadOptions o;
    o.working_space = "sRGB - Texture";
    o.check_flattened = true;
    auto r = load("colormodes__4x4_8bit_grayscale.psd", o);
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 1u);
    const Layer& l = r->layers[0];
    EXPECT_EQ(l.name, "Gradient Fill 1");
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) EXPECT_EQ(l.image.at(x, y)[3], 1.0f) << x << "," << y;
    const int grey[16] = {0x18, 0x32, 0x5f, 0xac, 0x32, 0x17, 0x32, 0x5e, 0x5f, 0x33, 0x18, 0x32, 0xad, 0x5f, 0x32, 0x18};
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x)
            for (int c = 0; c < 3; ++c) EXPECT_NEAR(l.image.at(x, y)[c], grey[y * 4 + x] / 255.0, 1e-6) << x << "," << y;
    EXPECT_FALSE(any_note(*r, "do not add up"));
}

// The layers as read against the file's own flattened picture: psd-tools' mask.psd adds up (its
// mask applied) and says nothing; with the mask switched off, and with a Hue/Saturation
// adjustment layer that dyntex skips, the note says how much of the picture differs.
TEST(LayersPsd, LayersThatDoNotAddUpToTheFlattenedPictureAreReported) {
    LayerReadOptions o;
    o.check_flattened = true;
    auto m = load("mask.psd", o);
    ASSERT_TRUE(m) << m.error().to_string();
    EXPECT_FALSE(any_note(*m, "do not add up")) << m->notes.size();
    const fs::path off = mask_switched_off();
    ASSERT_FALSE(off.empty());
    auto u = read_psd(off.string(), cc(), o);
    ASSERT_TRUE(u) << u.error().to_string();
    EXPECT_TRUE(any_note(*u, "the layers do not add up to the file's flattened picture"));
    auto adj = load("adjustments__huesaturation_colorize_rgb.psd", o);
    ASSERT_TRUE(adj) << adj.error().to_string();
    // (99.3 %: where the colour change falls within the range of an edge, it is taken for the edge.)
    EXPECT_TRUE(any_note(*adj, "the layers do not add up to the file's flattened picture: 99.3 % of the canvas"));
    // Without the option nothing is compared.
    auto quiet = load("adjustments__huesaturation_colorize_rgb.psd", {});
    ASSERT_TRUE(quiet);
    EXPECT_FALSE(any_note(*quiet, "do not add up"));
    // A file saved without a real flattened picture (version info: hasRealMergedData 0) is not
    // compared: psd-tools finds no composite in layers-minimal__pixel-layer.psd.
    auto blank = load("layers-minimal__pixel-layer.psd", o);
    ASSERT_TRUE(blank);
    EXPECT_FALSE(any_note(*blank, "do not add up"));
}

// Not every program flattens onto white: psd-tools' third-party cactus_top.psd has an opaque
// flattened picture that is black where its one visible layer is transparent (its first
// column). Its layers add up to that picture on black, so there is no note.
TEST(LayersPsd, APictureFlattenedOntoBlackAddsUp) {
    LayerReadOptions o;
    o.check_flattened = true;
    auto r = load("third-party-psds__cactus_top.psd", o);
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->composite.width, 16);
    const Layer* visible = nullptr;
    for (const Layer& l : r->layers)
        if (l.visible) visible = &l;
    ASSERT_NE(visible, nullptr);
    EXPECT_EQ(visible->name, "Layer 1");
    for (int y = 0; y < 16; ++y) {
        EXPECT_EQ(visible->image.at(0, y)[3], 0.0f) << y;
        EXPECT_EQ(r->composite.at(0, y)[3], 1.0f) << y;
        for (int c = 0; c < 3; ++c) EXPECT_EQ(r->composite.at(0, y)[c], 0.0f) << y;
    }
    EXPECT_FALSE(any_note(*r, "do not add up"));
}

// colour.blend "painting" asks for the layers in the art's encoded space, but a 32-bit file is
// linear light (Photoshop blends it linearly): with float_working_space set it stays linear, the
// same pixels as an ordinary read, while 8-bit art does go to the encoded space.
TEST(LayersPsd, PaintingBlendKeeps32BitArtLinear) {
    LayerReadOptions painting;
    painting.working_space = "sRGB - Texture";
    painting.float_working_space = "ACEScg";
    auto deep = load("32bit5x5.psd", painting);
    auto linear = load("32bit5x5.psd", {});
    ASSERT_TRUE(deep && linear);
    EXPECT_EQ(deep->working_space, "ACEScg");
    ASSERT_EQ(deep->layers.size(), linear->layers.size());
    for (std::size_t i = 0; i < deep->layers.size(); ++i) EXPECT_EQ(deep->layers[i].image.pixels, linear->layers[i].image.pixels);
    auto art = load("semi-transparent-layers.psd", painting);
    ASSERT_TRUE(art);
    EXPECT_EQ(art->working_space, "sRGB - Texture");
}

// A square layer at the canvas origin, every channel (alpha too) `value`.
static PsdLayer flat_layer(const std::string& name, int size, std::uint8_t value) {
    PsdLayer l;
    l.name = name;
    l.width = l.height = size;
    l.rgba.assign(static_cast<std::size_t>(size) * static_cast<std::size_t>(size) * 4, value);
    return l;
}

// A mask over (x, y)-(x + w, y + h) with these values (black outside).
static PsdMask mask_of(int x, int y, int w, int h, std::vector<std::uint8_t> values) {
    PsdMask m;
    m.x = x, m.y = y, m.width = w, m.height = h;
    m.values = std::move(values);
    return m;
}

// A square canvas holding one layer with that mask.
static PsdDocument masked_doc(int canvas, PsdLayer layer, PsdMask mask) {
    PsdDocument d;
    d.width = d.height = canvas;
    layer.mask = std::move(mask);
    d.layers = {std::move(layer)};
    return d;
}

// A layer style is drawn by Photoshop around the layer's pixels, not stored in them: a layer
// with an effects block ('lfx2', whose descriptor's masterFXSwitch is on, or absent) gets a note;
// one whose switch is off, or without the block, does not.
TEST(LayersPsd, LayerEffectsAreReported) {
    PsdDocument doc;
    doc.width = doc.height = 4;
    auto layer = [](const char* name) { return flat_layer(name, 4, 200); };
    // The tail of an effects descriptor: the item key "masterFXSwitch" (length, characters),
    // its type 'bool', its value.
    auto fx = [](bool on) {
        std::string d("\0\0\0\0\0\0\0\x10", 8);
        d += std::string("\0\0\0\x0e", 4) + "masterFXSwitch" + "bool" + std::string(1, on ? '\1' : '\0');
        return d;
    };
    PsdLayer on = layer("styled"), off = layer("switched off"), bare = layer("bare"), old = layer("old style");
    on.extra_blocks = {{"lfx2", fx(true)}};
    off.extra_blocks = {{"lfx2", fx(false)}};
    old.extra_blocks = {{"lrFX", std::string("\0\0\0\0", 4)}};
    doc.layers = {bare, on, off, old};
    const fs::path f = scratch() / "effects.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    auto r = read_psd(f.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 4u);
    EXPECT_TRUE(any_note(*r, "layer 'styled' has layer effects"));
    EXPECT_TRUE(any_note(*r, "layer 'old style' has layer effects"));
    EXPECT_FALSE(any_note(*r, "layer 'switched off' has layer effects"));
    EXPECT_FALSE(any_note(*r, "layer 'bare' has layer effects"));
    // A block key that is not four characters is refused before anything is written.
    PsdDocument badly = doc;
    badly.layers[0].extra_blocks = {{"fx", "x"}};
    const Status st = write_psd((scratch() / "bad_key.psd").string(), badly);
    ASSERT_FALSE(st);
    EXPECT_NE(st.error().where.find("layer 'bare'"), std::string::npos);
    EXPECT_FALSE(fs::exists(scratch() / "bad_key.psd"));
}

// A vector mask ('vmsk') on a pixel layer is not applied, with a note; on a shape or fill layer
// (one with fill content, e.g. 'SoCo') the stored pixels are already the path's rendering.
// A pixel layer's vector mask is applied (psd_path_test.cpp); one dyntex cannot read is reported
// and leaves the pixels whole. A shape layer's is never read: its pixels hold it.
TEST(LayersPsd, UnreadableVectorMasksAreReported) {
    PsdDocument doc;
    doc.width = doc.height = 4;
    PsdLayer pixel = flat_layer("pixel", 4, 180), shape = flat_layer("shape", 4, 180);
    const std::string path_data(8, '\0');  // version 0: not a vector mask dyntex reads
    pixel.extra_blocks = {{"vmsk", path_data}};
    shape.extra_blocks = {{"SoCo", path_data}, {"vmsk", path_data}};
    doc.layers = {pixel, shape};
    const fs::path f = scratch() / "vector_masks.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    auto r = read_psd(f.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    EXPECT_TRUE(any_note(*r, "layer 'pixel' has a vector mask dyntex cannot read (version 0, where 3 is expected); it is not applied"));
    EXPECT_FALSE(any_note(*r, "layer 'shape'"));
    for (int y = 0; y < 4; ++y)
        for (int x = 0; x < 4; ++x) EXPECT_NEAR(r->layers[0].image.at(x, y)[3], 180.0f / 255.0f, 1e-6f);
}

// Layer masks written by psd_writer (a rectangle of values, black outside) scale the layer's
// alpha as read; the file's composite (flatten_layers applies the mask) then adds up. A
// switched-off mask changes nothing.
TEST(LayersPsd, WrittenLayerMasksRoundTrip) {
    PsdDocument doc;
    doc.width = doc.height = 8;
    PsdLayer l = flat_layer("masked", 6, 255);
    l.x = l.y = 1;
    PsdMask m;
    m.x = m.y = 2;
    m.width = m.height = 3;
    for (int i = 0; i < 9; ++i) m.values.push_back(static_cast<std::uint8_t>(30 * i));
    l.mask = m;
    doc.layers = {l};
    LayerReadOptions o;
    o.working_space = "sRGB - Texture";
    o.check_flattened = true;
    for (bool disabled : {false, true}) {
        doc.layers[0].mask->disabled = disabled;
        const fs::path f = scratch() / (disabled ? "mask_off_w.psd" : "mask_w.psd");
        ASSERT_TRUE(write_psd(f.string(), doc));
        auto r = read_psd(f.string(), cc(), o);
        ASSERT_TRUE(r) << r.error().to_string();
        const Layer& got = r->layers[0];
        for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 6; ++x) {
                const int mx = x + 1 - 2, my = y + 1 - 2;
                const bool in = mx >= 0 && my >= 0 && mx < 3 && my < 3;
                const float want = disabled ? 1.0f : in ? static_cast<float>(30 * (my * 3 + mx)) / 255.0f : 0.0f;
                EXPECT_NEAR(got.image.at(x, y)[3], want, 1e-6) << disabled << " " << x << "," << y;
            }
        EXPECT_EQ(any_note(*r, "has a layer mask that is switched off"), disabled);
        EXPECT_FALSE(any_note(*r, "do not add up"));
    }
}

// A group (psd_writer's records with 'lsct' blocks: the end marker, the layers, then the group's
// record) with a mask and opacity: the mask masks each of its layers, and the opacity fades the
// group as one picture (a LayerGroup), as Photoshop does: where the black top layer covers the
// white one, the composite is black at the group's opacity, with no white showing through.
// (psd-tools 1.26 composites the written file the same way: (0, 0, 0, 128) there.)
TEST(LayersPsd, GroupMasksAndOpacity) {
    PsdDocument doc;
    doc.width = doc.height = 8;
    const PsdLayer end = psd_group_end();
    PsdLayer a = flat_layer("a", 6, 255), b = flat_layer("b", 6, 255);
    b.x = b.y = 2;
    for (std::size_t i = 0; i < b.rgba.size(); i += 4) b.rgba[i] = b.rgba[i + 1] = b.rgba[i + 2] = 0;  // opaque black
    PsdLayer group = psd_group("grp", 0.5);
    PsdMask m;  // shows the left half of the canvas
    m.width = 4;
    m.height = 8;
    m.values.assign(32, 255);
    group.mask = m;
    doc.layers = {end, a, b, group};
    const fs::path f = scratch() / "group.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    auto r = read_psd(f.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 2u);
    for (const Layer& l : r->layers) {
        EXPECT_EQ(l.group_path, "grp");
        EXPECT_NEAR(l.opacity, 128.0f / 255.0f, 1e-6) << l.name;
        for (int y = 0; y < 6; ++y)
            for (int x = 0; x < 6; ++x)
                EXPECT_EQ(l.image.at(x, y)[3], l.x + x < 4 ? 1.0f : 0.0f) << l.name << " " << x << "," << y;
    }
    ASSERT_EQ(r->groups.size(), 1u);
    EXPECT_EQ(r->groups[0].name, "grp");
    EXPECT_EQ(r->groups[0].first, 0);
    EXPECT_EQ(r->groups[0].last, 1);
    EXPECT_NEAR(r->groups[0].opacity, 128.0f / 255.0f, 1e-6);
    const float g = 128.0f / 255.0f;
    const ImageRGBA c = composite_layers(*r);
    auto expect_px = [&](int x, int y, float v, float alpha) {
        for (int ch = 0; ch < 3; ++ch) EXPECT_NEAR(c.at(x, y)[ch], v, 1e-5) << x << "," << y;
        EXPECT_NEAR(c.at(x, y)[3], alpha, 1e-5) << x << "," << y;
    };
    expect_px(1, 1, g, g);        // the white layer alone
    expect_px(3, 3, 0, g);        // the black one over it: black at the group's opacity
    expect_px(3, 7, 0, g);        // the black one alone
    expect_px(5, 5, 0, 0);        // outside the group's mask
    expect_px(1, 7, 0, 0);        // outside both layers
    EXPECT_FALSE(any_note(*r, "grp"));
}

// A group with a blend mode (here Multiply) is isolated: its layers composite onto
// transparency, and the result multiplies what is below, as one picture. With the art's encoding
// as the working space (Photoshop's blend), the 50 % grey layer in it times the white-and-red
// background: (128, 128, 128) over white, (128, 0, 0) over red. psd-tools 1.26 composites the
// written file the same way. A normal, opaque group of normal layers is not kept (it is the same
// as passing through); a group mode dyntex does not draw gets a note.
TEST(LayersPsd, IsolatedGroupsKeepTheirBlendMode) {
    PsdDocument doc;
    doc.width = doc.height = 8;
    PsdLayer bg = flat_layer("bg", 8, 255);
    for (int y = 4; y < 8; ++y)
        for (int x = 0; x < 8; ++x) bg.rgba[(static_cast<std::size_t>(y) * 8 + x) * 4 + 1] = bg.rgba[(static_cast<std::size_t>(y) * 8 + x) * 4 + 2] = 0;
    PsdLayer grey = flat_layer("grey", 4, 128);
    grey.x = 2;
    grey.y = 2;
    for (std::size_t i = 3; i < grey.rgba.size(); i += 4) grey.rgba[i] = 255;
    doc.layers = {bg, psd_group_end(), grey, psd_group("shade", 1.0, "mul ")};
    const fs::path f = scratch() / "group_multiply.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    LayerReadOptions o;
    o.working_space = "sRGB - Texture";
    auto r = read_psd(f.string(), cc(), o);
    ASSERT_TRUE(r) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 2u);
    EXPECT_EQ(r->layers[1].blend, BlendMode::Normal);
    ASSERT_EQ(r->groups.size(), 1u);
    EXPECT_EQ(r->groups[0].name, "shade");
    EXPECT_TRUE(r->groups[0].isolated);
    EXPECT_EQ(r->groups[0].blend, BlendMode::Multiply);
    EXPECT_EQ(r->groups[0].first, 1);
    EXPECT_EQ(r->groups[0].last, 1);
    const ImageRGBA c = composite_layers(*r);
    const float grey_v = 128.0f / 255.0f;
    for (int ch = 0; ch < 3; ++ch) {
        EXPECT_NEAR(c.at(3, 3)[ch], grey_v, 1e-5) << ch;             // over white
        EXPECT_NEAR(c.at(3, 5)[ch], ch == 0 ? grey_v : 0.0f, 1e-5) << ch;  // over red
        EXPECT_NEAR(c.at(0, 6)[ch], ch == 0 ? 1.0f : 0.0f, 1e-5) << ch;    // the red alone
    }
    // Other group modes: a normal group of normal layers is not kept; an unknown mode is noted.
    for (const char* key : {"norm", "diss"}) {
        doc.layers[3] = psd_group("shade", 1.0, key);
        const fs::path g = scratch() / "group_mode.psd";
        ASSERT_TRUE(write_psd(g.string(), doc));
        auto q = read_psd(g.string(), cc(), o);
        ASSERT_TRUE(q) << q.error().to_string();
        EXPECT_TRUE(q->groups.empty()) << key;
        EXPECT_EQ(any_note(*q, "group 'shade' uses blend mode 'diss'; it is drawn with normal blending"),
                  std::string(key) == "diss") << key;
    }
    // An overlay group is kept, with its mode.
    doc.layers[3] = psd_group("shade", 1.0, "over");
    const fs::path ov = scratch() / "group_overlay.psd";
    ASSERT_TRUE(write_psd(ov.string(), doc));
    auto q = read_psd(ov.string(), cc(), o);
    ASSERT_TRUE(q) << q.error().to_string();
    ASSERT_EQ(q->groups.size(), 1u);
    EXPECT_EQ(q->groups[0].blend, BlendMode::Overlay);
}

// A damaged mask record (its rectangle grown past what its channel holds, or past Photoshop's
// limits) is refused with the file and the layer named, not read as garbage.
TEST(LayersPsd, DamagedLayerMasksAreRefused) {
    const PsdDocument doc = masked_doc(8, flat_layer("masked", 6, 255), mask_of(2, 2, 3, 3, std::vector<std::uint8_t>(9, 128)));
    const fs::path f = scratch() / "mask_damaged.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    const std::string good = bytes_of(f);
    // The mask data: its length (20), then top, left, bottom, right.
    const std::string rect = std::string("\0\0\0\x14\0\0\0\x02\0\0\0\x02\0\0\0\x05\0\0\0\x05", 20);
    const std::size_t at = good.find(rect);
    ASSERT_NE(at, std::string::npos);
    for (const std::uint32_t bottom : {40u, 0x40000000u}) {
        std::string bad = good;
        for (int k = 0; k < 4; ++k) bad[at + 12 + k] = static_cast<char>((bottom >> (24 - 8 * k)) & 0xff);
        std::ofstream(f, std::ios::binary | std::ios::trunc) << bad;
        auto r = read_psd(f.string(), cc(), {});
        ASSERT_FALSE(r) << bottom;
        EXPECT_EQ(r.error().file, f.string());
        EXPECT_NE(r.error().where.find("layer 'masked'"), std::string::npos) << r.error().to_string();
        EXPECT_NE(r.error().message.find("layer mask"), std::string::npos) << r.error().to_string();
    }
}

// Mask density (Photoshop's Properties panel) weakens a mask: m' = 1 - density (1 - m); a feather
// is not applied, with a note. Both written as the mask's parameters (flags bit 4; psd-tools reads
// the written file's back as user_mask_density 102 and user_mask_feather 2.5).
TEST(LayersPsd, MaskDensityWeakensTheMaskAndFeatherIsNoted) {
    std::vector<std::uint8_t> values;
    for (int i = 0; i < 16; ++i) values.push_back(static_cast<std::uint8_t>(i * 17));
    PsdMask m = mask_of(0, 0, 4, 4, values);
    m.density = 102;  // 40 %
    m.feather_px = 2.5;
    const PsdDocument doc = masked_doc(4, flat_layer("soft", 4, 255), m);
    const fs::path f = scratch() / "mask_density.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    LayerReadOptions o;
    o.working_space = "sRGB - Texture";
    o.check_flattened = true;
    auto r = read_psd(f.string(), cc(), o);
    ASSERT_TRUE(r) << r.error().to_string();
    for (int i = 0; i < 16; ++i) {
        const double want = 1.0 - 102.0 / 255 * (1.0 - i * 17 / 255.0);
        EXPECT_NEAR(r->layers[0].image.at(i % 4, i / 4)[3], want, 1e-6) << i;
    }
    EXPECT_TRUE(any_note(*r, "layer 'soft''s layer mask is feathered by 2.5 px in Photoshop; it is applied unfeathered"));
    EXPECT_FALSE(any_note(*r, "do not add up"));
}

// Photoshop lets layers share a name (often one per group: "tree_a/leaves", "tree_b/leaves");
// rigs and plates name layers by name, so the bottom one keeps it and each further one becomes
// "<name> #2", "#3", ..., skipping a name another layer already has, with a note.
TEST(LayersPsd, LayersSharingANameGetTheirOwn) {
    PsdDocument doc;
    doc.width = doc.height = 8;
    doc.layers = {flat_layer("bg", 8, 255),
                  psd_group_end(), flat_layer("leaves", 4, 90), psd_group("tree_a"),
                  psd_group_end(), flat_layer("leaves", 4, 120), psd_group("tree_b"),
                  flat_layer("leaves #2", 4, 150),
                  flat_layer("leaves", 4, 180)};
    const fs::path f = scratch() / "shared_names.psd";
    ASSERT_TRUE(write_psd(f.string(), doc));
    auto r = read_psd(f.string(), cc(), {});
    ASSERT_TRUE(r) << r.error().to_string();
    std::vector<std::string> names;
    for (const Layer& l : r->layers) names.push_back(l.name);
    EXPECT_EQ(names, (std::vector<std::string>{"bg", "leaves", "leaves #3", "leaves #2", "leaves #4"}));
    EXPECT_EQ(r->layers[2].group_path, "tree_b");
    EXPECT_TRUE(any_note(*r, "layer 'leaves' in group 'tree_b' shares its name with a layer below it: it is called 'leaves #3' here"));
    EXPECT_TRUE(any_note(*r, "layer 'leaves' shares its name with a layer below it: it is called 'leaves #4' here"));
}
