// PSD vector masks (psd_path): the path's coverage against closed forms (areas of rectangles,
// a circle, their combinations), against Photoshop's own rasterisation (the stored pixels of the
// shape layers in psd-tools' files), and a pixel layer's vector mask through read_psd.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numeric>

#include "../../formats/layers/src/psd_path.hpp"
#include "../../formats/layers/src/psd_scan.hpp"
#include "bundled_colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/psd_writer.hpp"

using namespace dyntex;
using namespace dyntex::detail;
namespace fs = std::filesystem;

namespace {

// A corner knot (no curve) at canvas px (x, y) of a doc_w x doc_h document.
PsdKnot corner(double x, double y, int doc_w, int doc_h) {
    PsdKnot k;
    k.x = k.pre_x = k.post_x = x / doc_w;
    k.y = k.pre_y = k.post_y = y / doc_h;
    return k;
}
PsdSubpath rect(double x0, double y0, double x1, double y1, int dw, int dh, int op = 1) {
    PsdSubpath s;
    s.operation = op;
    s.knots = {corner(x0, y0, dw, dh), corner(x1, y0, dw, dh), corner(x1, y1, dw, dh), corner(x0, y1, dw, dh)};
    return s;
}
// Overlap of pixel (i, j) with the rectangle [x0, x1] x [y0, y1].
double overlap(int i, int j, double x0, double y0, double x1, double y1) {
    const double w = std::max(0.0, std::min(x1, i + 1.0) - std::max(x0, static_cast<double>(i)));
    const double h = std::max(0.0, std::min(y1, j + 1.0) - std::max(y0, static_cast<double>(j)));
    return w * h;
}
double sum(const std::vector<float>& v) { return std::accumulate(v.begin(), v.end(), 0.0); }

// This test's scratch folder for written PSDs.
fs::path scratch_dir() {
    const fs::path dir = fs::path(DYNTEX_BINARY_DIR) / "psd_path_test";
    fs::create_directories(dir);
    return dir;
}
// A vector mask of one triangle through canvas px (ax, ay), (bx, by), (cx, cy) of a W x W canvas.
PsdVectorMask triangle(double ax, double ay, double bx, double by, double cx, double cy, int W) {
    PsdVectorMask vm;
    PsdSubpath t;
    t.knots = {corner(ax, ay, W, W), corner(bx, by, W, W), corner(cx, cy, W, W)};
    vm.paths = {t};
    return vm;
}

// The 'vmsk' block of a mask: version 3, flags, a fill rule record, then per subpath its length
// record (knot count, operation) and knots, 8.24 fixed point, y first.
std::string vmsk_block(const PsdVectorMask& m) {
    std::string d;
    auto put = [&](std::uint32_t v, int n) {
        for (int i = n - 1; i >= 0; --i) d += static_cast<char>((v >> (8 * i)) & 0xffu);
    };
    auto fixed = [&](double v) { put(static_cast<std::uint32_t>(static_cast<std::int32_t>(std::lround(v * 16777216.0))), 4); };
    put(3, 4);
    put((m.invert ? 1u : 0u) | (m.disabled ? 4u : 0u), 4);
    put(6, 2);
    d += std::string(24, '\0');
    for (const PsdSubpath& s : m.paths) {
        put(s.closed ? 0 : 3, 2);
        put(static_cast<std::uint32_t>(s.knots.size()), 2);
        put(static_cast<std::uint16_t>(static_cast<std::int16_t>(s.operation)), 2);
        d += std::string(20, '\0');
        for (const PsdKnot& k : s.knots) {
            put(s.closed ? 1 : 4, 2);
            for (double v : {k.pre_y, k.pre_x, k.y, k.x, k.post_y, k.post_x}) fixed(v);
        }
    }
    return d;
}

}  // namespace

TEST(PsdPath, RectangleCoversEachPixelByItsOverlap) {
    // Exact area at fractional corners, also for a rectangle reaching off the grid.
    for (const auto& r : std::vector<std::array<double, 4>>{{2.25, 1.5, 7.5, 6.75}, {-5, 3.3, 3.6, 20}}) {
        PsdVectorMask m;
        m.paths = {rect(r[0], r[1], r[2], r[3], 10, 10)};
        const std::vector<float> c = psd_vector_mask_coverage(m, 10, 10, 0, 0, 10, 10);
        ASSERT_EQ(c.size(), 100u);
        for (int j = 0; j < 10; ++j)
            for (int i = 0; i < 10; ++i)
                EXPECT_NEAR(c[static_cast<std::size_t>(j * 10 + i)], overlap(i, j, r[0], r[1], r[2], r[3]), 1e-6) << i << "," << j;
    }
    // The same rectangle over a box elsewhere on the canvas: the box's own pixels.
    PsdVectorMask m;
    m.paths = {rect(12.5, 20.25, 17.75, 23, 64, 32)};
    const std::vector<float> c = psd_vector_mask_coverage(m, 64, 32, 10, 18, 12, 8);
    for (int j = 0; j < 8; ++j)
        for (int i = 0; i < 12; ++i)
            EXPECT_NEAR(c[static_cast<std::size_t>(j * 12 + i)], overlap(i + 10, j + 18, 12.5, 20.25, 17.75, 23), 1e-6);
}

TEST(PsdPath, SlantedEdgesAndCurvesKeepTheArea) {
    // A triangle: a third of the pixels' sum is not axis-aligned.
    PsdVectorMask tri;
    PsdSubpath t;
    t.knots = {corner(3.2, 2.7, 40, 40), corner(35.9, 11.3, 40, 40), corner(14.4, 37.1, 40, 40)};
    tri.paths = {t};
    const double area = 0.5 * std::abs((35.9 - 3.2) * (37.1 - 2.7) - (14.4 - 3.2) * (11.3 - 2.7));
    const std::vector<float> ct = psd_vector_mask_coverage(tri, 40, 40, 0, 0, 40, 40);
    EXPECT_NEAR(sum(ct), area, 1e-3);
    for (float v : ct) { EXPECT_GE(v, 0.0f); EXPECT_LE(v, 1.0f); }
    // A circle of four cubic arcs (k = 0.5523 r, as Photoshop's ellipse tool): area pi r^2 within
    // the arcs' own 3e-4 radial error; pixels 1 px inside are whole, 1 px outside empty.
    const double cx = 32.3, cy = 31.7, r = 20, k = 0.5522847498 * r;
    const int n = 64;
    PsdSubpath c;
    const double ax[4] = {cx + r, cx, cx - r, cx}, ay[4] = {cy, cy + r, cy, cy - r};
    const double tx[4] = {0, -k, 0, k}, ty[4] = {k, 0, -k, 0};  // tangent at each anchor, in path order
    for (int q = 0; q < 4; ++q) {
        PsdKnot kn;
        kn.x = ax[q] / n, kn.y = ay[q] / n;
        kn.pre_x = (ax[q] - tx[q]) / n, kn.pre_y = (ay[q] - ty[q]) / n;
        kn.post_x = (ax[q] + tx[q]) / n, kn.post_y = (ay[q] + ty[q]) / n;
        c.knots.push_back(kn);
    }
    PsdVectorMask circle;
    circle.paths = {c};
    const std::vector<float> cc = psd_vector_mask_coverage(circle, n, n, 0, 0, n, n);
    EXPECT_NEAR(sum(cc) / (M_PI * r * r), 1.0, 1e-3);
    for (int j = 0; j < n; ++j)
        for (int i = 0; i < n; ++i) {
            const double d = std::hypot(i + 0.5 - cx, j + 0.5 - cy);
            if (d < r - 1) {
                EXPECT_NEAR(cc[static_cast<std::size_t>(j * n + i)], 1.0f, 1e-5);
            } else if (d > r + 1) {
                EXPECT_NEAR(cc[static_cast<std::size_t>(j * n + i)], 0.0f, 1e-5);
            }
        }
}

TEST(PsdPath, ComponentsCombineByTheirOperation) {
    // Two overlapping rectangles, A = [2, 12] x [2, 10] (area 80), B = [8, 16] x [4, 14] (80),
    // overlapping in [8, 12] x [4, 10] (24); whole pixels, so every pixel is 0 or 1.
    const int W = 20;
    const double aA = 80, aB = 80, both = 24;
    const auto with = [&](int op_b) {
        PsdVectorMask m;
        m.paths = {rect(2, 2, 12, 10, W, W, 1), rect(8, 4, 16, 14, W, W, op_b)};
        return sum(psd_vector_mask_coverage(m, W, W, 0, 0, W, W));
    };
    EXPECT_NEAR(with(1), aA + aB - both, 1e-6);      // combine
    EXPECT_NEAR(with(2), aA - both, 1e-6);           // subtract B
    EXPECT_NEAR(with(3), both, 1e-6);                // intersect
    EXPECT_NEAR(with(0), aA + aB - 2 * both, 1e-6);  // exclude
    EXPECT_NEAR(with(-1), aA + aB - 2 * both, 1e-6); // one component: even-odd, the overlap is out
    // A subtract first acts on a full plane: the canvas minus A.
    PsdVectorMask sub;
    sub.paths = {rect(2, 2, 12, 10, W, W, 2)};
    EXPECT_NEAR(sum(psd_vector_mask_coverage(sub, W, W, 0, 0, W, W)), W * W - aA, 1e-6);
    // A hole (a rectangle inside another, one component) whichever way it winds.
    PsdVectorMask hole;
    PsdSubpath inner = rect(5, 5, 9, 8, W, W, -1);
    std::reverse(inner.knots.begin(), inner.knots.end());
    hole.paths = {rect(2, 2, 12, 10, W, W), inner};
    EXPECT_NEAR(sum(psd_vector_mask_coverage(hole, W, W, 0, 0, W, W)), aA - 12, 1e-6);
    // Inverted; and no path with the "fill everything" rule.
    PsdVectorMask inv;
    inv.invert = true;
    inv.paths = {rect(2, 2, 12, 10, W, W)};
    EXPECT_NEAR(sum(psd_vector_mask_coverage(inv, W, W, 0, 0, W, W)), W * W - aA, 1e-6);
    PsdVectorMask all;
    all.fill_all = true;
    EXPECT_NEAR(sum(psd_vector_mask_coverage(all, W, W, 0, 0, W, W)), W * W, 1e-6);
}

TEST(PsdPath, ParsesTheBlockAndRefusesDamagedOnes) {
    PsdVectorMask m;
    m.invert = true;
    m.paths = {rect(2.5, 3.25, 12, 10, 20, 20, 1), rect(8, 4, 16, 14, 20, 20, 2)};
    m.paths[1].closed = false;
    auto p = parse_psd_vector_mask(vmsk_block(m));
    ASSERT_TRUE(p.is_ok()) << p.error().to_string();
    EXPECT_TRUE(p->invert);
    EXPECT_FALSE(p->disabled);
    ASSERT_EQ(p->paths.size(), 2u);
    EXPECT_EQ(p->paths[1].operation, 2);
    EXPECT_FALSE(p->paths[1].closed);
    ASSERT_EQ(p->paths[0].knots.size(), 4u);
    EXPECT_NEAR(p->paths[0].knots[0].x, 2.5 / 20, 1e-7);
    EXPECT_NEAR(p->paths[0].knots[0].y, 3.25 / 20, 1e-7);

    std::string bad = vmsk_block(m);
    bad[8 + 26 + 1] = 42;  // the first subpath's record: an unknown type
    auto e = parse_psd_vector_mask(bad);
    ASSERT_FALSE(e.is_ok());
    EXPECT_NE(e.error().message.find("unknown type 42"), std::string::npos) << e.error().message;
    auto cut = parse_psd_vector_mask(vmsk_block(m).substr(0, 8 + 26 * 4));
    ASSERT_FALSE(cut.is_ok());
    EXPECT_NE(cut.error().message.find("cut short"), std::string::npos) << cut.error().message;
    std::string v2 = vmsk_block(m);
    v2[3] = 2;
    EXPECT_FALSE(parse_psd_vector_mask(v2).is_ok());
}

// Photoshop rasterised each shape layer's path into its stored pixels: our coverage of the same
// path agrees with that alpha (Photoshop's anti-aliasing is its own, so within a few levels at
// the edge, and exactly inside and outside).
TEST(PsdPath, ShapeLayersPathsMatchPhotoshopsOwnPixels) {
    const fs::path dir = fs::path(DYNTEX_SHARED_DIR) / "testdata" / "psd-tools";
    int checked = 0;
    // (transparentbg.psd's shape layer, 32-bit, has no stored pixels to compare with.)
    for (const char* name : {"group.psd", "hidden-groups.psd", "hidden-layer.psd", "mask.psd"}) {
        const std::string path = (dir / name).string();
        auto scan = scan_psd(path);
        ASSERT_TRUE(scan.is_ok()) << scan.error().to_string();
        LayerReadOptions opt;
        opt.check_flattened = false;
        auto stack = read_psd(path, test::bundled_colour_config(), opt);
        ASSERT_TRUE(stack.is_ok()) << stack.error().to_string();
        for (const PsdLayerRecord& rec : scan->records) {
            if (!rec.has_vector_mask || !rec.fill_content) continue;
            const Layer* l = nullptr;
            for (const Layer& x : stack->layers)
                if (x.name == rec.name) l = &x;
            ASSERT_NE(l, nullptr) << name << ": " << rec.name;
            auto vm = parse_psd_vector_mask(rec.vector_mask);
            ASSERT_TRUE(vm.is_ok()) << vm.error().message;
            const int w = l->image.width, h = l->image.height;
            const std::vector<float> cov = psd_vector_mask_coverage(vm.value(), scan->width, scan->height, l->x, l->y, w, h);
            double err = 0, worst = 0, n_edge = 0;
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x) {
                    const double a = l->image.at(x, y)[3], c = cov[static_cast<std::size_t>(y * w + x)];
                    err += std::abs(a - c);
                    worst = std::max(worst, std::abs(a - c));
                    n_edge += (c > 0 && c < 1) ? 1 : 0;
                    if (c == 0 || c == 1) {
                        EXPECT_NEAR(a, c, 1.5 / 255) << name << " " << rec.name << " at " << x << "," << y;
                    }
                }
            std::printf("%s '%s': mean |alpha - coverage| %.5f, worst %.4f, over %d x %d px\n", name, rec.name.c_str(),
                        err / (w * h), worst, w, h);
            EXPECT_LT(err / (w * h), 0.003) << name << " " << rec.name;
            EXPECT_LT(worst, 0.06) << name << " " << rec.name << " (" << n_edge << " edge pixels)";
            ++checked;
        }
    }
    EXPECT_GE(checked, 5);  // hidden-layer.psd has two
}

// A pixel layer's vector mask, through read_psd: its alpha is the path's coverage (times a user
// mask's, when it has one too); switched off, it is not applied and a note says so.
TEST(PsdPath, PixelLayersVectorMaskScalesItsAlpha) {
    const fs::path dir = scratch_dir();
    const int W = 32;
    const PsdVectorMask vm = triangle(3.2, 2.7, 29.9, 11.3, 14.4, 30.1, W);
    const std::vector<float> cov = psd_vector_mask_coverage(vm, W, W, 0, 0, W, W);
    const auto make = [&](const std::string& name, bool disabled, bool user_mask) {
        PsdDocument doc;
        doc.width = doc.height = W;
        PsdLayer l;
        l.name = "leaf";
        l.x = 2, l.y = 1, l.width = 28, l.height = 30;
        for (int i = 0; i < l.width * l.height; ++i) l.rgba.insert(l.rgba.end(), {200, 40, 30, 255});
        PsdVectorMask m = vm;
        m.disabled = disabled;
        l.extra_blocks.push_back({"vmsk", vmsk_block(m)});
        if (user_mask) {  // the left half shown
            PsdMask um;
            um.x = 0, um.y = 0, um.width = W / 2, um.height = W;
            um.values.assign(static_cast<std::size_t>(um.width * um.height), 255);
            um.default_colour = 0;
            l.mask = um;
        }
        doc.layers.push_back(l);
        const std::string path = (dir / name).string();
        EXPECT_TRUE(write_psd(path, doc).is_ok());
        auto r = read_psd(path, test::bundled_colour_config(), {});
        EXPECT_TRUE(r.is_ok()) << r.error().to_string();
        return r.value();
    };
    for (const bool user_mask : {false, true}) {
        const LayerStack s = make(user_mask ? "vector_and_user_mask.psd" : "vector_mask.psd", false, user_mask);
        ASSERT_EQ(s.layers.size(), 1u);
        const Layer& l = s.layers[0];
        for (const std::string& n : s.notes) EXPECT_EQ(n.find("vector mask"), std::string::npos) << n;
        for (int y = 0; y < l.image.height; ++y)
            for (int x = 0; x < l.image.width; ++x) {
                const int cx = l.x + x, cy = l.y + y;
                const float want = cov[static_cast<std::size_t>(cy * W + cx)] * (user_mask && cx >= W / 2 ? 0.0f : 1.0f);
                ASSERT_NEAR(l.image.at(x, y)[3], want, 1e-6) << cx << "," << cy;
            }
    }
    const LayerStack off = make("vector_mask_off.psd", true, false);
    bool noted = false;
    for (const std::string& n : off.notes) noted = noted || n.find("vector mask that is switched off") != std::string::npos;
    EXPECT_TRUE(noted);
    for (int y = 0; y < off.layers[0].image.height; ++y)
        for (int x = 0; x < off.layers[0].image.width; ++x) ASSERT_EQ(off.layers[0].image.at(x, y)[3], 1.0f);
}

// A group's vector mask masks each of its layers (so it moves with them), over the layers' box.
TEST(PsdPath, GroupsVectorMaskMasksEachOfItsLayers) {
    const fs::path dir = scratch_dir();
    const int W = 24;
    PsdVectorMask vm;
    vm.paths = {rect(3.5, 2.25, 20.75, 9.5, W, W)};
    PsdDocument doc;
    doc.width = doc.height = W;
    doc.layers.push_back(psd_group_end());
    for (int k = 0; k < 2; ++k) {
        PsdLayer l;
        l.name = k == 0 ? "left" : "right";
        l.x = k == 0 ? 0 : 12, l.y = 0, l.width = 12, l.height = W;
        for (int i = 0; i < l.width * l.height; ++i) l.rgba.insert(l.rgba.end(), {90, 160, 60, 255});
        doc.layers.push_back(l);
    }
    PsdLayer g = psd_group("grove");
    g.extra_blocks.push_back({"vmsk", vmsk_block(vm)});
    doc.layers.push_back(g);
    const std::string path = (dir / "group_vector_mask.psd").string();
    ASSERT_TRUE(write_psd(path, doc).is_ok());
    auto r = read_psd(path, test::bundled_colour_config(), {});
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 2u);
    for (const Layer& l : r->layers)
        for (int y = 0; y < l.image.height; ++y)
            for (int x = 0; x < l.image.width; ++x)
                ASSERT_NEAR(l.image.at(x, y)[3], overlap(l.x + x, l.y + y, 3.5, 2.25, 20.75, 9.5), 1e-6)
                    << l.name << " " << x << "," << y;
}

// A 32-bit file's shape layer has no stored pixels (transparentbg.psd): it is drawn from its
// solid colour (black) through its vector mask, and matches the file's flattened picture, which
// holds that one layer, to within Photoshop's own anti-aliasing at the edge.
TEST(PsdPath, ShapeLayerWithoutPixelsIsDrawnFromItsColourAndPath) {
    const std::string path = (fs::path(DYNTEX_SHARED_DIR) / "testdata" / "psd-tools" / "transparentbg.psd").string();
    auto r = read_psd(path, test::bundled_colour_config(), {});
    ASSERT_TRUE(r.is_ok()) << r.error().to_string();
    ASSERT_EQ(r->layers.size(), 1u);
    const Layer& l = r->layers[0];
    EXPECT_EQ(l.name, "Shape 1");
    bool noted = false;
    for (const std::string& n : r->notes) noted = noted || n.find("drawn from its solid colour through its vector mask") != std::string::npos;
    EXPECT_TRUE(noted);
    const ImageRGBA& flat = r->composite;
    double err = 0, worst = 0;
    for (int y = 0; y < flat.height; ++y)
        for (int x = 0; x < flat.width; ++x) {
            const int lx = x - l.x, ly = y - l.y;
            const bool in = lx >= 0 && ly >= 0 && lx < l.image.width && ly < l.image.height;
            const float a = in ? l.image.at(lx, ly)[3] : 0.0f;
            if (in) {
                for (int c = 0; c < 3; ++c) ASSERT_EQ(l.image.at(lx, ly)[c], 0.0f);  // black
            }
            // The flattened picture is the shape over white (OpenImageIO reads it opaque), in
            // linear light (a 32-bit file): its alpha there is 1 - R.
            const double d = std::abs(a - (1.0 - flat.at(x, y)[0]));
            err += d;
            worst = std::max(worst, d);
        }
    std::printf("transparentbg.psd: mean |alpha - Photoshop's flattened alpha| %.5f, worst %.3f\n",
                err / (flat.width * flat.height), worst);
    EXPECT_LT(err / (flat.width * flat.height), 0.001);
    EXPECT_LT(worst, 0.2);  // psd-tools' exact coverage differs from it by 0.19 too
}

// "Does the painting add up?" with a vector mask: Photoshop anti-aliases a path its own way
// (here: the flattened picture from 4 x 4 samples a pixel, dyntex's coverage is exact), and
// differences confined to the edge are no reason for a note; a missing layer still is.
TEST(PsdPath, EdgeAntiAliasingAloneDoesNotMakeThePaintingDiffer) {
    const fs::path dir = scratch_dir();
    const int W = 48;
    const PsdVectorMask vm = triangle(4.2, 3.7, 44.9, 15.3, 19.4, 45.1, W);
    // The triangle's coverage by 4 x 4 samples a pixel.
    const auto inside = [](double x, double y) {
        const auto side = [&](double ax, double ay, double bx, double by) { return (bx - ax) * (y - ay) - (by - ay) * (x - ax); };
        const double s1 = side(4.2, 3.7, 44.9, 15.3), s2 = side(44.9, 15.3, 19.4, 45.1), s3 = side(19.4, 45.1, 4.2, 3.7);
        return (s1 >= 0 && s2 >= 0 && s3 >= 0) || (s1 <= 0 && s2 <= 0 && s3 <= 0);
    };
    PsdDocument doc;
    doc.width = doc.height = W;
    PsdLayer bg;
    bg.name = "paper";
    bg.width = bg.height = W;
    for (int i = 0; i < W * W; ++i) bg.rgba.insert(bg.rgba.end(), {235, 228, 210, 255});
    PsdLayer leaf;
    leaf.name = "leaf";
    leaf.width = leaf.height = W;
    for (int i = 0; i < W * W; ++i) leaf.rgba.insert(leaf.rgba.end(), {40, 110, 30, 255});
    leaf.extra_blocks.push_back({"vmsk", vmsk_block(vm)});
    doc.layers = {bg, leaf};
    doc.composite.resize(static_cast<std::size_t>(W * W * 4));
    for (int y = 0; y < W; ++y)
        for (int x = 0; x < W; ++x) {
            int n = 0;
            for (int sy = 0; sy < 4; ++sy)
                for (int sx = 0; sx < 4; ++sx) n += inside(x + (sx + 0.5) / 4, y + (sy + 0.5) / 4);
            const double a = n / 16.0;
            const std::uint8_t px[4] = {static_cast<std::uint8_t>(std::lround(235 + a * (40 - 235))),
                                        static_cast<std::uint8_t>(std::lround(228 + a * (110 - 228))),
                                        static_cast<std::uint8_t>(std::lround(210 + a * (30 - 210))), 255};
            std::copy(px, px + 4, &doc.composite[static_cast<std::size_t>((y * W + x) * 4)]);
        }
    LayerReadOptions opt;
    opt.working_space = "sRGB - Texture";  // blend where Photoshop does, in the art's encoding
    opt.check_flattened = true;
    const auto differs = [&](const PsdDocument& d, const std::string& name) {
        const std::string path = (dir / name).string();
        EXPECT_TRUE(write_psd(path, d).is_ok());
        auto r = read_psd(path, test::bundled_colour_config(), opt);
        EXPECT_TRUE(r.is_ok()) << r.error().to_string();
        for (const std::string& n : r->notes)
            if (n.find("do not add up") != std::string::npos) return true;
        return false;
    };
    EXPECT_FALSE(differs(doc, "aa_only.psd"));
    // Without its vector mask the leaf covers the whole paper: that is reported.
    PsdDocument unmasked = doc;
    unmasked.layers[1].extra_blocks.clear();
    EXPECT_TRUE(differs(unmasked, "aa_unmasked.psd"));
}
