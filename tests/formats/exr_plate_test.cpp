// Plate writer: part layout, header attributes, pixels read back by OpenEXR and OpenImageIO,
// the reference tools (exrheader, oiiotool) and the completeness check.
#include <gtest/gtest.h>
#include <iterator>

#include <OpenEXR/ImfAcesFile.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfChromaticitiesAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfIDManifest.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfInputPart.h>
#include <OpenEXR/ImfMultiPartInputFile.h>
#include <OpenEXR/ImfRationalAttribute.h>
#include <OpenEXR/ImfStandardAttributes.h>
#include <OpenEXR/ImfIntAttribute.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <OpenImageIO/imageio.h>

#include <array>
#include <cstdio>
#include <cstring>
#include <nlohmann/json.hpp>
#include <filesystem>
#include <fstream>
#include <tuple>

#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/render/renderer.hpp"
#include "dyntex/render/test_scene.hpp"

using namespace dyntex;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
    const fs::path d = fs::temp_directory_path() / ("dyntex_exr_" + name + "_" + std::to_string(::getpid()));
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

std::string run(const std::string& cmd) {
    std::string out;
    FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return out;
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, n);
    ::pclose(p);
    return out;
}

struct Rendered {
    render::TestScene scene;
    render::FrameImage frame;
};

Rendered render_scene() {
    Rendered r;
    render::TestSceneOptions o;
    o.width = 96;
    o.height = 64;
    o.stems = 2;
    o.leaf_stems = 1;
    r.scene = render::make_swaying_plant(o);
    auto ren = render::Renderer::create(r.scene.rig, r.scene.stack, r.scene.cards, {});
    EXPECT_TRUE(ren);
    r.frame = ren->render(r.scene.motion, 0.3);
    return r;
}

PlateFrameView view_of(const render::FrameImage& f) {
    PlateFrameView v;
    v.composite = &f.composite;
    v.forward = &f.forward;
    v.backward = &f.backward;
    for (const auto& l : f.layers) v.layers.push_back({l.name, l.x, l.y, &l.image});
    return v;
}

const std::array<float, 8> kAP1 = {0.713f, 0.293f, 0.165f, 0.830f, 0.128f, 0.044f, 0.32168f, 0.33767f};

}  // namespace

TEST(ExrPlate, MultiPartLayoutHeaderAndPixels) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("layout");
    const std::string path = (dir / "shot.1001.exr").string();
    PlateOptions o;
    o.frame = 1001;
    o.fps = 24;
    o.chromaticities = kAP1;
    o.half = false;
    ASSERT_TRUE(write_plate(path, view_of(r.frame), o));

    Imf::MultiPartInputFile in(path.c_str());
    ASSERT_EQ(in.parts(), 4);  // composite + background, culm, leaf
    EXPECT_EQ(in.header(0).name(), "composite");
    EXPECT_EQ(in.header(1).name(), "background");
    EXPECT_EQ(in.header(2).name(), "culm");
    EXPECT_EQ(in.header(3).name(), "leaf");
    const Imf::Header& h = in.header(0);
    for (const char* c : {"R", "G", "B", "A", "forward.u", "forward.v", "backward.u", "backward.v"})
        EXPECT_NE(h.channels().findChannel(c), nullptr) << c;
    EXPECT_NE(in.header(2).channels().findChannel("culm.R"), nullptr);
    ASSERT_TRUE(Imf::hasFramesPerSecond(h));
    EXPECT_EQ(Imf::framesPerSecond(h).n, 24);
    EXPECT_EQ(Imf::framesPerSecond(h).d, 1u);
    ASSERT_TRUE(Imf::hasTimeCode(h));
    // Frame 1001 at 24 fps = 41 s + 17 frames.
    EXPECT_EQ(Imf::timeCode(h).seconds(), 41);
    EXPECT_EQ(Imf::timeCode(h).frame(), 17);
    ASSERT_TRUE(Imf::hasChromaticities(h));
    EXPECT_FLOAT_EQ(Imf::chromaticities(h).red.x, 0.713f);
    EXPECT_FLOAT_EQ(Imf::chromaticities(h).white.y, 0.33767f);
    EXPECT_EQ(h.typedAttribute<Imf::StringAttribute>("oiio:ColorSpace").value(), "ACEScg");
    // Layer part data window = its drawn box.
    const auto& lf = r.frame.layers[1];
    const Imath::Box2i dw = in.header(2).dataWindow();
    EXPECT_EQ(dw.min.x, lf.x);
    EXPECT_EQ(dw.min.y, lf.y);
    EXPECT_EQ(dw.max.x - dw.min.x + 1, lf.image.width);

    // Composite pixels and the motion convention (v up) read back exactly (float plate).
    Imf::InputPart part(in, 0);
    const int W = r.frame.width, H = r.frame.height;
    std::vector<float> R(W * H), fu(W * H), fv(W * H);
    Imf::FrameBuffer fb;
    fb.insert("R", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(R.data()), sizeof(float), sizeof(float) * W));
    fb.insert("forward.u", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(fu.data()), sizeof(float), sizeof(float) * W));
    fb.insert("forward.v", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(fv.data()), sizeof(float), sizeof(float) * W));
    part.setFrameBuffer(fb);
    part.readPixels(0, H - 1);
    double moving = 0;
    for (int i = 0; i < W * H; ++i) {
        ASSERT_EQ(R[i], r.frame.composite.pixels[i * 4]);
        ASSERT_EQ(fu[i], r.frame.forward[i * 2]);
        ASSERT_EQ(fv[i], -r.frame.forward[i * 2 + 1]);
        moving += std::abs(fu[i]) + std::abs(fv[i]);
    }
    EXPECT_GT(moving, 1.0);
    fs::remove_all(dir);
}

// Time code on a 24-hour clock: a negative frame counts back from midnight; 48-60 fps count frame
// pairs (ST 12-1); above 60 fps the plate has no time code and is still written. (Imf::TimeCode
// threw on a frame field over 29: 48, 50, 60 and 120 fps renders ended in "internal error".)
TEST(ExrPlate, TimeCodeWrapsTheDayAndStopsAbove60Fps) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("timecode");
    auto header_of = [&](int frame, double fps, bool drop = false) {
        const std::string path = (dir / ("tc." + std::to_string(frame) + ".exr")).string();
        PlateOptions o;
        o.frame = frame;
        o.fps = fps;
        o.drop_frame = drop;
        EXPECT_TRUE(write_plate(path, view_of(r.frame), o)) << frame << " at " << fps;
        Imf::MultiPartInputFile in(path.c_str());
        return in.header(0);
    };
    const Imf::Header back = header_of(-1, 24);
    ASSERT_TRUE(Imf::hasTimeCode(back));
    EXPECT_EQ(Imf::timeCode(back).hours(), 23);
    EXPECT_EQ(Imf::timeCode(back).minutes(), 59);
    EXPECT_EQ(Imf::timeCode(back).seconds(), 59);
    EXPECT_EQ(Imf::timeCode(back).frame(), 23);
    // Above 30 fps the frame field counts pairs, the field phase marks the second of a pair.
    const Imf::Header sixty = header_of(1059, 60);  // 17 s + 39 frames: pair 19, second half
    ASSERT_TRUE(Imf::hasTimeCode(sixty));
    EXPECT_EQ(Imf::timeCode(sixty).seconds(), 17);
    EXPECT_EQ(Imf::timeCode(sixty).frame(), 19);
    EXPECT_TRUE(Imf::timeCode(sixty).fieldPhase());
    const Imf::Header fifty = header_of(1038, 50);  // 20 s + 38 frames: pair 19, first half
    EXPECT_EQ(Imf::timeCode(fifty).seconds(), 20);
    EXPECT_EQ(Imf::timeCode(fifty).frame(), 19);
    EXPECT_FALSE(Imf::timeCode(fifty).fieldPhase());
    const Imf::Header thirty = header_of(1029, 30);  // 34 s + 9 frames
    EXPECT_EQ(Imf::timeCode(thirty).frame(), 9);
    EXPECT_FALSE(Imf::timeCode(thirty).fieldPhase());
    // Drop-frame at 29.97: labels :00 and :01 of each minute but every tenth are skipped, so
    // frame 1800 (one minute of 1800 labels) is 00:01:00;02, frame 17982 (ten minutes of
    // 10 x 1800 - 9 x 2 frames) is 00:10:00;00 again, and frame -1 is 23:59:59;29. The same
    // frames non-drop read 00:01:00:00 and 00:09:59:12.
    struct Df { int frame; double fps; int h, m, s, f; bool phase; };
    for (const Df& c : {Df{1799, 30000.0 / 1001, 0, 0, 59, 29, false}, Df{1800, 29.97, 0, 1, 0, 2, false},
                        Df{3598, 29.97, 0, 2, 0, 2, false}, Df{17982, 29.97, 0, 10, 0, 0, false},
                        Df{17983, 29.97, 0, 10, 0, 1, false}, Df{-1, 29.97, 23, 59, 59, 29, false},
                        // 59.94: 4 labels a minute (pairs :00 and :01); frame 3600 is label 3604, pair 2.
                        Df{3600, 60000.0 / 1001, 0, 1, 0, 2, false}, Df{3601, 59.94, 0, 1, 0, 2, true}}) {
        const Imf::Header h = header_of(c.frame, c.fps, true);
        ASSERT_TRUE(Imf::hasTimeCode(h)) << c.frame;
        const Imf::TimeCode tc = Imf::timeCode(h);
        EXPECT_TRUE(tc.dropFrame()) << c.frame;
        EXPECT_EQ(tc.hours(), c.h) << c.frame;
        EXPECT_EQ(tc.minutes(), c.m) << c.frame;
        EXPECT_EQ(tc.seconds(), c.s) << c.frame;
        EXPECT_EQ(tc.frame(), c.f) << c.frame << " at " << c.fps;
        EXPECT_EQ(tc.fieldPhase(), c.phase) << c.frame;
    }
    const Imf::TimeCode ndf = Imf::timeCode(header_of(17982, 29.97));
    EXPECT_FALSE(ndf.dropFrame());
    EXPECT_EQ(ndf.minutes(), 9);
    EXPECT_EQ(ndf.seconds(), 59);
    EXPECT_EQ(ndf.frame(), 12);
    EXPECT_FALSE(Imf::timeCode(header_of(1800, 24, true)).dropFrame());  // only at 29.97 and 59.94
    const Imf::Header fast = header_of(1070, 120);
    EXPECT_FALSE(Imf::hasTimeCode(fast));
    ASSERT_TRUE(Imf::hasFramesPerSecond(fast));
    EXPECT_EQ(Imf::framesPerSecond(fast).n, 120);
    EXPECT_EQ(fast.typedAttribute<Imf::IntAttribute>("dyntex:frame").value(), 1070);
    fs::remove_all(dir);
}

TEST(ExrPlate, APartThatIsNotOverSaysItsBlendMode) {
    // A compositor rebuilding the composite from the parts needs the merge each took.
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("blend");
    const std::string path = (dir / "shot.1001.exr").string();
    PlateFrameView v = view_of(r.frame);
    ASSERT_GE(v.layers.size(), 2u);
    v.layers[1].blend = "multiply";
    v.layers[0].blend = "normal";
    v.layers[1].name = "leaf 1 \u00e9";  // no identifier: the part is "leaf_1___" and says the name
    ASSERT_TRUE(write_plate(path, v, {}));
    Imf::MultiPartInputFile in(path.c_str());
    EXPECT_EQ(in.header(2).name(), "leaf_1___");
    const auto* own = in.header(2).findTypedAttribute<Imf::StringAttribute>("dyntex:layer");
    ASSERT_NE(own, nullptr);
    EXPECT_EQ(own->value(), "leaf 1 \u00e9");
    EXPECT_EQ(in.header(1).findTypedAttribute<Imf::StringAttribute>("dyntex:layer"), nullptr);  // its own name
    const auto* a = in.header(2).findTypedAttribute<Imf::StringAttribute>("dyntex:blend");
    ASSERT_NE(a, nullptr);
    EXPECT_EQ(a->value(), "multiply");
    EXPECT_EQ(in.header(1).findTypedAttribute<Imf::StringAttribute>("dyntex:blend"), nullptr);  // over: nothing
    EXPECT_EQ(in.header(0).findTypedAttribute<Imf::StringAttribute>("dyntex:blend"), nullptr);
    fs::remove_all(dir);
}

TEST(ExrPlate, LayerVectorsInEachLayerPart) {
    // layer_vectors: every layer part gets "<part>.forward.u" ... over its data window, the layer's
    // own vectors exactly (float), v flipped up like the composite's.
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("layer_vectors");
    const std::string path = (dir / "shot.1001.exr").string();
    PlateOptions o;
    o.layer_vectors = true;
    PlateFrameView v = view_of(r.frame);
    for (std::size_t l = 0; l < v.layers.size(); ++l) {
        v.layers[l].forward = &r.frame.layers[l].forward;
        v.layers[l].backward = &r.frame.layers[l].backward;
    }
    ASSERT_TRUE(write_plate(path, v, o));
    Imf::MultiPartInputFile in(path.c_str());
    ASSERT_EQ(in.parts(), 4);
    double moving = 0;
    for (int p = 1; p < in.parts(); ++p) {
        const render::LayerFrame& lf = r.frame.layers[static_cast<std::size_t>(p - 1)];
        const std::string name = in.header(p).name();
        const Imath::Box2i dw = in.header(p).dataWindow();
        ASSERT_EQ(dw.max.x - dw.min.x + 1, lf.image.width) << name;
        const int w = lf.image.width, h = lf.image.height;
        std::vector<float> fu(static_cast<std::size_t>(w) * h), fv(fu.size()), bu(fu.size()), bv(fu.size());
        Imf::FrameBuffer fb;
        const std::pair<const char*, std::vector<float>*> ch[4] = {{"forward.u", &fu}, {"forward.v", &fv}, {"backward.u", &bu}, {"backward.v", &bv}};
        for (const auto& [c, buf] : ch) {
            ASSERT_NE(in.header(p).channels().findChannel(name + "." + c), nullptr) << name << "." << c;
            EXPECT_EQ(in.header(p).channels().findChannel(name + "." + c)->type, Imf::FLOAT);
            fb.insert(name + "." + c, Imf::Slice::Make(Imf::FLOAT, buf->data(), dw, sizeof(float), sizeof(float) * w));
        }
        Imf::InputPart part(in, p);
        part.setFrameBuffer(fb);
        part.readPixels(dw.min.y, dw.max.y);
        for (std::size_t i = 0; i < fu.size(); ++i) {
            ASSERT_EQ(fu[i], lf.forward[i * 2]) << name;
            ASSERT_EQ(fv[i], -lf.forward[i * 2 + 1]) << name;
            ASSERT_EQ(bu[i], lf.backward[i * 2]) << name;
            ASSERT_EQ(bv[i], -lf.backward[i * 2 + 1]) << name;
            moving += std::abs(fu[i]);
        }
    }
    EXPECT_GT(moving, 1.0);
    PlateExpectation ex;
    ex.width = r.frame.width;
    ex.height = r.frame.height;
    ex.part_names = {"composite", "background", "culm", "leaf"};
    ex.layer_vectors = true;
    EXPECT_TRUE(check_plate(path, ex));
    // A layer view without vectors gets zero channels (the part layout does not depend on it).
    PlateFrameView bare = view_of(r.frame);
    ASSERT_TRUE(write_plate(path, bare, o));
    EXPECT_TRUE(check_plate(path, ex));
    fs::remove_all(dir);
}

// Every codec writes a plate OpenImageIO reads back under its name: the colour within half
// rounding for the lossless ones and within each lossy codec's bound, the float vectors exact but
// under pxr24 (24-bit floats); a DWA level is written as dwaCompressionLevel and trades size for
// error.
TEST(ExrPlate, HalfSinglePartAndCompressions) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("modes");
    ASSERT_EQ(plate_compression_names().size(), 10u);
    ASSERT_EQ(plate_compression_names()[0], "zip");
    std::vector<float> zip_px;  // zip's colour read back: what every half channel holds losslessly
    for (const std::string& name : plate_compression_names()) {
        Result<PlateCompression> c = parse_plate_compression(name);
        ASSERT_TRUE(c) << name;
        EXPECT_EQ(to_string(c.value()), name);
        PlateOptions o;
        o.compression = c.value();
        o.single_part = name == "piz";
        const std::string path = (dir / (name + ".exr")).string();
        ASSERT_TRUE(write_plate(path, view_of(r.frame), o)) << name;
        auto in = OIIO::ImageInput::open(path);
        ASSERT_TRUE(in) << name;
        const OIIO::ImageSpec& spec = in->spec();
        EXPECT_EQ(spec.get_string_attribute("compression").substr(0, name.size()), name);
        EXPECT_EQ(spec.channelformat(0), OIIO::TypeDesc::HALF) << name;
        const char* const vector_names[4] = {"forward.u", "forward.v", "backward.u", "backward.v"};
        EXPECT_EQ(spec.channelformat(spec.channelindex("forward.u")), OIIO::TypeDesc::FLOAT) << name;
        int parts = 1;
        while (in->seek_subimage(parts, 0)) ++parts;
        EXPECT_EQ(parts, o.single_part ? 1 : 4) << name;
        in->seek_subimage(0, 0);
        const auto npx = static_cast<std::size_t>(r.frame.width) * r.frame.height;
        std::vector<float> px(npx * 4), vec(npx * 4), one(npx);
        ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data()));
        for (int k = 0; k < 4; ++k) {
            const int ch = spec.channelindex(vector_names[k]);
            ASSERT_GE(ch, 0) << name;
            ASSERT_TRUE(in->read_image(0, 0, ch, ch + 1, OIIO::TypeDesc::FLOAT, one.data()));
            for (std::size_t i = 0; i < npx; ++i) vec[i * 4 + static_cast<std::size_t>(k)] = one[i];
        }
        double worst = 0, worst_vec = 0;
        for (std::size_t i = 0; i < px.size(); ++i) worst = std::max(worst, double(std::abs(px[i] - r.frame.composite.pixels[i])));
        for (std::size_t i = 0; i < npx; ++i) {
            const float want[4] = {r.frame.forward[i * 2], -r.frame.forward[i * 2 + 1], r.frame.backward[i * 2],
                                   -r.frame.backward[i * 2 + 1]};
            for (int k = 0; k < 4; ++k) worst_vec = std::max(worst_vec, double(std::abs(vec[i * 4 + k] - want[k])));
        }
        const bool dwa = name == "dwaa" || name == "dwab", b44 = name == "b44" || name == "b44a";
        if (name == "zip") zip_px = px;
        // DWA quantises R, G, B only: alpha is kept as it is.
        if (dwa) {
            for (std::size_t i = 0; i < npx; ++i) ASSERT_EQ(px[i * 4 + 3], zip_px[i * 4 + 3]) << name << " alpha at " << i;
        }
        EXPECT_LT(worst, dwa || b44 ? 0.05 : 2e-3) << name;
        EXPECT_LE(worst_vec, name == "pxr24" ? 1e-3 : 0.0) << name;
        EXPECT_EQ(spec.find_attribute("dwaCompressionLevel") != nullptr || spec.find_attribute("openexr:dwaCompressionLevel") != nullptr, dwa) << name;
    }
    EXPECT_FALSE(parse_plate_compression("lzw"));
    EXPECT_NE(parse_plate_compression("lzw").error().message.find("zip, zips, piz"), std::string::npos);
    // A higher DWA level: a smaller file, a larger error; the level is in the header.
    std::uintmax_t bytes[2];
    double err[2];
    const float levels[2] = {5.0f, 400.0f};
    for (int k = 0; k < 2; ++k) {
        PlateOptions o;
        o.compression = PlateCompression::Dwaa;
        o.dwa_level = levels[k];
        o.single_part = true;
        const std::string path = (dir / ("dwa" + std::to_string(k) + ".exr")).string();
        ASSERT_TRUE(write_plate(path, view_of(r.frame), o));
        bytes[k] = fs::file_size(path);
        Imf::InputFile f(path.c_str());
        const auto* level = f.header().findTypedAttribute<Imf::FloatAttribute>("dwaCompressionLevel");
        ASSERT_NE(level, nullptr);
        EXPECT_EQ(level->value(), levels[k]);
        auto in = OIIO::ImageInput::open(path);
        ASSERT_TRUE(in);
        std::vector<float> px(static_cast<std::size_t>(r.frame.width) * r.frame.height * 4);
        ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data()));
        err[k] = 0;
        for (std::size_t i = 0; i < px.size(); ++i) err[k] += std::abs(px[i] - r.frame.composite.pixels[i]);
    }
    EXPECT_LT(bytes[1], bytes[0]);
    EXPECT_GT(err[1], err[0]);
    fs::remove_all(dir);
}

// Every part's pixels, as OpenImageIO reads them (float), one vector a part.
static std::vector<std::vector<float>> all_parts(const std::string& path) {
    std::vector<std::vector<float>> out;
    auto in = OIIO::ImageInput::open(path);
    if (!in) return out;
    for (int sub = 0; in->seek_subimage(sub, 0); ++sub) {
        const OIIO::ImageSpec& spec = in->spec();
        std::vector<float> px(spec.image_pixels() * static_cast<std::size_t>(spec.nchannels));
        if (!in->read_image(sub, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, px.data())) return {};
        out.push_back(std::move(px));
    }
    return out;
}

TEST(ExrPlate, ZipLevelTradesSizeForTimeWithTheSamePixels) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("ziplevel");
    // zip, zips and dwaa (whose alpha, vectors and tables are deflated) at deflate levels 1, 4
    // and 9: every part of every level reads back as the default level's, the files differ,
    // and zip's shrink as the level rises.
    for (const PlateCompression c : {PlateCompression::Zip, PlateCompression::Zips, PlateCompression::Dwaa}) {
        const std::string name = to_string(c);
        ASSERT_TRUE(uses_zip_level(c)) << name;
        std::uintmax_t bytes[3];
        std::vector<std::vector<float>> pixels[3];
        const int levels[3] = {1, kDefaultZipLevel, 9};
        for (int k = 0; k < 3; ++k) {
            PlateOptions o;
            o.compression = c;
            o.zip_level = levels[k];
            const std::string path = (dir / (name + std::to_string(levels[k]) + ".exr")).string();
            ASSERT_TRUE(write_plate(path, view_of(r.frame), o)) << name;
            bytes[k] = fs::file_size(path);
            pixels[k] = all_parts(path);
            ASSERT_EQ(pixels[k].size(), 1 + r.frame.layers.size()) << name;
        }
        EXPECT_EQ(pixels[0], pixels[1]) << name << ": level 1 is lossless";
        EXPECT_EQ(pixels[2], pixels[1]) << name << ": level 9 is lossless";
        EXPECT_NE(bytes[0], bytes[1]) << name << ": the level reached the codec";
        if (c != PlateCompression::Dwaa) {
            EXPECT_GT(bytes[0], bytes[1]) << name;
            EXPECT_GE(bytes[1], bytes[2]) << name;
        }
    }
    // Codecs that do not deflate (pxr24 keeps zlib's own level) ignore it.
    for (const PlateCompression c : {PlateCompression::Piz, PlateCompression::Rle, PlateCompression::None,
                                     PlateCompression::B44, PlateCompression::Pxr24})
        EXPECT_FALSE(uses_zip_level(c)) << to_string(c);
    // A level deflate does not have is refused, naming it; nothing is left behind.
    for (const int bad : {0, 10}) {
        PlateOptions o;
        o.zip_level = bad;
        const std::string path = (dir / "bad.exr").string();
        const Status st = write_plate(path, view_of(r.frame), o);
        ASSERT_FALSE(st);
        EXPECT_NE(st.error().message.find("zip level is 1 to 9, not " + std::to_string(bad)), std::string::npos)
            << st.error().message;
        EXPECT_FALSE(fs::exists(path));
    }
    fs::remove_all(dir);
}

TEST(ExrPlate, ReferenceToolsListPartsAndMotionChannels) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("tools");
    const std::string path = (dir / "p.1001.exr").string();
    PlateOptions o;
    o.chromaticities = kAP1;
    ASSERT_TRUE(write_plate(path, view_of(r.frame), o));
    const std::string eh = run("exrheader '" + path + "'");
    for (const char* s : {"composite", "background", "culm", "leaf", "forward.u", "backward.v", "culm.A",
                          "framesPerSecond", "timeCode", "chromaticities"})
        EXPECT_NE(eh.find(s), std::string::npos) << s << "\n" << eh;
    const std::string oi = run("oiiotool -a --info -v '" + path + "'");
    for (const char* s : {"composite", "culm", "leaf", "forward.u", "forward.v", "backward.u", "backward.v", "4 subimages"})
        EXPECT_NE(oi.find(s), std::string::npos) << s << "\n" << oi;
    // OpenEXR's C core library (a reader apart from the C++ one the plates are written with), in
    // its strict mode, which refuses a header that breaks the file format's rules.
    const std::string ei = run("exrinfo --strict --verbose --all-metadata '" + path + "'; echo \"exit $?\"");
    for (const char* s : {"parts: 4", "part 1: composite", "part 3: culm", "'forward.u': float", "'culm.A': half",
                          "framesPerSecond: rational", "chromaticities: chromaticities", "exit 0"})
        EXPECT_NE(ei.find(s), std::string::npos) << s << "\n" << ei;
    fs::remove_all(dir);
}

// A plate with overscan: the display window is the canvas and the data windows reach past it
// (the composite's by the overscan on every side, as exrheader and oiiotool read them); pixels
// land where the renderer drew them, the layer parts' too. check_plate wants this render's
// overscan, and a kept plate's preview is made of its display window.
TEST(ExrPlate, OverscanGrowsTheDataWindowsPastTheDisplayWindow) {
    render::TestSceneOptions so;
    so.width = 96;
    so.height = 64;
    so.stems = 2;
    so.leaf_stems = 1;
    const render::TestScene scene = render::make_swaying_plant(so);
    render::RenderOptions ro;
    ro.overscan = 8;
    auto ren = render::Renderer::create(scene.rig, scene.stack, scene.cards, ro);
    ASSERT_TRUE(ren);
    const render::FrameImage f = ren->render(scene.motion, 0.3);
    ASSERT_EQ(f.composite.width, 96 + 16);
    const fs::path dir = temp_dir("overscan");
    const std::string path = (dir / "p.1001.exr").string();
    PlateOptions o;
    o.half = false;
    PlateFrameView v = view_of(f);
    v.overscan = f.overscan;
    ASSERT_TRUE(write_plate(path, v, o));

    const std::string eh = run("exrheader '" + path + "'");
    EXPECT_NE(eh.find("dataWindow (type box2i): (-8 -8) - (103 71)"), std::string::npos) << eh;
    EXPECT_NE(eh.find("displayWindow (type box2i): (0 0) - (95 63)"), std::string::npos) << eh;
    const std::string oi = run("oiiotool --info -v '" + path + "'");
    EXPECT_NE(oi.find("pixel data origin: x=-8, y=-8"), std::string::npos) << oi;
    EXPECT_NE(oi.find("full/display size: 96 x 64"), std::string::npos) << oi;

    Imf::MultiPartInputFile in(path.c_str());
    for (int p = 0; p < in.parts(); ++p) {
        const Imf::Header& h = in.header(p);
        const Imath::Box2i d = h.dataWindow();
        const int w = d.max.x - d.min.x + 1, rows = d.max.y - d.min.y + 1;
        const std::string prefix = p == 0 ? "" : h.name() + ".";
        const ImageRGBA& im = p == 0 ? f.composite : f.layers[static_cast<std::size_t>(p - 1)].image;
        const int x0 = p == 0 ? 0 : f.layers[static_cast<std::size_t>(p - 1)].x;
        const int y0 = p == 0 ? 0 : f.layers[static_cast<std::size_t>(p - 1)].y;
        ASSERT_EQ(w, im.width) << p;
        EXPECT_EQ(d.min.x, x0 - 8) << p;
        EXPECT_EQ(d.min.y, y0 - 8) << p;
        std::vector<float> a(static_cast<std::size_t>(w) * rows);
        Imf::FrameBuffer fb;
        fb.insert(prefix + "A", Imf::Slice::Make(Imf::FLOAT, a.data(), d, sizeof(float), sizeof(float) * w));
        Imf::InputPart part(in, p);
        part.setFrameBuffer(fb);
        part.readPixels(d.min.y, d.max.y);
        for (int y = 0; y < rows; ++y)
            for (int x = 0; x < w; ++x)
                ASSERT_EQ(a[static_cast<std::size_t>(y) * w + x], im.at(x, y)[3]) << p << " " << x << "," << y;
    }

    PlateExpectation ex;
    ex.width = 96;
    ex.height = 64;
    ex.overscan = 8;
    ex.part_names = plate_part_names({"background", "culm", "leaf"}, false);
    const Status ok = check_plate(path, ex);
    EXPECT_TRUE(ok) << ok.error().to_string();
    ex.overscan = 0;
    const Status other = check_plate(path, ex);
    ASSERT_FALSE(other);
    EXPECT_NE(other.error().message.find("overscan"), std::string::npos) << other.error().to_string();

    Result<ImageRGBA> shown = read_plate_composite(path);
    ASSERT_TRUE(shown) << shown.error().to_string();
    ASSERT_EQ(shown->width, 96);
    ASSERT_EQ(shown->height, 64);
    for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 96; ++x)
            for (int c = 0; c < 4; ++c) ASSERT_EQ(shown->at(x, y)[c], f.composite.at(x + 8, y + 8)[c]) << x << "," << y;
    fs::remove_all(dir);
}

TEST(ExrPlate, CheckFindsCompleteAndDamagedPlates) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("check");
    const std::string path = (dir / "p.exr").string();
    ASSERT_TRUE(write_plate(path, view_of(r.frame), {}));
    PlateExpectation ex;
    ex.width = r.frame.width;
    ex.height = r.frame.height;
    ex.part_names = plate_part_names({"background", "culm", "leaf"}, false);
    EXPECT_TRUE(check_plate(path, ex));
    // No temporary file is left beside it.
    int files = 0;
    for (const auto& e : fs::directory_iterator(dir)) { (void)e; ++files; }
    EXPECT_EQ(files, 1);
    PlateExpectation wrong = ex;
    wrong.part_names.pop_back();
    EXPECT_FALSE(check_plate(path, wrong));
    wrong = ex;
    wrong.width += 1;
    EXPECT_FALSE(check_plate(path, wrong));
    // Truncated copies are refused.
    const auto size = fs::file_size(path);
    for (double frac : {0.3, 0.9}) {
        const std::string cut = (dir / "cut.exr").string();
        fs::copy_file(path, cut, fs::copy_options::overwrite_existing);
        fs::resize_file(cut, static_cast<std::uintmax_t>(size * frac));
        EXPECT_FALSE(check_plate(cut, ex)) << frac;
    }
    EXPECT_FALSE(check_plate((dir / "missing.exr").string(), ex));
    // A plate records the render that made it; asked for another render's key, it is refused
    // as such (where: the attribute), and a plate without a key is never this render's.
    PlateOptions keyed;
    keyed.render_key = "0123456789abcdef";
    const std::string kp = (dir / "keyed.exr").string();
    ASSERT_TRUE(write_plate(kp, view_of(r.frame), keyed));
    PlateExpectation want = ex;
    want.render_key = keyed.render_key;
    EXPECT_TRUE(check_plate(kp, want));
    EXPECT_TRUE(check_plate(kp, ex));  // no key asked for
    want.render_key = "fedcba9876543210";
    ASSERT_FALSE(check_plate(kp, want));
    EXPECT_EQ(check_plate(kp, want).error().where, "dyntex:renderKey");
    ASSERT_FALSE(check_plate(path, want));
    EXPECT_EQ(check_plate(path, want).error().where, "dyntex:renderKey");
    fs::remove_all(dir);
}

TEST(ExrPlate, SrgbRedLandsInAcescg) {
    // A pure sRGB red texel (1, 0, 0) -> ACEScg (0.6131, 0.0702, 0.0206), written as a float plate.
    Result<ColourConfig> cc = ColourConfig::load("");
    ASSERT_TRUE(cc) << cc.error().to_string();
    ImageRGBA red{2, 2, {}};
    for (int i = 0; i < 4; ++i) red.pixels.insert(red.pixels.end(), {1.0f, 0.0f, 0.0f, 1.0f});
    ASSERT_TRUE(cc->convert(red, "sRGB - Texture", "ACEScg"));
    auto ch = cc->chromaticities("ACEScg");
    ASSERT_TRUE(ch);
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(ch.value()[i], kAP1[i], 1e-4) << i;
    const fs::path dir = temp_dir("red");
    const std::string path = (dir / "red.exr").string();
    PlateFrameView v;
    v.composite = &red;
    PlateOptions o;
    o.half = false;
    o.chromaticities = ch.value();
    ASSERT_TRUE(write_plate(path, v, o));
    auto in = OIIO::ImageInput::open(path);
    ASSERT_TRUE(in);
    float px[16];
    ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px));
    EXPECT_NEAR(px[0], 0.6131, 1e-3);
    EXPECT_NEAR(px[1], 0.0702, 1e-3);
    EXPECT_NEAR(px[2], 0.0206, 1e-3);
    fs::remove_all(dir);
}

// An ACES container (SMPTE ST 2065-4): version field 2 with no flags (one scanline part, short
// names), acesImageContainerFlag 1, uncompressed, exactly R, G, B, A half, ACES (AP0)
// chromaticities with the ACES neutral; OpenEXR's AcesInputFile reads back the composite, sRGB red
// at ACES2065-1's (0.4397, 0.0898, 0.0175); check_plate tells it from an ordinary plate.
TEST(ExrPlate, AcesContainerIsSt2065_4) {
    Result<ColourConfig> cc = ColourConfig::load("");
    ASSERT_TRUE(cc) << cc.error().to_string();
    EXPECT_EQ(cc->space_name("aces_interchange"), "ACES2065-1");
    ImageRGBA red{6, 6, {}};
    for (int i = 0; i < 36; ++i) red.pixels.insert(red.pixels.end(), {1.0f, 0.0f, 0.0f, 1.0f});
    ASSERT_TRUE(cc->convert(red, "sRGB - Texture", "ACES2065-1"));
    for (int c = 0; c < 4; ++c) red.pixels[static_cast<std::size_t>(7 * 4 + c)] = 0.0f;  // (1, 1): transparent
    const fs::path dir = temp_dir("aces");
    const std::string path = (dir / "aces.exr").string();
    PlateFrameView v;
    v.composite = &red;
    v.overscan = 1;
    PlateOptions o;
    o.aces_container = true;
    o.colour_space = "ACES2065-1";
    o.half = false;                         // not read: a container is half
    o.compression = PlateCompression::Dwaa;  // nor this (nor its level)
    ASSERT_TRUE(write_plate(path, v, o));
    {
        std::ifstream f(path, std::ios::binary);
        std::int32_t head[2] = {0, 0};
        f.read(reinterpret_cast<char*>(head), sizeof head);
        EXPECT_EQ(head[0], 20000630);  // OpenEXR's magic number
        EXPECT_EQ(head[1], 2);         // version 2, no tiled, long-name, deep or multi-part flag
    }
    Imf::MultiPartInputFile mp(path.c_str());
    EXPECT_EQ(mp.parts(), 1);
    const Imf::Header& h = mp.header(0);
    const auto* flag = h.findTypedAttribute<Imf::IntAttribute>("acesImageContainerFlag");
    ASSERT_NE(flag, nullptr);
    EXPECT_EQ(flag->value(), 1);
    EXPECT_EQ(h.compression(), Imf::NO_COMPRESSION);
    EXPECT_EQ(h.findTypedAttribute<Imf::FloatAttribute>("dwaCompressionLevel"), nullptr);
    EXPECT_EQ(h.lineOrder(), Imf::INCREASING_Y);
    EXPECT_EQ(h.displayWindow(), Imath::Box2i({0, 0}, {3, 3}));
    EXPECT_EQ(h.dataWindow(), Imath::Box2i({-1, -1}, {4, 4}));
    std::vector<std::string> channels;
    for (auto it = h.channels().begin(); it != h.channels().end(); ++it) {
        channels.emplace_back(it.name());
        EXPECT_EQ(it.channel().type, Imf::HALF) << it.name();
    }
    EXPECT_EQ(channels, (std::vector<std::string>{"A", "B", "G", "R"}));
    ASSERT_TRUE(Imf::hasChromaticities(h));
    const Imf::Chromaticities& ch = Imf::chromaticities(h);
    const float ap0[8] = {0.7347f, 0.2653f, 0.0f, 1.0f, 0.0001f, -0.077f, 0.32168f, 0.33767f};
    const float got[8] = {ch.red.x, ch.red.y, ch.green.x, ch.green.y, ch.blue.x, ch.blue.y, ch.white.x, ch.white.y};
    for (int i = 0; i < 8; ++i) EXPECT_NEAR(got[i], ap0[i], 1e-5) << i;
    Imf::AcesInputFile in(path);
    std::vector<Imf::Rgba> px(36);
    in.setFrameBuffer(px.data() + 1 + 6, 1, 6);
    in.readPixels(-1, 4);
    EXPECT_NEAR(float(px[0].r), 0.4397, 1e-3);
    EXPECT_NEAR(float(px[0].g), 0.0898, 1e-3);
    EXPECT_NEAR(float(px[0].b), 0.0175, 1e-3);
    EXPECT_EQ(float(px[0].a), 1.0f);
    for (std::size_t i = 0; i < 36; ++i) {
        EXPECT_EQ(float(px[i].r), float(Imath::half(red.pixels[i * 4]))) << i;
        EXPECT_EQ(float(px[i].a), red.pixels[i * 4 + 3]) << i;
    }
    PlateExpectation ex;
    ex.width = 4;
    ex.height = 4;
    ex.overscan = 1;
    ex.part_names = {"composite"};
    ex.motion_vectors = false;
    ex.half = true;
    ex.aces_container = true;
    EXPECT_TRUE(check_plate(path, ex));
    // An ordinary plate of the same picture is not a container.
    const std::string plain = (dir / "plain.exr").string();
    o.aces_container = false;
    o.half = true;
    ASSERT_TRUE(write_plate(plain, v, o));
    const Status not_aces = check_plate(plain, ex);
    ASSERT_FALSE(not_aces);
    EXPECT_NE(not_aces.error().message.find("not an ACES container"), std::string::npos) << not_aces.error().to_string();
    fs::remove_all(dir);
}

// PlateOptions::metadata: one string attribute per entry in every part's header; a name the
// writer sets itself, or one an EXR header cannot hold short, is refused before anything is written.
TEST(ExrPlate, MetadataInEveryPart) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("metadata");
    const std::string path = (dir / "m.exr").string();
    PlateOptions o;
    o.metadata = {{"studio:shot", "sq010_sh020"}, {"owner", "Studio"}};
    ASSERT_TRUE(write_plate(path, view_of(r.frame), o));
    Imf::MultiPartInputFile in(path.c_str());
    ASSERT_GT(in.parts(), 1);
    for (int p = 0; p < in.parts(); ++p) {
        const auto* shot = in.header(p).findTypedAttribute<Imf::StringAttribute>("studio:shot");
        const auto* owner = in.header(p).findTypedAttribute<Imf::StringAttribute>("owner");
        ASSERT_TRUE(shot && owner) << p;
        EXPECT_EQ(shot->value(), "sq010_sh020");
        EXPECT_EQ(owner->value(), "Studio");
    }
    for (const char* bad : {"chromaticities", "dyntex:frame", "oiio:ColorSpace", "", "with space", "0lead",
                            "a_name_longer_than_thirty_one_chars"}) {
        EXPECT_NE(plate_attribute_problem(bad), "") << bad;
        PlateOptions b;
        b.metadata = {{bad, "x"}};
        const std::string q = (dir / "bad.exr").string();
        const Status st = write_plate(q, view_of(r.frame), b);
        ASSERT_FALSE(st) << bad;
        EXPECT_NE(st.error().where.find(bad), std::string::npos) << st.error().to_string();
        EXPECT_FALSE(fs::exists(q)) << bad;
    }
    EXPECT_EQ(plate_attribute_problem("studio:shot.v2"), "");
    fs::remove_all(dir);
}

TEST(ExrPlate, FramePatterns) {
    EXPECT_EQ(expand_frame_pattern("plates/shot.####.exr", 1001), "plates/shot.1001.exr");
    EXPECT_EQ(expand_frame_pattern("plates/shot.######.exr", 1001), "plates/shot.001001.exr");
    EXPECT_EQ(expand_frame_pattern("plates/shot.%04d.exr", 7), "plates/shot.0007.exr");
    EXPECT_EQ(expand_frame_pattern("plates/shot.%d.exr", 7), "plates/shot.7.exr");
    // A negative frame keeps its sign in front, as printf does, in both spellings.
    EXPECT_EQ(expand_frame_pattern("plates/shot.####.exr", -1), "plates/shot.-001.exr");
    EXPECT_EQ(expand_frame_pattern("plates/shot.%04d.exr", -1), "plates/shot.-001.exr");
    EXPECT_EQ(expand_frame_pattern("plates/shot.####.exr", -12345), "plates/shot.-12345.exr");
    // The frame token is the last one: a '#' or '%d' earlier is the name's ("p #1001.####.exr"
    // was written for "p #.####.exr").
    EXPECT_EQ(expand_frame_pattern("plates/p #.####.exr", 7), "plates/p #.0007.exr");
    EXPECT_EQ(expand_frame_pattern("take#2/p.####.exr", 7), "take#2/p.0007.exr");
    EXPECT_EQ(expand_frame_pattern("take%3d/p.%04d.exr", 7), "take%3d/p.0007.exr");
    EXPECT_EQ(expand_frame_pattern("plates/p.%4d.exr", 7), "plates/p.   7.exr");
    std::size_t t0 = 0, t1 = 0;
    ASSERT_TRUE(find_frame_token("a#/b ##.###.exr", t0, t1));
    EXPECT_EQ(t0, 8u);
    EXPECT_EQ(t1, 11u);
    EXPECT_FALSE(find_frame_token("plates/shot.exr", t0, t1));
    EXPECT_EQ(expand_frame_pattern("plates/shot.exr", 12), "plates/shot.0012.exr");
    // The files such a pattern names, as a render's messages give them.
    EXPECT_EQ(with_frame_token("plates/shot.exr"), "plates/shot.####.exr");
    EXPECT_EQ(with_frame_token("plates.v2/shot"), "plates.v2/shot.####");
    EXPECT_EQ(with_frame_token("plates/shot.%04d.exr"), "plates/shot.%04d.exr");
    EXPECT_EQ(plate_part_names({"leaf 1", "composite", "leaf_1", "9x"}, false),
              (std::vector<std::string>{"composite", "leaf_1", "composite_1", "leaf_1_1", "_9x"}));
}

// GIF counts in 1/100 s and browsers show a frame under 2/100 s for 1/10 s; OpenImageIO wrote
// 60 fps as 1/100 s and 120 fps and above with no delay and no loop at all. The timing keeps one
// frame in k, the fewest lasting 2/100 s, each shown round(100 k / fps) 1/100 s.
TEST(ExrPlate, PreviewGifTimingKeepsFastSequencesPlayable) {
    struct Case { double fps; int every, delay; };
    for (const Case& c : {Case{24, 1, 4}, Case{25, 1, 4}, Case{30, 1, 3}, Case{50, 1, 2}, Case{60, 2, 3}, Case{120, 3, 3},
                          Case{240, 5, 2}, Case{1, 1, 100}, Case{0.001, 1, 65535}}) {
        const GifTiming t = preview_gif_timing(c.fps);
        EXPECT_EQ(t.every, c.every) << c.fps;
        EXPECT_EQ(t.delay_cs, c.delay) << c.fps;
    }
    // Ten previews at 240 fps: frames 0 and 5, each with a delay of 2, and the loop extension.
    const fs::path dir = temp_dir("gif240");
    std::vector<std::string> pngs;
    for (int i = 0; i < 10; ++i) {
        std::vector<unsigned char> px(16 * 8 * 4, 255);
        for (std::size_t k = 0; k < px.size(); k += 4) px[k] = static_cast<unsigned char>(i * 25);
        pngs.push_back((dir / ("p" + std::to_string(i) + ".png")).string());
        ASSERT_TRUE(write_preview_png(pngs.back(), 16, 8, px));
    }
    const std::string gif = (dir / "fast.gif").string();
    GifTiming t;
    ASSERT_TRUE(write_preview_gif(gif, pngs, 240.0, 80, &t));
    EXPECT_EQ(t.frames, 2);
    std::ifstream f(gif, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    EXPECT_NE(bytes.find("NETSCAPE2.0"), std::string::npos);  // loops
    std::vector<int> delays;  // graphic control extensions: 21 f9 04, flags, delay (little-endian)
    for (std::size_t at = bytes.find("\x21\xf9\x04"); at != std::string::npos; at = bytes.find("\x21\xf9\x04", at + 1))
        delays.push_back(static_cast<unsigned char>(bytes[at + 4]) | static_cast<unsigned char>(bytes[at + 5]) << 8);
    EXPECT_EQ(delays, (std::vector<int>{2, 2}));
    fs::remove_all(dir);
}

// The preview GIF: previews of another size than the first, or a missing one, are refused with
// the frame named and nothing left behind; a good sequence gives one subimage a preview, scaled
// to the width asked. (Its pixels are checked by Pillow in tests/interop/test_preview_gif.py:
// OpenImageIO 2.4 decodes the delta frames after the first wrongly.)
TEST(ExrPlate, PreviewGifFramesAndErrors) {
    const fs::path dir = temp_dir("gif");
    auto png = [&](const std::string& name, int w, int h, unsigned char v) {
        std::vector<unsigned char> px(static_cast<std::size_t>(w) * h * 4, 255);
        for (std::size_t i = 0; i < px.size(); i += 4) px[i] = v;
        const std::string p = (dir / name).string();
        EXPECT_TRUE(write_preview_png(p, w, h, px));
        return p;
    };
    const std::string a = png("a.png", 200, 100, 10), b = png("b.png", 200, 100, 250), c = png("c.png", 100, 100, 10);
    const std::string gif = (dir / "loop.gif").string();
    ASSERT_TRUE(write_preview_gif(gif, {a, b, a}, 24.0, 80));
    auto in = OIIO::ImageInput::open(gif);
    ASSERT_TRUE(in);
    int n = 0;
    while (in->seek_subimage(n, 0)) ++n;
    EXPECT_EQ(n, 3);
    ASSERT_TRUE(in->seek_subimage(0, 0));
    EXPECT_EQ(in->spec().width, 80);
    EXPECT_EQ(in->spec().height, 40);
    std::vector<unsigned char> first(80 * 40 * 4);
    ASSERT_TRUE(in->read_image(0, 0, 0, 4, OIIO::TypeDesc::UINT8, first.data()));
    EXPECT_NEAR(first[(20 * 80 + 40) * 4], 10, 4);  // the first frame's red, through the palette
    in->close();
    for (const auto& frames : {std::vector<std::string>{a, c}, std::vector<std::string>{a, (dir / "none.png").string()}}) {
        fs::remove(gif);
        const Status s = write_preview_gif(gif, frames, 24.0, 80);
        ASSERT_FALSE(s);
        EXPECT_EQ(s.error().file, gif);
        EXPECT_NE(s.error().where.find("frame 1"), std::string::npos) << s.error().to_string();
        EXPECT_FALSE(fs::exists(gif));
        for (const auto& e : fs::directory_iterator(dir)) EXPECT_EQ(e.path().string().find(".tmp-"), std::string::npos) << e.path();
    }
}

// Cryptomatte's ids are MurmurHash3_x86_32 of the name with the exponent clamped (specification
// 1.2): the specification's own manifest example gives the bits of three names.
TEST(Cryptomatte, IdsAreTheSpecificationsExamples) {
    EXPECT_EQ(cryptomatte_hex(cryptomatte_id("bunny")), "13851a76");
    EXPECT_EQ(cryptomatte_hex(cryptomatte_id("default")), "42c9679f");
    EXPECT_EQ(cryptomatte_hex(cryptomatte_id("bunny_porcelain_mat")), "b24b26d4");
    EXPECT_EQ(cryptomatte_manifest({"default", "bunny"}), "{\"bunny\":\"13851a76\",\"default\":\"42c9679f\"}");
    // A hash whose exponent bits are all 0 or all 1 (a denormal, an infinity or a NaN) keeps its
    // sign and mantissa with the exponent clamped to 1 or 254: every id is a normal float.
    int clamped_low = 0, clamped_high = 0;
    for (int k = 0; k < 4000 && (clamped_low < 2 || clamped_high < 2); ++k) {
        const std::string name = "layer " + std::to_string(k);
        const std::uint32_t h = Imf::IDManifest::MurmurHash32(name);
        const float id = cryptomatte_id(name);
        ASSERT_TRUE(std::isnormal(id)) << name;
        std::uint32_t b = 0;
        std::memcpy(&b, &id, 4);
        const std::uint32_t e = (h >> 23) & 0xffu;
        EXPECT_EQ(b & 0x807fffffu, h & 0x807fffffu) << name;
        EXPECT_EQ((b >> 23) & 0xffu, e == 0 ? 1u : e == 255 ? 254u : e) << name;
        clamped_low += e == 0;
        clamped_high += e == 255;
    }
    EXPECT_GE(clamped_low, 1);
    EXPECT_GE(clamped_high, 1);
    EXPECT_EQ(cryptomatte_channels("CryptoLayer", 3),
              (std::vector<std::string>{"CryptoLayer00.R", "CryptoLayer00.G", "CryptoLayer00.B", "CryptoLayer00.A",
                                        "CryptoLayer01.R", "CryptoLayer01.G", "CryptoLayer01.B", "CryptoLayer01.A"}));
    EXPECT_EQ(cryptomatte_key("CryptoLayer").size(), 7u);
}

// The ID mattes go into the composite part as 32-bit float channels, the (id, share) pairs bit
// for bit (an odd last rank's missing pair zero), with the type's metadata and manifest; a
// check for a layout without them (or with other ranks) refuses the plate.
TEST(ExrPlate, CryptomatteChannelsAndManifest) {
    Rendered r = render_scene();
    const fs::path dir = temp_dir("cryptomatte");
    const std::string path = (dir / "c.exr").string();
    const auto npx = static_cast<std::size_t>(r.frame.width) * r.frame.height;
    // Three ranks of made-up pairs: every value must come back exactly.
    std::vector<float> ids(npx * 6);
    for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = (i % 2 == 0) ? cryptomatte_id("n" + std::to_string(i % 7)) : 1.0f / (1 + i % 13);
    PlateFrameView v = view_of(r.frame);
    v.id_matte = &ids;
    PlateOptions o;
    o.cryptomatte_ranks = 3;
    o.cryptomatte_names = {"n0", "n1", "n2", "n3", "n4", "n5", "n6"};
    ASSERT_TRUE(write_plate(path, v, o));
    Imf::MultiPartInputFile in(path.c_str());
    const Imf::Header& h = in.header(0);
    const std::string key = "cryptomatte/" + cryptomatte_key(kCryptomatteType) + "/";
    for (const auto& [attr, want] : std::vector<std::pair<std::string, std::string>>{
             {"name", "CryptoLayer"}, {"hash", "MurmurHash3_32"}, {"conversion", "uint32_to_float32"}}) {
        const auto* a = h.findTypedAttribute<Imf::StringAttribute>(key + attr);
        ASSERT_TRUE(a) << key + attr;
        EXPECT_EQ(a->value(), want);
    }
    const auto* manifest = h.findTypedAttribute<Imf::StringAttribute>(key + "manifest");
    ASSERT_TRUE(manifest);
    const nlohmann::json m = nlohmann::json::parse(manifest->value());
    EXPECT_EQ(m.size(), 7u);
    EXPECT_EQ(m["n3"], cryptomatte_hex(cryptomatte_id("n3")));
    const std::vector<std::string> chans = cryptomatte_channels(kCryptomatteType, 3);
    Imf::InputPart part(in, 0);
    Imf::FrameBuffer fb;
    const Imath::Box2i dw = h.dataWindow();
    std::vector<float> back(npx * chans.size());
    for (std::size_t c = 0; c < chans.size(); ++c) {
        const Imf::Channel* ch = h.channels().findChannel(chans[c]);
        ASSERT_TRUE(ch) << chans[c];
        EXPECT_EQ(ch->type, Imf::FLOAT) << chans[c];
        fb.insert(chans[c], Imf::Slice::Make(Imf::FLOAT, back.data() + c * npx, dw, sizeof(float),
                                             sizeof(float) * static_cast<std::size_t>(r.frame.width)));
    }
    part.setFrameBuffer(fb);
    part.readPixels(dw.min.y, dw.max.y);
    for (std::size_t i = 0; i < npx; ++i)
        for (std::size_t c = 0; c < chans.size(); ++c) {
            const float want = c < 6 ? ids[i * 6 + c] : 0.0f;
            ASSERT_EQ(std::memcmp(&back[c * npx + i], &want, 4), 0) << chans[c] << " px " << i;
        }
    // OpenImageIO lists the channels and the metadata.
    const std::string info = run("oiiotool --info -v '" + path + "'");
    EXPECT_NE(info.find("CryptoLayer00.R"), std::string::npos) << info;
    EXPECT_NE(info.find("cryptomatte/"), std::string::npos) << info;
    // A plate check expects exactly the ranks it is told of.
    PlateExpectation ex;
    ex.width = r.frame.width;
    ex.height = r.frame.height;
    std::vector<std::string> names;
    for (const auto& l : r.frame.layers) names.push_back(l.name);
    ex.part_names = plate_part_names(names, false);
    ex.cryptomatte_ranks = 3;
    EXPECT_TRUE(check_plate(path, ex));
    ex.cryptomatte_ranks = 0;
    EXPECT_FALSE(check_plate(path, ex));
    ex.cryptomatte_ranks = 6;
    EXPECT_FALSE(check_plate(path, ex));
    // Pairs that do not match the frame, or ID mattes in an ACES container, are refused.
    std::vector<float> short_ids(npx * 2);
    v.id_matte = &short_ids;
    EXPECT_FALSE(write_plate((dir / "bad.exr").string(), v, o));
    v.id_matte = &ids;
    o.aces_container = true;
    EXPECT_FALSE(write_plate((dir / "bad.exr").string(), v, o));
    EXPECT_FALSE(fs::exists(dir / "bad.exr"));
    fs::remove_all(dir);
}

// parse_timecode() is the inverse of the plates' own time code: the label OpenEXR reads back
// from a plate of day frame n parses to n (above 30 fps, to the first of n's pair), at every rate
// and both countings, across the minute and ten-minute boundaries drop-frame counting turns on.
TEST(ExrPlate, ParsedTimeCodesAreTheFramesThePlatesLabel) {
    const Rendered r = render_scene();
    const fs::path dir = temp_dir("parse_tc");
    const std::string path = (dir / "tc.exr").string();
    struct Rate { double fps; bool drop; };
    for (const Rate& rate : {Rate{24, false}, Rate{25, false}, Rate{30, false}, Rate{30000.0 / 1001, true},
                             Rate{30000.0 / 1001, false}, Rate{50, false}, Rate{60000.0 / 1001, true}})
        for (long long n : {0LL, 1LL, 1799LL, 1800LL, 1801LL, 3597LL, 17981LL, 17982LL, 107892LL, 2589407LL, 5178815LL}) {
            PlateOptions o;
            o.fps = rate.fps;
            o.drop_frame = rate.drop;
            o.frame = 0;
            o.timecode_offset = n;
            ASSERT_TRUE(write_plate(path, view_of(r.frame), o));
            Imf::MultiPartInputFile in(path.c_str());
            ASSERT_TRUE(Imf::hasTimeCode(in.header(0)));
            const Imf::TimeCode tc = Imf::timeCode(in.header(0));
            char label[16];
            std::snprintf(label, sizeof label, "%02d:%02d:%02d%c%02d", tc.hours(), tc.minutes(), tc.seconds(),
                          tc.dropFrame() ? ';' : ':', tc.frame());
            const Result<long long> back = parse_timecode(label, rate.fps, rate.drop);
            ASSERT_TRUE(back) << label << " at " << rate.fps << ": " << back.error().to_string();
            const bool pairs = std::lround(rate.fps) > 30;
            const long long day = rate.drop ? 144LL * (10 * 60 * std::lround(rate.fps) - 9 * (std::lround(rate.fps) / 15))
                                            : 86400LL * std::lround(rate.fps);
            const long long want = (n % day) - (pairs ? (n % day) % 2 : 0);
            EXPECT_EQ(back.value(), want) << label << " at " << rate.fps << (rate.drop ? " drop" : "");
        }
    // The labels themselves: README's 29.97 drop-frame example, an hour at 24, and refusals.
    EXPECT_EQ(parse_timecode("00:01:00;02", 30000.0 / 1001, true).value(), 1800);
    EXPECT_EQ(parse_timecode("01:00:00:00", 24, false).value(), 86400);
    for (const auto& [label, fps, drop] : std::vector<std::tuple<std::string, double, bool>>{
             {"00:01:00;00", 30000.0 / 1001, true},   // a label drop-frame counting skips
             {"00:00:00;05", 24, false},              // ';' without drop-frame
             {"00:00:00:24", 24, false}, {"24:00:00:00", 24, false}, {"00:60:00:00", 24, false},
             {"1:00:00:00", 24, false}, {"01:00:00:00 ", 24, false}, {"00:00:00:00", 120, false}}) {
        const Result<long long> bad = parse_timecode(label, fps, drop);
        EXPECT_FALSE(bad) << label << " at " << fps;
        if (!bad) continue;
        EXPECT_NE(bad.error().where.find(label), std::string::npos) << bad.error().to_string();
    }
    fs::remove_all(dir);
}
