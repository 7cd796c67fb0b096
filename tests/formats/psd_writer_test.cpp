// The PSD writer, checked by the reference reader (OpenImageIO's ImageInput) and by oiiotool.
#include "dyntex/formats/psd_writer.hpp"

#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>

namespace fs = std::filesystem;
using namespace dyntex;

namespace {

fs::path scratch_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("dyntex_psd_writer_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

// Deterministic test pixels: a hash of the coordinates.
std::uint8_t hash8(int x, int y, int c, int salt) {
    // In unsigned arithmetic (wraps by definition; int products past 2^31 were undefined, which
    // UndefinedBehaviorSanitizer reported). The same values on two's-complement machines.
    const auto u = [](int v) { return static_cast<std::uint32_t>(v); };
    std::uint32_t h = u(x) * 73856093u ^ u(y) * 19349663u ^ u(c) * 83492791u ^ u(salt) * 2654435761u;
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    return static_cast<std::uint8_t>(h & 0xFF);
}

PsdLayer make_layer(const std::string& name, int x, int y, int w, int h, int salt, bool noisy) {
    PsdLayer l;
    l.name = name;
    l.x = x;
    l.y = y;
    l.width = w;
    l.height = h;
    l.rgba.resize(static_cast<std::size_t>(w) * h * 4);
    for (int j = 0; j < h; ++j)
        for (int i = 0; i < w; ++i)
            for (int c = 0; c < 4; ++c)
                l.rgba[(static_cast<std::size_t>(j) * w + i) * 4 + c] =
                    noisy ? hash8(i, j, c, salt) : static_cast<std::uint8_t>(c == 3 ? (i < w / 2 ? 255 : 0) : 40 * salt + c);
    return l;
}

std::unique_ptr<OIIO::ImageInput> open_straight(const std::string& path) {
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);  // keep the stored straight alpha
    return OIIO::ImageInput::open(path, &config);
}

std::vector<std::uint8_t> read_subimage(OIIO::ImageInput& in, int subimage) {
    EXPECT_TRUE(in.seek_subimage(subimage, 0));
    const OIIO::ImageSpec& spec = in.spec();
    std::vector<std::uint8_t> px(spec.image_pixels() * static_cast<std::size_t>(spec.nchannels));
    EXPECT_TRUE(in.read_image(subimage, 0, 0, spec.nchannels, OIIO::TypeDesc::UINT8, px.data())) << in.geterror();
    return px;
}

std::string run(const std::string& cmd) {
    std::string out;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p) return out;
    char buf[4096];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
    return out;
}

}  // namespace

TEST(PsdWriter, PackBitsMatchesTheSpecificationExample) {
    // Apple Technical Note TN1023's example: unpacked data and its PackBits form.
    const std::vector<std::uint8_t> raw = {0xAA, 0xAA, 0xAA, 0x80, 0x00, 0x2A, 0xAA, 0xAA, 0xAA, 0xAA, 0x80, 0x00, 0x2A, 0x22,
                                           0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA, 0xAA};
    const std::vector<std::uint8_t> packed = {0xFE, 0xAA, 0x02, 0x80, 0x00, 0x2A, 0xFD, 0xAA, 0x03, 0x80, 0x00, 0x2A, 0x22, 0xF7, 0xAA};
    EXPECT_EQ(packbits_encode(raw.data(), raw.size()), packed);
}

TEST(PsdWriter, OpenImageIOReadsLayersNamesOffsetsAndPixels) {
    const fs::path dir = scratch_dir("layers");
    const std::string path = (dir / "doc.psd").string();
    PsdDocument doc;
    doc.width = 300;
    doc.height = 200;
    doc.layers.push_back(make_layer("background", 0, 0, 300, 200, 1, false));
    doc.layers[0].rgba.assign(doc.layers[0].rgba.size(), 255);  // opaque white
    doc.layers.push_back(make_layer("noisy literal rows", 10, 20, 290, 37, 2, true));  // rows > 128-byte literals
    doc.layers.push_back(make_layer("feuilles d\xC3\xA9j\xC3\xA0 vues", -15, -7, 40, 30, 3, false));  // UTF-8, negative origin
    doc.layers.push_back(make_layer("top", 250, 150, 80, 80, 4, false));  // past the canvas edge
    ASSERT_TRUE(write_psd(path, doc).is_ok());

    auto in = open_straight(path);
    ASSERT_TRUE(in) << OIIO::geterror();
    EXPECT_STREQ(in->format_name(), "psd");
    EXPECT_EQ(in->spec().width, 300);
    EXPECT_EQ(in->spec().height, 200);
    for (std::size_t i = 0; i < doc.layers.size(); ++i) {
        const PsdLayer& l = doc.layers[i];
        SCOPED_TRACE(l.name);
        const std::vector<std::uint8_t> px = read_subimage(*in, static_cast<int>(i) + 1);
        const OIIO::ImageSpec& spec = in->spec();
        EXPECT_EQ(spec.get_string_attribute("oiio:subimagename"), l.name);
        EXPECT_EQ(spec.x, l.x);
        EXPECT_EQ(spec.y, l.y);
        EXPECT_EQ(spec.width, l.width);
        EXPECT_EQ(spec.height, l.height);
        ASSERT_EQ(spec.nchannels, 4);
        EXPECT_EQ(spec.alpha_channel, 3);
        EXPECT_TRUE(px == l.rgba) << "pixels differ after the round trip";
    }
    EXPECT_FALSE(in->seek_subimage(static_cast<int>(doc.layers.size()) + 1, 0));

    // The composite (opaque here: the background is) is the "normal" blend of the layers.
    const std::vector<std::uint8_t> comp = read_subimage(*in, 0);
    const std::vector<std::uint8_t> expect = flatten_layers(doc);
    ASSERT_EQ(in->spec().nchannels, 3);
    for (std::size_t p = 0; p < expect.size() / 4; ++p)
        for (int c = 0; c < 3; ++c) ASSERT_EQ(comp[p * 3 + c], expect[p * 4 + c]) << "composite pixel " << p;
    // A pixel of layer "top" (salt 4: R = 160), x < w/2 so opaque, over white.
    EXPECT_EQ(comp[(160 * 300 + 260) * 3], 160);

    // Nothing but the file is left behind (the write went through a temporary name).
    int files = 0;
    for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
    EXPECT_EQ(files, 1);
    fs::remove_all(dir);
}

TEST(PsdWriter, TransparentCompositeRoundTrips) {
    const fs::path dir = scratch_dir("transparent");
    const std::string path = (dir / "t.psd").string();
    PsdDocument doc;
    doc.width = 64;
    doc.height = 48;
    doc.layers.push_back(make_layer("a", 5, 5, 40, 30, 1, true));
    ASSERT_TRUE(write_psd(path, doc).is_ok());
    auto in = open_straight(path);
    ASSERT_TRUE(in) << OIIO::geterror();
    const std::vector<std::uint8_t> comp = read_subimage(*in, 0);
    ASSERT_EQ(in->spec().nchannels, 4);
    const std::vector<std::uint8_t> expect = flatten_layers(doc);
    // Photoshop's white matte of a transparent composite is undone by the reader; the colour
    // survives to 8-bit precision divided by alpha.
    for (std::size_t p = 0; p < expect.size() / 4; ++p) {
        ASSERT_EQ(comp[p * 4 + 3], expect[p * 4 + 3]) << "alpha of pixel " << p;
        const int a = expect[p * 4 + 3];
        if (a < 64) continue;
        for (int c = 0; c < 3; ++c) ASSERT_NEAR(comp[p * 4 + c], expect[p * 4 + c], 255.0 / a + 1) << "pixel " << p;
    }
    fs::remove_all(dir);
}

TEST(PsdWriter, OiiotoolListsTheLayers) {
    const fs::path dir = scratch_dir("oiiotool");
    const std::string path = (dir / "o.psd").string();
    PsdDocument doc;
    doc.width = 32;
    doc.height = 16;
    doc.layers.push_back(make_layer("culm", 0, 0, 32, 16, 1, false));
    doc.layers.push_back(make_layer("leaf", 3, 4, 10, 5, 2, true));
    doc.layers.back().visible = false;
    doc.layers.back().opacity = 0.5;
    ASSERT_TRUE(write_psd(path, doc).is_ok());
    // -a: every subimage's attributes, not only the first's.
    const std::string info = run("oiiotool --info -v -a '" + path + "' 2>&1");
    EXPECT_NE(info.find("3 subimages"), std::string::npos) << info;
    EXPECT_NE(info.find("oiio:subimagename: \"culm\""), std::string::npos) << info;
    EXPECT_NE(info.find("oiio:subimagename: \"leaf\""), std::string::npos) << info;
    EXPECT_NE(info.find("pixel data origin: x=3, y=4"), std::string::npos) << info;
    EXPECT_EQ(info.find("rror"), std::string::npos) << info;
    fs::remove_all(dir);
}

TEST(PsdWriter, BadDocumentsAreRefusedAndWriteNothing) {
    const fs::path dir = scratch_dir("bad");
    const std::string path = (dir / "bad.psd").string();
    PsdDocument doc;
    doc.width = 10;
    doc.height = 10;
    doc.layers.push_back(make_layer("short", 0, 0, 4, 4, 1, false));
    doc.layers[0].rgba.pop_back();
    Status s = write_psd(path, doc);
    ASSERT_FALSE(s.is_ok());
    EXPECT_EQ(s.error().file, path);
    EXPECT_EQ(s.error().where, "layer 'short'");
    doc.layers[0].rgba.push_back(0);
    doc.layers[0].opacity = 1.5;
    EXPECT_FALSE(write_psd(path, doc).is_ok());
    doc.layers[0].opacity = 1;
    doc.width = 0;
    EXPECT_FALSE(write_psd(path, doc).is_ok());
    doc.width = 10;
    doc.composite.assign(7, 0);
    s = write_psd(path, doc);
    ASSERT_FALSE(s.is_ok());
    EXPECT_EQ(s.error().where, "composite");
    EXPECT_TRUE(fs::is_empty(dir));
    fs::remove_all(dir);
}
