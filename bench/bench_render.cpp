// bench_render: (1) deform + rasterise one 1920x1080 bamboo frame (~1000 bones) on one core, no
// EXR encoding (target < 10 ms); (2) a full 240-frame render with writing vs OpenImageIO alone
// writing the same 240 frames with the same compression and part layout (target <= 1.5x).
// Prints JSON. Usage: bench_render [frames=240] [threads=2]; bench_render profile N [full] renders
// N composite-only frames (or, with `full`, with layer images and vectors) to profile the frame
// loop, and prints their median CPU time and a hash of the last frame's bytes (a speed change
// must not change it); bench_render codecs writes one bamboo plate (layer parts and vectors)
// with each EXR codec and prints its size, median write time (wall: taskset -c 0 for one core)
// and worst colour error.
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <complex>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <thread>

#include <time.h>

#include <nlohmann/json.hpp>

#include "dyntex/formats/colour.hpp"
#include "dyntex/formats/layer_stack_io.hpp"
#include "dyntex/formats/plate_writer.hpp"
#include "dyntex/formats/shot_json.hpp"
#include "dyntex/render/renderer.hpp"
#include "dyntex/rig/regions.hpp"

using namespace dyntex;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

static double secs(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }
// CPU time of this thread (s): the one-core figures do not count time the core spent elsewhere
// on a shared machine.
static double thread_cpu_s() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

// Median thread CPU time (ms) of n calls f(i).
template <class F>
static double median_cpu_ms(int n, F&& f) {
    std::vector<double> t;
    for (int i = 0; i < n; ++i) {
        const double a = thread_cpu_s();
        f(i);
        t.push_back((thread_cpu_s() - a) * 1e3);
    }
    std::sort(t.begin(), t.end());
    return t.empty() ? 0.0 : t[t.size() / 2];
}

static void die(const Error& e) {
    std::cerr << "bench_render: " << e.to_string() << "\n";
    std::exit(1);
}

int main(int argc, char** argv) {
    const long frames = argc > 1 ? std::atol(argv[1]) : 240;
    const int threads = argc > 2 ? std::atoi(argv[2]) : 2;
    const std::string shot_path = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/bamboo/bamboo.shot.json";
    Result<ShotData> shot = load_shot(shot_path);
    if (!shot) die(shot.error());
    Result<ColourConfig> cc = ColourConfig::load(shot->ocio_config);
    if (!cc) die(cc.error());
    Result<LayerStack> stack = load_layer_stack(shot.value(), cc.value());
    if (!stack) die(stack.error());
    Result<CardSet> cards = build_cards(shot->rig, stack.value(), RegionOptions{});
    if (!cards) die(cards.error());
    // A sway of every bone (harmonics 3 and 4 of the loop): moves every card.
    Motion motion;
    motion.period = shot->period;
    motion.fps = shot->fps;
    for (std::size_t b = 0; b < shot->rig.bones.size(); ++b) {
        Channel c;
        c.index = static_cast<int>(b);
        c.harmonics = {0.0, 0.0, std::polar(0.1, 0.7 * b), std::polar(0.03, 1.3 * b)};
        motion.channels.push_back(c);
    }
    std::size_t triangles = 0;
    for (const auto& m : cards->meshes) triangles += m.triangles.size();

    // (1) One core, one frame: median CPU time of 15 frames, composite only and with layers + vectors.
    auto one_frame = [&](bool full, const CardSet& set, double scale = 1.0) {
        render::RenderOptions ro;
        ro.fps = shot->fps;
        ro.layer_images = full;
        ro.motion_vectors = full;
        ro.scale = scale;
        auto r = render::Renderer::create(shot->rig, stack.value(), set, ro);
        if (!r) die(r.error());
        render::FrameImage f;
        return median_cpu_ms(15, [&](int i) { r->render_into(motion, 0.37 * i, f); });
    };
    // `bench_render profile N [full]`: only N frames (for perf record), no JSON.
    if (argc > 2 && std::string(argv[1]) == "profile") {
        const bool full = argc > 3 && std::string(argv[3]) == "full";
        render::RenderOptions ro;
        ro.fps = shot->fps;
        ro.layer_images = full;
        ro.motion_vectors = full;
        auto r = render::Renderer::create(shot->rig, stack.value(), cards.value(), ro);
        if (!r) die(r.error());
        render::FrameImage f;
        const double ms = median_cpu_ms(std::atoi(argv[2]), [&](int i) { r->render_into(motion, 0.37 * i, f); });
        // FNV-1a over every float buffer of the last frame.
        std::uint64_t h = 1469598103934665603ull;
        auto add = [&](const std::vector<float>& v) {
            const auto* b = reinterpret_cast<const unsigned char*>(v.data());
            for (std::size_t i = 0; i < v.size() * sizeof(float); ++i) h = (h ^ b[i]) * 1099511628211ull;
        };
        add(f.composite.pixels);
        add(f.forward);
        add(f.backward);
        for (const auto& l : f.layers) add(l.image.pixels);
        std::cout << ms << " ms CPU per frame (median), last frame hash " << std::hex << h << std::dec << "\n";
        return 0;
    }
    // `bench_render codecs`: what each --compression costs and gives on one bamboo plate.
    if (argc > 1 && std::string(argv[1]) == "codecs") {
        render::RenderOptions ro;
        ro.fps = shot->fps;
        auto r = render::Renderer::create(shot->rig, stack.value(), cards.value(), ro);
        if (!r) die(r.error());
        const render::FrameImage f = r->render(motion, 1.0);
        PlateFrameView v;
        v.composite = &f.composite;
        v.forward = &f.forward;
        v.backward = &f.backward;
        for (const auto& l : f.layers) v.layers.push_back({l.name, l.x, l.y, &l.image});
        const fs::path dir = fs::temp_directory_path() / ("dyntex_bench_codecs_" + std::to_string(::getpid()));
        fs::create_directories(dir);
        nlohmann::ordered_json rows = nlohmann::ordered_json::array();
        // Every codec at its default level, then zip at deflate levels 1 and 9 (--zip-level).
        std::vector<std::pair<std::string, int>> cases;
        for (const std::string& name : plate_compression_names()) cases.emplace_back(name, 0);
        cases.emplace_back("zip", 1);
        cases.emplace_back("zip", 9);
        for (const auto& [name, level] : cases) {
            PlateOptions o;
            o.fps = shot->fps;
            o.compression = parse_plate_compression(name).value();
            if (level > 0) o.zip_level = level;
            const std::string p = (dir / (name + std::to_string(level) + ".exr")).string();
            // Wall time (run it under taskset -c 0 for one core): OpenEXR compresses in its own
            // threads once OpenImageIO has opened an EXR, which this thread's CPU time misses.
            std::vector<double> t;
            for (int k = 0; k < 5; ++k) {
                const auto t0 = Clock::now();
                if (Status st = write_plate(p, v, o); !st) die(st.error());
                t.push_back(secs(t0, Clock::now()) * 1e3);
            }
            std::sort(t.begin(), t.end());
            const double ms = t[t.size() / 2];
            // The composite's worst colour error against the float frame (half rounding for the
            // lossless codecs).
            auto in = OIIO::ImageInput::open(p);
            if (!in) die(Error{p, "", "cannot read it back"});
            std::vector<float> px(f.composite.pixels.size());
            in->read_image(0, 0, 0, 4, OIIO::TypeDesc::FLOAT, px.data());
            double worst = 0;
            for (std::size_t i = 0; i < px.size(); ++i) worst = std::max(worst, double(std::abs(px[i] - f.composite.pixels[i])));
            nlohmann::ordered_json row{{"compression", name}};
            if (uses_zip_level(o.compression)) row["zip_level"] = o.zip_level;
            row["bytes"] = fs::file_size(p);
            row["write_ms"] = ms;
            row["worst_composite_error"] = worst;
            rows.push_back(row);
        }
        fs::remove_all(dir);
        std::cout << nlohmann::ordered_json{{"bench", "render codecs"}, {"shot", "bamboo"}, {"canvas", {f.width, f.height}},
                                            {"parts", 1 + f.layers.size()}, {"plates", rows}}.dump(2)
                  << "\n";
        return 0;
    }
    const double ms_composite = one_frame(false, cards.value());
    // A floor no rasteriser of float frames gets under: copying one painted background (RGBA
    // float, the canvas) into a frame, as every frame begins. Median of 15, buffers pre-faulted.
    const double ms_copy = [&] {
        const std::size_t n = static_cast<std::size_t>(stack->canvas_width) * stack->canvas_height * 4;
        std::vector<float> src(n, 0.5f), dst(n, 0.0f);
        const double ms = median_cpu_ms(15, [&](int i) {
            src[static_cast<std::size_t>(i)] = static_cast<float>(i);  // not a copy of the same bytes
            std::copy(src.begin(), src.end(), dst.begin());
        });
        if (dst[7] != 7.0f) std::cerr << "bench_render: copy check failed\n";
        return ms;
    }();
    // The second floor: every painted pixel of the moving layers drawn once, as a swayed frame
    // draws it, by the renderer's fastest path (a bilinear read of the float layer, four texels
    // as four 4-float vectors, at a sub-texel offset, summed into a 64 x 16 tile in cache), band
    // by band and layer by layer, with no triangle set-up, coverage test, mip level, composite or
    // overlap: a lower bound on the texel work of any CPU renderer of these layers. A frame
    // draws ~1.7 times as many texels (anti-aliased edges, triangles sharing an edge, cards
    // overlapping at joints). Median of 15.
    long floor_draws = 0;
    const double ms_draw_floor = [&] {
        std::vector<std::uint8_t> moving(stack->layers.size(), 0);
        for (const CardMesh& m : cards->meshes)
            for (const CardVertex& v : m.vertices)
                for (float w : v.weights)
                    if (w != 0) moving[static_cast<std::size_t>(m.layer)] = 1;
        // Runs of painted texels (any channel non-zero) on the layers' rows, by band, then layer.
        struct Run { const ImageRGBA* im; int x0, x1, y, cx, cy; };  // texels [x0, x1) of row y; canvas (cx, cy)
        std::vector<Run> runs;
        constexpr int kBand = 16;
        for (int band = 0; band * kBand < stack->canvas_height; ++band)
            for (std::size_t l = 0; l < stack->layers.size(); ++l) {
                const Layer& L = stack->layers[l];
                if (!moving[l] || !L.visible) continue;
                const ImageRGBA& im = L.image;
                for (int y = std::max(0, band * kBand - L.y); y < std::min(im.height - 1, band * kBand + kBand - L.y); ++y)
                    for (int x = 0; x < im.width - 1;) {
                        auto painted = [&](int i) { const float* q = im.at(i, y); return q[0] != 0 || q[1] != 0 || q[2] != 0 || q[3] != 0; };
                        if (!painted(x)) { ++x; continue; }
                        int e = x;
                        while (e < im.width - 1 && painted(e)) ++e;
                        runs.push_back({&im, x, e, y, L.x + x, L.y + y});
                        floor_draws += e - x;
                        x = e;
                    }
            }
        std::vector<float> tile(64 * kBand * 4, 0.0f);
        using v4 = float __attribute__((vector_size(16)));
        const float a = 0.37f, b = 0.21f;  // the sub-texel offset of every read
        const float w00 = (1 - a) * (1 - b), w10 = a * (1 - b), w01 = (1 - a) * b, w11 = a * b;
        const double ms = median_cpu_ms(15, [&](int) {
            for (const Run& r : runs) {
                const std::size_t stride = static_cast<std::size_t>(r.im->width) * 4;
                const float* p = r.im->at(r.x0, r.y);
                float* o = &tile[((r.cy % kBand) * 64) * 4];
                for (int x = r.x0, c = r.cx; x < r.x1; ++x, ++c, p += 4) {
                    v4 q00, q10, q01, q11, acc;
                    std::memcpy(&q00, p, 16);
                    std::memcpy(&q10, p + 4, 16);
                    std::memcpy(&q01, p + stride, 16);
                    std::memcpy(&q11, p + stride + 4, 16);
                    float* d = o + (c & 63) * 4;
                    std::memcpy(&acc, d, 16);
                    acc += w00 * q00 + w10 * q10 + w01 * q01 + w11 * q11;
                    std::memcpy(d, &acc, 16);
                }
            }
        });
        float sum = 0;
        for (float v : tile) sum += v;
        if (!(sum >= 0)) std::cerr << "bench_render: draw floor check failed\n";
        return ms;
    }();
    const double ms_full = one_frame(true, cards.value());
    // The same with 16 px cards (a third of the triangles, covering more transparent pixels): about
    // the same time, so the drawn pixels cost more than the mesh density.
    RegionOptions coarse;
    coarse.grid_px = 16;
    Result<CardSet> coarse_cards = build_cards(shot->rig, stack.value(), coarse);
    if (!coarse_cards) die(coarse_cards.error());
    std::size_t coarse_triangles = 0;
    for (const auto& m : coarse_cards->meshes) coarse_triangles += m.triangles.size();
    const double ms_coarse = one_frame(false, coarse_cards.value());
    // A half-size proxy (render --scale 0.5) of the same frames, as an animator checks a loop.
    const double ms_half = one_frame(false, cards.value(), 0.5), ms_half_full = one_frame(true, cards.value(), 0.5);

    // (2) Full render with writing (as `dyntex render` does it) vs OIIO alone writing the same
    // plates. Each plate is removed once written, in both runs, to bound disk use.
    const fs::path dir = fs::temp_directory_path() / ("dyntex_bench_render_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    render::RenderOptions ro;
    ro.fps = shot->fps;
    auto renderer = render::Renderer::create(shot->rig, stack.value(), cards.value(), ro);
    if (!renderer) die(renderer.error());
    PlateOptions po;
    po.fps = shot->fps;
    po.chromaticities = cc->chromaticities(shot->output_space).value();
    auto view_of = [](const render::FrameImage& f) {
        PlateFrameView v;
        v.composite = &f.composite;
        v.forward = &f.forward;
        v.backward = &f.backward;
        for (const auto& l : f.layers) v.layers.push_back({l.name, l.x, l.y, &l.image});
        return v;
    };
    const auto a = Clock::now();
    Status st = render::render_frames(
        renderer.value(), motion, frames, [&](long i) { return i / shot->fps; },
        [&](long i, const render::FrameImage& f) -> Status {
            PlateOptions o = po;
            o.frame = shot->start_frame + static_cast<int>(i);
            const std::string p = (dir / ("dyntex." + std::to_string(i) + ".exr")).string();
            Status s = write_plate(p, view_of(f), o);
            fs::remove(p);
            return s;
        },
        threads);
    if (!st) die(st.error());
    const double dyntex_s = secs(a, Clock::now());

    // OIIO alone: the same parts (composite RGBA half + float vectors, one RGBA half part per
    // layer over its data window), zip, same thread count over frames, pixels precomputed.
    const render::FrameImage frame = renderer->render(motion, 1.0);
    OIIO::attribute("exr_threads", 1);
    std::vector<OIIO::ImageSpec> specs;
    {
        OIIO::ImageSpec s(frame.width, frame.height, 8, OIIO::TypeDesc::HALF);
        s.channelnames = {"R", "G", "B", "A", "forward.u", "forward.v", "backward.u", "backward.v"};
        s.channelformats = {OIIO::TypeDesc::HALF, OIIO::TypeDesc::HALF, OIIO::TypeDesc::HALF, OIIO::TypeDesc::HALF,
                            OIIO::TypeDesc::FLOAT, OIIO::TypeDesc::FLOAT, OIIO::TypeDesc::FLOAT, OIIO::TypeDesc::FLOAT};
        s.alpha_channel = 3;
        s.attribute("compression", "zip");
        s.attribute("oiio:subimagename", "composite");
        specs.push_back(s);
    }
    const auto names = plate_part_names([&] { std::vector<std::string> n; for (auto& l : frame.layers) n.push_back(l.name); return n; }(), false);
    for (std::size_t l = 0; l < frame.layers.size(); ++l) {
        const auto& lf = frame.layers[l];
        OIIO::ImageSpec s(std::max(1, lf.image.width), std::max(1, lf.image.height), 4, OIIO::TypeDesc::HALF);
        s.x = lf.x; s.y = lf.y;
        s.full_x = 0; s.full_y = 0; s.full_width = frame.width; s.full_height = frame.height;
        const std::string& n = names[l + 1];
        s.channelnames = {n + ".R", n + ".G", n + ".B", n + ".A"};
        s.alpha_channel = 3;
        s.attribute("compression", "zip");
        s.attribute("oiio:subimagename", n);
        specs.push_back(s);
    }
    std::vector<float> comp8(static_cast<std::size_t>(frame.width) * frame.height * 8);
    for (std::size_t i = 0; i < static_cast<std::size_t>(frame.width) * frame.height; ++i) {
        for (int c = 0; c < 4; ++c) comp8[i * 8 + c] = frame.composite.pixels[i * 4 + c];
        comp8[i * 8 + 4] = frame.forward[i * 2]; comp8[i * 8 + 5] = -frame.forward[i * 2 + 1];
        comp8[i * 8 + 6] = frame.backward[i * 2]; comp8[i * 8 + 7] = -frame.backward[i * 2 + 1];
    }
    std::atomic<long> next{0};
    auto oiio_worker = [&] {
        for (long i; (i = next.fetch_add(1)) < frames;) {
            const std::string p = (dir / ("oiio." + std::to_string(i) + ".exr")).string();
            auto out = OIIO::ImageOutput::create(p);
            if (!out || !out->open(p, static_cast<int>(specs.size()), specs.data())) die(Error{p, "", "OIIO open failed"});
            out->write_image(OIIO::TypeDesc::FLOAT, comp8.data());
            for (std::size_t l = 0; l < frame.layers.size(); ++l) {
                out->open(p, specs[l + 1], OIIO::ImageOutput::AppendSubimage);
                const auto& im = frame.layers[l].image;
                static const float zero[4] = {0, 0, 0, 0};
                out->write_image(OIIO::TypeDesc::FLOAT, im.pixels.empty() ? zero : im.pixels.data());
            }
            out->close();
            fs::remove(p);
        }
    };
    const auto b = Clock::now();
    {
        std::vector<std::thread> pool;
        for (int k = 0; k < threads; ++k) pool.emplace_back(oiio_worker);
        for (auto& t : pool) t.join();
    }
    const double oiio_s = secs(b, Clock::now());
    fs::remove_all(dir);

    nlohmann::json j = {
        {"bench", "render"},
        {"shot", "bamboo"},
        {"canvas", {frame.width, frame.height}},
        {"bones", shot->rig.bones.size()},
        {"layers", stack->layers.size()},
        {"triangles", triangles},
        {"one_core_deform_rasterise_ms", {{"composite_only", ms_composite}, {"with_layers_and_motion_vectors", ms_full}, {"target_ms", 10},
                                          {"composite_only_grid16", ms_coarse}, {"grid16_triangles", coarse_triangles},
                                          {"background_copy_floor", ms_copy}, {"painted_texel_draws", floor_draws},
                                          {"texel_draw_floor", ms_draw_floor}, {"frame_floor", ms_copy + ms_draw_floor}}},
        {"one_core_half_scale_proxy_ms", {{"composite_only", ms_half}, {"with_layers_and_motion_vectors", ms_half_full}}},
        {"full_render", {{"frames", frames}, {"threads", threads}, {"compression", "zip"}, {"parts", specs.size()},
                         {"dyntex_render_and_write_s", dyntex_s}, {"oiio_write_only_s", oiio_s},
                         {"ratio", dyntex_s / oiio_s}, {"target_ratio", 1.5}}},
    };
    std::cout << j.dump(2) << "\n";
    return 0;
}
