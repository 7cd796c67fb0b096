// ColourConfig against published colour science: sRGB primaries in ACEScg (Bradford D65->D60),
// AP1 chromaticities (ACES S-2014-004), sRGB round trips, config lookup order.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include <OpenColorIO/OpenColorABI.h>

#include "dyntex/formats/colour.hpp"

using namespace dyntex;

namespace {

const std::string kBundled = std::string(DYNTEX_SOURCE_DIR) + "/formats/colour/data/config.ocio";

/// Sets/clears $OCIO for one scope.
struct ScopedOcioEnv {
    std::string old;
    bool had = false;
    explicit ScopedOcioEnv(const char* value) {
        if (const char* o = std::getenv("OCIO")) had = true, old = o;
        if (value) setenv("OCIO", value, 1);
        else unsetenv("OCIO");
    }
    ~ScopedOcioEnv() {
        if (had) setenv("OCIO", old.c_str(), 1);
        else unsetenv("OCIO");
    }
};

ColourConfig bundled() {
    ScopedOcioEnv env(nullptr);
    auto cc = ColourConfig::load("");
    EXPECT_TRUE(cc.is_ok()) << cc.error().to_string();
    return cc.value();
}

}  // namespace

TEST(Colour, BundledConfigHasTheSpacesAndAliases) {
    auto cc = bundled();
    EXPECT_TRUE(std::filesystem::equivalent(cc.path(), kBundled));
    for (const char* s : {"sRGB - Texture", "Linear Rec.709 (sRGB)", "ACEScg", "ACES2065-1", "Raw", "srgb_texture",
                          "lin_rec709", "acescg", "scene_linear", "texture_paint", "data", "default"})
        EXPECT_TRUE(cc.has_space(s)) << s;
    EXPECT_FALSE(cc.has_space("Rec.2020 PQ"));
}

TEST(Colour, SceneLinearSpacesAreTheOnesTheConfigDeclares) {
    // The bundled config's encodings (config.ocio): what the working space and the plate writer's
    // "convert the layers once" shortcut rely on.
    auto cc = bundled();
    for (const char* s : {"ACEScg", "acescg", "ACES2065-1", "lin_rec709", "scene_linear", "Raw"})
        EXPECT_TRUE(cc.is_scene_linear(s)) << s;
    for (const char* s : {"sRGB - Texture", "srgb_texture", "sRGB - Display", "no such space"})
        EXPECT_FALSE(cc.is_scene_linear(s)) << s;
    EXPECT_EQ(cc.encoding_of("sRGB - Texture"), "sdr-video");
    EXPECT_EQ(cc.encoding_of("ACEScg"), "scene-linear");
    EXPECT_EQ(cc.encoding_of("no such space"), "");
}

TEST(Colour, PureSrgbRedLandsOnAcescgReference) {
    auto cc = bundled();
    float rgb[3] = {1, 0, 0};
    ASSERT_TRUE(cc.convert_rgb(rgb, 1, "sRGB - Texture", "ACEScg").is_ok());
    EXPECT_NEAR(rgb[0], 0.6131, 1e-3);
    EXPECT_NEAR(rgb[1], 0.0702, 1e-3);
    EXPECT_NEAR(rgb[2], 0.0206, 1e-3);
    // Same through the aliases.
    float rgb2[3] = {1, 0, 0};
    ASSERT_TRUE(cc.convert_rgb(rgb2, 1, "srgb_texture", "acescg").is_ok());
    EXPECT_NEAR(rgb2[0], rgb[0], 1e-6);
}

TEST(Colour, SrgbCurveIsThePiecewiseStandard) {
    // IEC 61966-2-1: linear = ((v + 0.055) / 1.055)^2.4 above 0.04045, v / 12.92 below.
    auto cc = bundled();
    float rgb[6] = {0.5f, 0.02f, 1.0f, 0.0f, 0.2f, 0.8f};
    ASSERT_TRUE(cc.convert_rgb(rgb, 2, "sRGB - Texture", "lin_rec709").is_ok());
    EXPECT_NEAR(rgb[0], std::pow((0.5 + 0.055) / 1.055, 2.4), 1e-5);
    EXPECT_NEAR(rgb[1], 0.02 / 12.92, 1e-6);
    EXPECT_NEAR(rgb[2], 1.0, 1e-5);
    EXPECT_NEAR(rgb[3], 0.0, 1e-6);
}

TEST(Colour, Ap1Chromaticities) {
    auto cc = bundled();
    auto c = cc.chromaticities("ACEScg");
    ASSERT_TRUE(c.is_ok());
    const float ap1[8] = {0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f};
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(c.value()[i], ap1[i], 1e-5) << i;
    auto r = cc.chromaticities("lin_rec709");
    ASSERT_TRUE(r.is_ok());
    EXPECT_NEAR(r.value()[0], 0.64, 1e-5);
    EXPECT_NEAR(r.value()[6], 0.3127, 1e-5);
    // XYZ as OpenEXR spells it (the derivation through AP0 gave (0.995, 0.0076) ... white
    // (0.343, 0.341)); data has none (a raw plate was labelled AP0).
    auto xyz = cc.chromaticities("cie_xyz_d65");
    ASSERT_TRUE(xyz.is_ok());
    const float e[8] = {1, 0, 0, 1, 0, 0, 1.0f / 3, 1.0f / 3};
    for (int i = 0; i < 8; ++i) EXPECT_FLOAT_EQ(xyz.value()[i], e[i]) << i;
    EXPECT_FALSE(cc.chromaticities("raw").is_ok());
}

TEST(Colour, RoundTripSrgbAcescgSrgb) {
    auto cc = bundled();
    std::vector<float> rgb;
    for (int i = 0; i <= 10; ++i)
        for (int c = 0; c < 3; ++c) rgb.push_back(static_cast<float>((i * (c + 3)) % 11) / 10.0f);
    auto orig = rgb;
    ASSERT_TRUE(cc.convert_rgb(rgb.data(), rgb.size() / 3, "sRGB - Texture", "ACEScg").is_ok());
    ASSERT_TRUE(cc.convert_rgb(rgb.data(), rgb.size() / 3, "ACEScg", "sRGB - Texture").is_ok());
    for (std::size_t i = 0; i < rgb.size(); ++i) EXPECT_NEAR(rgb[i], orig[i], 1e-4) << i;
}

TEST(Colour, PremultipliedImageUnpremultipliesAroundTheCurve) {
    auto cc = bundled();
    // A premultiplied sRGB-encoded pixel: straight colour 0.5 at alpha 0.5 -> stored 0.25.
    ImageRGBA img;
    img.width = 2, img.height = 1;
    img.pixels = {0.25f, 0.25f, 0.25f, 0.5f, 0.0f, 0.0f, 0.0f, 0.0f};
    ASSERT_TRUE(cc.convert(img, "sRGB - Texture", "lin_rec709").is_ok());
    const double lin = std::pow((0.5 + 0.055) / 1.055, 2.4);
    EXPECT_NEAR(img.pixels[0], lin * 0.5, 1e-5);  // premultiplied linear
    EXPECT_FLOAT_EQ(img.pixels[3], 0.5f);
    EXPECT_FLOAT_EQ(img.pixels[4], 0.0f);
    // And back to 8-bit sRGB texture bytes: the straight 0.5 -> 128.
    std::vector<unsigned char> bytes;
    ASSERT_TRUE(cc.to_srgb_texture_rgba8(img, "lin_rec709", bytes).is_ok());
    ASSERT_EQ(bytes.size(), 8u);
    EXPECT_EQ(bytes[0], 128);
    EXPECT_EQ(bytes[3], 128);
    // The Standard view of the sRGB display is the plain sRGB encoding.
    std::vector<unsigned char> disp;
    ASSERT_TRUE(cc.to_display_rgba8(img, "lin_rec709", "sRGB", "Standard", disp).is_ok());
    EXPECT_EQ(disp, bytes);
    auto bad = cc.to_display_rgba8(img, "lin_rec709", "sRGB", "Filmic", disp);
    ASSERT_FALSE(bad.is_ok());
    EXPECT_NE(bad.error().message.find("Filmic"), std::string::npos);
}

TEST(Colour, Every8BitValueSurvivesTheLoadAndTextureConversions) {
    auto cc = bundled();
    ImageRGBA img;
    img.width = 256, img.height = 1;
    for (int v = 0; v < 256; ++v)
        for (float c : {v / 255.0f, (255 - v) / 255.0f, 0.5f, 1.0f}) img.pixels.push_back(c);
    ASSERT_TRUE(cc.convert(img, "sRGB - Texture", "ACEScg").is_ok());
    std::vector<unsigned char> bytes;
    ColourConfig::Clipped clipped;
    ASSERT_TRUE(cc.to_srgb_texture_rgba8(img, "ACEScg", bytes, &clipped).is_ok());
    for (int v = 0; v < 256; ++v) {
        EXPECT_EQ(bytes[v * 4 + 0], v);
        EXPECT_EQ(bytes[v * 4 + 1], 255 - v);
    }
    EXPECT_EQ(clipped.painted, 256);
    EXPECT_EQ(clipped.clipped, 0);  // an 8-bit painting fits its texture
}

// What the texture clips: linear 2.0 encodes to 1.055 x 2^(1/2.4) - 0.055 = 1.3532; a transparent
// pixel does not count, whatever its colour.
TEST(Colour, TextureClippingIsCounted) {
    auto cc = bundled();
    ImageRGBA img;
    img.width = 3, img.height = 1;
    img.pixels = {2.0f, 0.5f, 0.1f, 1.0f, 0.25f, 0.25f, 0.25f, 0.5f, 9.0f, 9.0f, 9.0f, 0.0f};  // premultiplied
    std::vector<unsigned char> bytes;
    ColourConfig::Clipped clipped;
    ASSERT_TRUE(cc.to_srgb_texture_rgba8(img, "lin_rec709", bytes, &clipped).is_ok());
    EXPECT_EQ(clipped.painted, 2);
    EXPECT_EQ(clipped.clipped, 1);
    EXPECT_NEAR(clipped.hi, 1.055 * std::pow(2.0, 1 / 2.4) - 0.055, 1e-4);
    EXPECT_EQ(clipped.lo, 0.0f);
    EXPECT_EQ(bytes[0], 255);
}

// Frames write their previews (and convert their plates) on several threads at once, each making
// OCIO processors. OpenColorIO 2.1 reads OCIO_OPTIMIZATION_FLAGS into one process-wide static
// string as it makes one, so ColourConfig makes them one at a time. Built with
// -fsanitize=thread, this test reports that data race without the lock (the variable is set, to
// a value longer than the string's inline buffer, so that the race is on heap memory); in any
// build it checks that processors made on 8 threads at once give the same pixels.
TEST(Colour, ProcessorsMadeOnManyThreadsAtOnceAgree) {
    auto cc = bundled();
    const char* old = std::getenv("OCIO_OPTIMIZATION_FLAGS");
    const std::string kept = old ? old : "";
    setenv("OCIO_OPTIMIZATION_FLAGS", "0x000000000000000000000000000000000000000000000000000000000000000", 1);
    ImageRGBA img{4, 1, {0.18f, 0.18f, 0.18f, 1.0f, 1.0f, 0.0f, 0.0f, 1.0f, 0.5f, 0.25f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.0f}};
    std::vector<unsigned char> want;
    ASSERT_TRUE(cc.to_display_rgba8(img, "ACEScg", "sRGB", "Standard", want).is_ok());
    std::vector<std::thread> threads;
    std::atomic<int> wrong{0};
    for (int t = 0; t < 8; ++t)
        threads.emplace_back([&] {
            for (int i = 0; i < 200; ++i) {
                std::vector<unsigned char> got;
                ImageRGBA lin = img;
                if (!cc.to_display_rgba8(img, "ACEScg", "sRGB", "Standard", got).is_ok() || got != want) ++wrong;
                if (!cc.convert(lin, "ACEScg", "lin_rec709").is_ok()) ++wrong;
            }
        });
    for (auto& th : threads) th.join();
    if (old) setenv("OCIO_OPTIMIZATION_FLAGS", kept.c_str(), 1);
    else unsetenv("OCIO_OPTIMIZATION_FLAGS");
    EXPECT_EQ(wrong.load(), 0);
}

TEST(Colour, LookupOrderExplicitThenEnvThenBundled) {
    const auto dir = std::filesystem::path(DYNTEX_BINARY_DIR) / "colour_test";
    std::filesystem::create_directories(dir);
    const auto a = (dir / "a.ocio").string(), b = (dir / "b.ocio").string();
    std::filesystem::copy_file(kBundled, a, std::filesystem::copy_options::overwrite_existing);
    std::filesystem::copy_file(kBundled, b, std::filesystem::copy_options::overwrite_existing);
    {
        ScopedOcioEnv env(b.c_str());
        auto e = ColourConfig::load(a);
        ASSERT_TRUE(e.is_ok());
        EXPECT_EQ(e->path(), a);  // explicit wins over $OCIO
        auto v = ColourConfig::load("");
        ASSERT_TRUE(v.is_ok());
        EXPECT_EQ(v->path(), b);  // then $OCIO
    }
    {
        ScopedOcioEnv env(nullptr);
        auto d = ColourConfig::load("");
        ASSERT_TRUE(d.is_ok());
        EXPECT_TRUE(std::filesystem::equivalent(d->path(), kBundled));  // then the bundled one
    }
    auto missing = ColourConfig::load((dir / "nope.ocio").string());
    ASSERT_FALSE(missing.is_ok());
    EXPECT_NE(missing.error().to_string().find("nope.ocio"), std::string::npos);
    // A broken config is an error naming it, not an exception.
    const auto broken = (dir / "broken.ocio").string();
    std::ofstream(broken) << "ocio_profile_version: 2.1\ncolorspaces: [oops\n";
    auto br = ColourConfig::load(broken);
    ASSERT_FALSE(br.is_ok());
    EXPECT_EQ(br.error().file, broken);
    // A built-in config name: loaded where OpenColorIO has them (2.2 on), else said so.
    auto builtin = ColourConfig::load("ocio://cg-config-v1.0.0_aces-v1.3_ocio-v2.1");
#if OCIO_VERSION_HEX < 0x02020000
    ASSERT_FALSE(builtin.is_ok());
    EXPECT_NE(builtin.error().message.find("has no built-in configs"), std::string::npos) << builtin.error().message;
#else
    EXPECT_TRUE(builtin.is_ok()) << builtin.error().to_string();
#endif
}

TEST(Colour, MissingSpaceNamesSpaceAndConfig) {
    auto cc = bundled();
    float rgb[3] = {1, 1, 1};
    auto st = cc.convert_rgb(rgb, 1, "Rec.2020 PQ", "ACEScg");
    ASSERT_FALSE(st.is_ok());
    EXPECT_NE(st.error().message.find("'Rec.2020 PQ'"), std::string::npos) << st.error().to_string();
    EXPECT_NE(st.error().to_string().find("config.ocio"), std::string::npos) << st.error().to_string();
    auto ch = cc.chromaticities("nope");
    ASSERT_FALSE(ch.is_ok());
    EXPECT_NE(ch.error().message.find("'nope'"), std::string::npos);
    ImageRGBA img;
    img.width = img.height = 1;
    img.pixels = {1, 1, 1, 1};
    EXPECT_FALSE(cc.convert(img, "ACEScg", "nope").is_ok());
}
