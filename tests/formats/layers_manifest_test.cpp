// Manifest (one PNG per layer) and multi-part EXR readers, on files made here with OIIO, checked
// against closed-form colour (IEC 61966-2-1 sRGB decoding).
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "dyntex/formats/layer_stack_io.hpp"
#include "bundled_colour.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

const ColourConfig& cc() { return test::bundled_colour_config(); }

fs::path scratch(const std::string& name) {
    auto d = fs::path(DYNTEX_BINARY_DIR) / "layers_manifest_test" / name;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

double srgb_to_linear(double v) { return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4); }

/// Writes an 8-bit RGBA PNG whose pixel (x, y) is (x*40, y*60, 200, alpha(x)).
void write_png(const fs::path& p, int w, int h) {
    std::vector<unsigned char> px(static_cast<std::size_t>(w) * h * 4);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            unsigned char* q = &px[(static_cast<std::size_t>(y) * w + x) * 4];
            q[0] = static_cast<unsigned char>(x * 40), q[1] = static_cast<unsigned char>(y * 60), q[2] = 200;
            q[3] = static_cast<unsigned char>(x == 0 ? 0 : 255 - x * 50);
        }
    auto out = OIIO::ImageOutput::create(p.string());
    ASSERT_TRUE(out);
    OIIO::ImageSpec spec(w, h, 4, OIIO::TypeDesc::UINT8);
    spec.attribute("oiio:UnassociatedAlpha", 1);  // the bytes are straight colour: write them as they are
    ASSERT_TRUE(out->open(p.string(), spec));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::UINT8, px.data()));
    out->close();
}

void write_text(const fs::path& p, const std::string& s) { std::ofstream(p) << s; }

}  // namespace

TEST(LayersManifest, RoundTripNamesOrderOffsetsAndColour) {
    const auto d = scratch("ok");
    fs::create_directories(d / "layers");
    write_png(d / "layers" / "culm.png", 5, 3);
    write_png(d / "layers" / "leaf.png", 2, 4);
    write_text(d / "layers" / "manifest.json", R"({"schema": "dyntex.layers", "version": 1, "canvas": [64, 32],
      "colorspace": "sRGB - Texture",
      "layers": [{"name": "culm", "file": "culm.png", "x": -3, "y": 7, "group": "plant"},
                 {"name": "leaf", "file": "leaf.png", "x": 10, "y": 0, "visible": false, "opacity": 0.25}]})");
    LayerReadOptions opt;
    opt.working_space = "Linear Rec.709 (sRGB)";
    auto r = read_layer_manifest((d / "layers" / "manifest.json").string(), cc(), opt);
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->canvas_width, 64);
    EXPECT_EQ(r->canvas_height, 32);
    ASSERT_EQ(r->layers.size(), 2u);
    const Layer& c = r->layers[0];
    EXPECT_EQ(c.name, "culm");
    EXPECT_EQ(c.x, -3);
    EXPECT_EQ(c.y, 7);
    EXPECT_EQ(c.group_path, "plant");
    EXPECT_TRUE(c.visible);
    EXPECT_EQ(c.image.width, 5);
    EXPECT_EQ(c.image.height, 3);
    const Layer& l = r->layers[1];
    EXPECT_EQ(l.name, "leaf");
    EXPECT_FALSE(l.visible);
    EXPECT_FLOAT_EQ(l.opacity, 0.25f);
    EXPECT_EQ(l.image.width, 2);
    // Premultiplied linear: straight 8-bit sRGB decoded by the closed form, times alpha.
    for (int y = 0; y < 3; ++y)
        for (int x = 0; x < 5; ++x) {
            const float* q = c.image.at(x, y);
            const double a = (x == 0 ? 0 : 255 - x * 50) / 255.0;
            EXPECT_NEAR(q[3], a, 1e-6);
            EXPECT_NEAR(q[0], srgb_to_linear(x * 40 / 255.0) * a, 2e-5) << x << "," << y;
            EXPECT_NEAR(q[1], srgb_to_linear(y * 60 / 255.0) * a, 2e-5);
            EXPECT_NEAR(q[2], srgb_to_linear(200 / 255.0) * a, 2e-5);
        }
}

TEST(LayersManifest, SchemaAndFileErrorsNamePlace) {
    const auto d = scratch("bad");
    write_png(d / "a.png", 2, 2);
    const auto m = d / "manifest.json";
    write_text(m, R"({"schema": "dyntex.layers", "version": 1, "layers": [{"name": "a", "file": "a.png"}]})");
    auto r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.error().file, m.string());
    EXPECT_NE(r.error().to_string().find("canvas"), std::string::npos) << r.error().to_string();

    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png"}, {"name": "b", "file": "b.png"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.error().where, "/layers/1/file");
    EXPECT_NE(r.error().message.find("b.png"), std::string::npos);

    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png", "opacity": 2}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().where.find("/layers/0/opacity"), std::string::npos) << r.error().to_string();

    // A blend mode the renderer has arrives; one it has not is the schema's error, at its place.
    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png", "blend": "multiply"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->layers[0].blend, BlendMode::Multiply);
    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png", "blend": "soft-light"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->layers[0].blend, BlendMode::SoftLight);
    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png", "blend": "dissolve"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().where.find("/layers/0/blend"), std::string::npos) << r.error().to_string();

    // Rigs and plates name layers by name: two layers of one name are refused at the second.
    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "a", "file": "a.png"}, {"name": "a", "file": "a.png"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_EQ(r.error().where, "/layers/1/name");
    EXPECT_NE(r.error().message.find("'a' is also the name of /layers/0"), std::string::npos) << r.error().to_string();

    write_text(d / "junk.png", "not an image");
    write_text(m, R"({"canvas": [4, 4], "layers": [{"name": "j", "file": "junk.png"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().to_string().find("layer 'j'"), std::string::npos) << r.error().to_string();

    write_text(m, R"({"canvas": [4, 4], "colorspace": "P3", "layers": [{"name": "a", "file": "a.png"}]})");
    r = read_layer_manifest(m.string(), cc(), {});
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().message.find("'P3'"), std::string::npos);
}

TEST(LayersExr, MultipartPartsBecomeLayers) {
    const auto d = scratch("exr");
    const auto path = (d / "layers.exr").string();
    // Part 0: a composite over the canvas; parts 1, 2: layers with their own data windows.
    std::vector<OIIO::ImageSpec> specs(3);
    const char* names[3] = {"composite", "culm", "leaf"};
    const int w[3] = {8, 3, 2}, h[3] = {6, 4, 2}, ox[3] = {0, 2, -1}, oy[3] = {0, 1, 3};
    for (int i = 0; i < 3; ++i) {
        specs[i] = OIIO::ImageSpec(w[i], h[i], 4, OIIO::TypeDesc::HALF);
        specs[i].x = ox[i], specs[i].y = oy[i];
        specs[i].full_x = 0, specs[i].full_y = 0, specs[i].full_width = 8, specs[i].full_height = 6;
        specs[i].attribute("name", names[i]);
        specs[i].attribute("oiio:subimagename", names[i]);
    }
    auto out = OIIO::ImageOutput::create(path);
    ASSERT_TRUE(out && out->supports("multiimage"));
    ASSERT_TRUE(out->open(path, 3, specs.data()));
    for (int i = 0; i < 3; ++i) {
        if (i) {
            ASSERT_TRUE(out->open(path, specs[i], OIIO::ImageOutput::AppendSubimage));
        }
        std::vector<float> px(static_cast<std::size_t>(w[i]) * h[i] * 4);
        for (std::size_t p = 0; p < px.size(); p += 4) px[p] = 0.5f * i, px[p + 1] = 0.25f, px[p + 2] = 2.0f, px[p + 3] = 0.5f;
        ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px.data()));
    }
    out->close();

    auto r = read_multipart_exr(path, cc(), {});
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    EXPECT_EQ(r->canvas_width, 8);
    EXPECT_EQ(r->canvas_height, 6);
    EXPECT_EQ(r->composite.width, 8);
    ASSERT_EQ(r->layers.size(), 2u);
    EXPECT_EQ(r->layers[0].name, "culm");
    EXPECT_EQ(r->layers[0].x, 2);
    EXPECT_EQ(r->layers[0].y, 1);
    EXPECT_EQ(r->layers[0].image.width, 3);
    EXPECT_EQ(r->layers[1].name, "leaf");
    EXPECT_EQ(r->layers[1].x, -1);
    // Already premultiplied linear in the working space: values pass through unchanged
    // (HDR value 2.0 included).
    const float* q = r->layers[1].image.at(1, 1);
    EXPECT_FLOAT_EQ(q[0], 1.0f);
    EXPECT_FLOAT_EQ(q[1], 0.25f);
    EXPECT_FLOAT_EQ(q[2], 2.0f);
    EXPECT_FLOAT_EQ(q[3], 0.5f);

    // Not an EXR.
    auto p = read_multipart_exr((fs::path(DYNTEX_SHARED_DIR) / "testdata/psd-tools/2layers.psd").string(), cc(), {});
    ASSERT_FALSE(p.is_ok());
    EXPECT_NE(p.error().message.find("not an OpenEXR"), std::string::npos);
}
