// Image <-> skeleton correspondence (method.md 5, Fig. 6): the regions a1..a6 and the nearest fill.
#include "dyntex/rig/regions.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "dyntex/rig/opaque_masks.hpp"
#include "geometry.hpp"
#include "rig_topology.hpp"

namespace dyntex {

using rig_detail::opaque_mask;
using rig_detail::SegmentIndex;
using rig_detail::dir;
using rig_detail::normal_of;
using rig_detail::smoothstep01;
using rig_detail::Topo;
using rig_detail::topology;

namespace rig_detail {

Result<Topo> topology(const RigData& rig, const LayerStack& stack) {
    Topo t;
    const auto n = rig.bones.size();
    for (std::size_t b = 0; b < n; ++b) {
        const Bone& bone = rig.bones[b];
        if (bone.from < 0 || bone.to < 0 || bone.from >= static_cast<int>(rig.nodes.size()) ||
            bone.to >= static_cast<int>(rig.nodes.size()))
            return Error{"", "bone '" + bone.name + "'", "node index out of range", 1};
    }
    if (rig.parent_bone.size() == n) {
        t.parent = rig.parent_bone;
    } else {
        RigData copy = rig;
        const std::string err = build_topology(copy);
        if (!err.empty()) return Error{"", "rig", err, 1};
        t.parent = copy.parent_bone;
    }
    const std::vector<int> lm = match_layers(rig, stack);
    t.stack_layer.assign(n, -1);
    for (std::size_t b = 0; b < n; ++b) {
        const int li = rig.bones[b].layer;
        if (li < 0 || li >= static_cast<int>(lm.size()))
            return Error{"", "bone '" + rig.bones[b].name + "'", "layer index out of range", 1};
        if (lm[li] < 0)
            return Error{"", "bone '" + rig.bones[b].name + "'",
                         "names layer '" + rig.layer_names[li] + "', which the layer stack does not have", 1};
        t.stack_layer[b] = lm[li];
    }
    t.children.assign(n, {});
    for (std::size_t b = 0; b < n; ++b)
        if (t.parent[b] >= 0) t.children[t.parent[b]].push_back(static_cast<int>(b));
    t.main_child.assign(n, -1);
    for (std::size_t p = 0; p < n; ++p) {
        double best = -0.9;  // beyond ~155 degrees a bisector edge is meaningless
        for (int c : t.children[p]) {
            if (t.stack_layer[c] != t.stack_layer[p] || rig.bones[c].rect || rig.bones[p].rect) continue;
            const double d = glm::dot(dir(rig, static_cast<int>(p)), dir(rig, c));
            if (d > best) { best = d; t.main_child[p] = c; }
        }
    }
    return t;
}

}  // namespace rig_detail

namespace {
/// A pixel's label: background (and, while a row is built, opaque but not yet labelled), or a
/// bone index (>= 0).
constexpr int kBackground = -1;
/// kIn: the in_region value of a pixel inside some region. The row's working flags: kPlant inside
/// a plant region, kOverlap inside two or more (the overlap diagnostic), kHaveD row_d holds the
/// pixel's distance to its current bone and kInOwn says whether the pixel is inside that bone's
/// own outline (both set at its first overlap, kept as the bone changes).
constexpr std::uint8_t kIn = 1, kPlant = 2, kOverlap = 4, kHaveD = 8, kInOwn = 16, kCrossed = 32;

/// A segment in float with its 1/|AB|^2: squared distances without a division (as
/// SegmentIndex::d2, in float; used where regions overlap).
struct SegF {
    float ax = 0, ay = 0, abx = 0, aby = 0, inv = 0;
    static SegF of(glm::dvec2 a, glm::dvec2 b) {
        const glm::dvec2 ab = b - a;
        const double l2 = glm::dot(ab, ab);
        return {static_cast<float>(a.x), static_cast<float>(a.y), static_cast<float>(ab.x), static_cast<float>(ab.y),
                l2 > 0 ? static_cast<float>(1.0 / l2) : 0.0f};
    }
    /// Squared distance and the projection parameter t in [0, 1] of the nearest axis point.
    [[nodiscard]] float d2t(float px, float py, float& t) const {
        const float dx = px - ax, dy = py - ay;
        t = std::clamp((dx * abx + dy * aby) * inv, 0.0f, 1.0f);
        const float ex = dx - t * abx, ey = dy - t * aby;
        return ex * ex + ey * ey;
    }
};

/// Copies n bytes to dst with streaming stores where SSE2 has them: the full-size maps are
/// written once, row by row, and not read again here, so their lines need not be fetched
/// before being overwritten (ordinary stores read each line first: twice the memory traffic).
/// Callers end with stream_fence().
void stream_copy(void* dst, const void* src, std::size_t n) {
    auto* d = static_cast<unsigned char*>(dst);
    const auto* s = static_cast<const unsigned char*>(src);
#if defined(__SSE2__)
    const std::size_t head = std::min(n, (64 - reinterpret_cast<std::uintptr_t>(d) % 64) % 64);
    std::memcpy(d, s, head);  // up to the first whole line: lines are streamed whole
    d += head;
    s += head;
    n -= head;
    for (; n >= 64; n -= 64, d += 64, s += 64)
        for (int q = 0; q < 4; ++q)
            _mm_stream_si128(reinterpret_cast<__m128i*>(d + 16 * q), _mm_loadu_si128(reinterpret_cast<const __m128i*>(s + 16 * q)));
#endif
    std::memcpy(d, s, n);
}
void stream_fence() {
#if defined(__SSE2__)
    _mm_sfence();  // streaming stores are weakly ordered: visible to other threads after this
#endif
}

/// Inside a bone's own outline: squared axis distance d2 at axis parameter u against its
/// half-width there (linear between the three stations hw), with a pixel's tolerance.
bool within_outline(const std::array<float, 3>& hw, float d2, float u) {
    // hw[1] + (end - hw[1]) |2u - 1|, the end station on u's side picked by index (no branch:
    // which half a crossing pixel falls in is not predictable).
    const float wk = hw[1] + (hw[u < 0.5f ? 0 : 2] - hw[1]) * std::fabs(2 * u - 1);
    const float r = wk + 1.0f;
    return d2 <= r * r;
}

/// Distance (px) marched from p along e until the pixel under it is background (!opaque(x, y))
/// or off the image; half a pixel past the last opaque sample. 0 when p itself is background.
template <class Opaque>
double march(const Opaque& opaque, int w, int h, glm::dvec2 p, glm::dvec2 e, double cap) {
    double last = -0.5;
    for (double s = 0; s <= cap; s += 1.0) {
        const glm::dvec2 q = p + s * e;
        const int x = static_cast<int>(std::floor(q.x)), y = static_cast<int>(std::floor(q.y));
        if (x < 0 || y < 0 || x >= w || y >= h || !opaque(x, y)) break;
        last = s;
    }
    return last + 0.5;
}

/// Row spans of a polygon (even-odd): f(y, x0, x1) for each run of pixels, clipped to the
/// image, whose centres are inside. Half-open on both axes, with edges evaluated in a canonical
/// order, so two polygons sharing an edge never both claim a pixel.
template <class F>
void polygon_spans(const std::array<glm::dvec2, 6>& poly, int w, int h, F&& f) {
    double ylo = poly[0].y, yhi = poly[0].y;
    for (const auto& p : poly) { ylo = std::min(ylo, p.y); yhi = std::max(yhi, p.y); }
    const int y0 = std::max(0, static_cast<int>(std::ceil(ylo - 0.5)));
    const int y1 = std::min(h - 1, static_cast<int>(std::floor(yhi - 0.5)));
    // The edges once, in canonical order (lower end first); horizontal ones never cross a row.
    // Each edge's slope once: x(yc) = a.x + (yc - a.y) * slope (a multiply a row, not a divide;
    // the same expression for both polygons sharing the edge, so they still meet exactly).
    std::array<glm::dvec2, 6> ea{}, eb{};
    std::array<double, 6> slope{};
    int ne = 0;
    for (int i = 0; i < 6; ++i) {
        glm::dvec2 a = poly[i], b = poly[(i + 1) % 6];
        if (a.y > b.y || (a.y == b.y && a.x > b.x)) std::swap(a, b);
        if (a.y == b.y) continue;
        ea[ne] = a;
        slope[ne] = (b.x - a.x) / (b.y - a.y);
        eb[ne++] = b;
    }
    std::array<double, 6> xs{};
    for (int y = y0; y <= y1; ++y) {
        const double yc = y + 0.5;
        int n = 0;
        for (int i = 0; i < ne; ++i) {
            const glm::dvec2 a = ea[i], b = eb[i];
            if (!(a.y <= yc && yc < b.y)) continue;
            xs[n++] = a.x + (yc - a.y) * slope[i];
        }
        if (n == 2) {  // the usual case (a convex outline): no branch on which edge is left
            const double lo = std::min(xs[0], xs[1]), hi = std::max(xs[0], xs[1]);
            xs[0] = lo;
            xs[1] = hi;
        } else {
            for (int i = 1; i < n; ++i)  // insertion sort: at most 6 crossings
                for (int j = i; j > 0 && xs[j - 1] > xs[j]; --j) std::swap(xs[j - 1], xs[j]);
        }
        for (int k = 0; k + 1 < n; k += 2) {
            const int x0 = std::max(0, static_cast<int>(std::ceil(xs[k] - 0.5)));
            const int x1 = std::min(w - 1, static_cast<int>(std::ceil(xs[k + 1] - 0.5)) - 1);
            if (x1 >= x0) f(y, x0, x1);
        }
    }
}

int count_branches(const RigData& rig, const Topo& t, const std::vector<int>& bones) {
    // A chain starts at a root bone, at a bone hung on another layer's skeleton (a leaf on its
    // branch), or at a bone that is not the first to leave its start node.
    int n = 0;
    for (int b : bones) {
        if (t.parent[b] < 0 || t.stack_layer[t.parent[b]] != t.stack_layer[b]) { ++n; continue; }
        const auto& sib = t.children[t.parent[b]];
        if (sib.empty() || sib.front() != b) ++n;
    }
    (void)rig;
    return n;
}


/// Opaque runs of one layer image and its count (one pass over float alpha); the byte mask and
/// row spans only `with_mask` (the regions need the runs alone).
LayerMask mask_of(const ImageRGBA& img, float thr, bool with_mask) {
    LayerMask lm;
    const int w = img.width, h = img.height;
    lm.width = w;
    lm.height = h;
    lm.row_run.assign(static_cast<std::size_t>(h) + 1, 0);
    for (int y = 0; y < h; ++y) {
        lm.opaque += rig_detail::row_runs(img.pixels.data() + static_cast<std::size_t>(y) * w * 4 + 3, w, thr, lm.runs);
        lm.row_run[static_cast<std::size_t>(y) + 1] = static_cast<int>(lm.runs.size() / 2);
    }
    if (!with_mask) return lm;
    lm.mask.assign(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0);
    lm.row_lo.assign(static_cast<std::size_t>(h), w);
    lm.row_hi.assign(static_cast<std::size_t>(h), -1);
    for (int y = 0; y < h; ++y) {
        const int k0 = lm.row_run[static_cast<std::size_t>(y)], k1 = lm.row_run[static_cast<std::size_t>(y) + 1];
        if (k0 == k1) continue;
        std::uint8_t* mk = lm.mask.data() + static_cast<std::size_t>(y) * w;
        for (int k = k0; k < k1; ++k)
            std::fill(mk + lm.runs[2 * static_cast<std::size_t>(k)], mk + lm.runs[2 * static_cast<std::size_t>(k) + 1] + 1, 1);
        lm.row_lo[static_cast<std::size_t>(y)] = lm.runs[2 * static_cast<std::size_t>(k0)];
        lm.row_hi[static_cast<std::size_t>(y)] = lm.runs[2 * static_cast<std::size_t>(k1) - 1];
    }
    return lm;
}

Result<std::vector<RegionMap>> regions_impl(const RigData& rig, const LayerStack& stack, const OpaqueMasks* masks,
                                            const RegionOptions& opt, std::vector<LayerRegionReport>* report);

}  // namespace

OpaqueMasks opaque_masks(const LayerStack& stack, double alpha_threshold) {
    OpaqueMasks m;
    m.alpha_threshold = alpha_threshold;
    m.layers.reserve(stack.layers.size());
    for (const Layer& L : stack.layers) m.layers.push_back(mask_of(L.image, static_cast<float>(alpha_threshold), true));
    return m;
}

Status masks_match(const OpaqueMasks& masks, const LayerStack& stack) {
    if (masks.layers.size() != stack.layers.size())
        return Error{"", "", "opaque masks do not match the layer stack (layer count)", 1};
    for (std::size_t li = 0; li < stack.layers.size(); ++li) {
        const LayerMask& lm = masks.layers[li];
        const ImageRGBA& img = stack.layers[li].image;
        const auto w = static_cast<std::size_t>(img.width), h = static_cast<std::size_t>(img.height);
        if (lm.width != img.width || lm.height != img.height || lm.mask.size() != w * h || lm.row_lo.size() != h ||
            lm.row_hi.size() != h || lm.row_run.size() != h + 1)
            return Error{"", "layer '" + stack.layers[li].name + "'", "opaque mask does not match the layer image", 1};
    }
    return {};
}

Result<std::vector<RegionMap>> compute_regions(const RigData& rig, const LayerStack& stack,
                                               const RegionOptions& opt,
                                               std::vector<LayerRegionReport>* report) {
    return regions_impl(rig, stack, nullptr, opt, report);
}

Result<std::vector<RegionMap>> compute_regions(const RigData& rig, const LayerStack& stack,
                                               const OpaqueMasks& masks, const RegionOptions& opt,
                                               std::vector<LayerRegionReport>* report) {
    if (Status st = masks_match(masks, stack); !st) return st.error();
    RegionOptions o = opt;
    o.alpha_threshold = masks.alpha_threshold;
    return regions_impl(rig, stack, &masks, o, report);
}

namespace {

Result<std::vector<RegionMap>> regions_impl(const RigData& rig, const LayerStack& stack, const OpaqueMasks* masks,
                                            const RegionOptions& opt, std::vector<LayerRegionReport>* report) {
    auto topo_r = topology(rig, stack);
    if (!topo_r) return topo_r.error();
    const Topo& t = *topo_r;
    std::vector<std::vector<int>> layer_bones(stack.layers.size());
    for (std::size_t b = 0; b < rig.bones.size(); ++b) layer_bones[t.stack_layer[b]].push_back(static_cast<int>(b));

    std::vector<RegionMap> maps(stack.layers.size());
    std::vector<int> local_of(rig.bones.size(), -1);  // rig bone -> index among its layer's bones
    if (report) report->assign(stack.layers.size(), {});
    const float thr = static_cast<float>(opt.alpha_threshold);
    for (std::size_t li = 0; li < stack.layers.size(); ++li) {
        const auto t0 = std::chrono::steady_clock::now();
        const Layer& L = stack.layers[li];
        const int w = L.image.width, h = L.image.height;
        if (static_cast<std::size_t>(w) * h * 4 != L.image.pixels.size())
            return Error{"", "layer '" + L.name + "'", "image buffer size does not match its width x height", 1};
        RegionMap& m = maps[li];
        m.layer = static_cast<int>(li);
        m.width = w;
        m.height = h;
        const std::size_t npx = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
        const auto& bones = layer_bones[li];
        long opaque = 0, region_px = 0, overlap_px = 0, crossed_px = 0, covered = 0;
        // The layer's runs: prebuilt, or made here (a boneless layer's only counted, and only
        // if a report wants it).
        LayerMask local;
        const LayerMask* lm = nullptr;
        if (masks) {
            lm = &masks->layers[li];
        } else if (!bones.empty()) {
            local = mask_of(L.image, thr, false);
            lm = &local;
        }
        if (bones.empty()) {
            // Nothing to label: the map stays empty (at() gives -1); the count is only for the report.
            if (lm) opaque = lm->opaque;
            else if (report) opaque = rig_detail::count_opaque(L.image, thr);
        } else {
            opaque = lm->opaque;
            const std::vector<int>& runs = lm->runs;
            const std::vector<int>& row_run = lm->row_run;
            auto row_begin = [&](int y) { return runs.data() + 2 * static_cast<std::size_t>(row_run[static_cast<std::size_t>(y)]); };
            // Opacity for the marches: one bit a pixel, set from the runs (an eighth of a byte
            // mask, so it stays in cache; the full-size maps are only written later, row by row).
            std::vector<std::uint64_t> opaque_bits((npx + 63) / 64, 0);
            for (int y = 0; y < h; ++y)
                for (const int* r = row_begin(y); r != row_begin(y + 1); r += 2) {
                    const std::size_t i0 = static_cast<std::size_t>(y) * w + r[0], i1 = static_cast<std::size_t>(y) * w + r[1];
                    for (std::size_t i = i0; i <= i1;) {
                        const std::size_t n = std::min<std::size_t>(64 - i % 64, i1 - i + 1);
                        opaque_bits[i / 64] |= (n == 64 ? ~std::uint64_t{0} : ((std::uint64_t{1} << n) - 1)) << (i % 64);
                        i += n;
                    }
                }
            auto is_opaque = [&](int x, int y) {
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                return (opaque_bits[i / 64] >> (i % 64)) & 1u;
            };
            const glm::dvec2 off(L.x, L.y);
            std::vector<glm::dvec2> sa, sb;  // segments in image px
            std::vector<std::uint8_t> is_plant;  // per layer bone: kPlant, or 0 for a rect
            // Per layer bone: its own half-width at its start, middle and end (the shorter side of
            // each station's a-points: a crossing leaf lengthens the march on one side only).
            std::vector<std::array<float, 3>> half_width;
            // Every region's row spans first, bucketed by row below, so that one pass over the
            // rows then writes each row's labels and fills it while it is in cache.
            struct Span { int y, x0, x1, k; };
            std::vector<Span> spans;
            for (int b : bones) {
                const Bone& bone = rig.bones[b];
                const glm::dvec2 A = rig.nodes[bone.from].pos - off, B = rig.nodes[bone.to].pos - off;
                sa.push_back(A);
                sb.push_back(B);
                is_plant.push_back(bone.rect ? 0 : kPlant);
                const glm::dvec2 u = dir(rig, b), n = normal_of(u);
                BoneRegion reg;
                reg.bone = b;
                if (bone.rect) {
                    // Fig. 6b: the user's rectangle in the bone's frame.
                    const RectRegion& r = *bone.rect;
                    const glm::dvec2 s = A - r.extend_start_px * u, e = B + r.extend_end_px * u;
                    const glm::dvec2 hw = r.half_width_px * n;
                    reg.a = {s + hw, 0.5 * (s + e) + hw, e + hw, e - hw, 0.5 * (s + e) - hw, s - hw};
                } else {
                    // Fig. 6a: perpendiculars at the nodes and the midpoint, marched to background;
                    // at a joint with the parent / main child the edge runs along the bisector
                    // e = normalize(n_parent + n_child), shared exactly by both regions.
                    glm::dvec2 eA = n, eB = n;
                    const int p = t.parent[b];
                    if (p >= 0 && t.main_child[p] == b) {
                        const glm::dvec2 sum = normal_of(dir(rig, p)) + n;
                        if (glm::length(sum) > 1e-6) eA = glm::normalize(sum);
                    }
                    if (t.main_child[b] >= 0) {
                        const glm::dvec2 sum = n + normal_of(dir(rig, t.main_child[b]));
                        if (glm::length(sum) > 1e-6) eB = glm::normalize(sum);
                    }
                    const glm::dvec2 M = 0.5 * (A + B);
                    const double cap = std::max(32.0, 2.0 * glm::length(B - A));
                    const auto& o = is_opaque;
                    reg.a = {A + march(o, w, h, A, eA, cap) * eA, M + march(o, w, h, M, n, cap) * n,
                             B + march(o, w, h, B, eB, cap) * eB, B - march(o, w, h, B, -eB, cap) * eB,
                             M - march(o, w, h, M, -n, cap) * n, A - march(o, w, h, A, -eA, cap) * eA};
                }
                const int k = static_cast<int>(m.regions.size());
                polygon_spans(reg.a, w, h, [&](int y, int x0, int x1) { spans.push_back({y, x0, x1, k}); });
                {
                    const glm::dvec2 M = 0.5 * (A + B);
                    auto side = [](glm::dvec2 p, glm::dvec2 q) { return static_cast<float>(glm::length(q - p)); };
                    half_width.push_back({std::min(side(A, reg.a[0]), side(A, reg.a[5])),
                                          std::min(side(M, reg.a[1]), side(M, reg.a[4])),
                                          std::min(side(B, reg.a[2]), side(B, reg.a[3]))});
                }
                m.regions.push_back(reg);
            }
            // Counting sort by row, then each row's spans by left end (and bone): the sweep below
            // walks the row's runs and labelled intervals forward only. The order is fixed, so the
            // labels are too; by the nearest axis alone they would not depend on it at all (ties
            // go to the lower bone index), and the crossing rule below compares the pixel's current
            // bone with each newcomer in this order.
            std::vector<int> row_span(static_cast<std::size_t>(h) + 1, 0);
            for (const Span& sp : spans) ++row_span[static_cast<std::size_t>(sp.y) + 1];
            for (int y = 0; y < h; ++y) row_span[static_cast<std::size_t>(y) + 1] += row_span[static_cast<std::size_t>(y)];
            std::vector<Span> by_row(spans.size());
            {
                std::vector<int> next(row_span.begin(), row_span.end() - 1);
                for (const Span& sp : spans) by_row[static_cast<std::size_t>(next[static_cast<std::size_t>(sp.y)]++)] = sp;
                // The scatter keeps each row's spans in bone order, so a stable sort by left end
                // gives (x0, k) order: insertion sort for the usual few spans a row.
                for (int y = 0; y < h; ++y) {
                    Span* const b = by_row.data() + row_span[static_cast<std::size_t>(y)];
                    Span* const e = by_row.data() + row_span[static_cast<std::size_t>(y) + 1];
                    if (e - b > 48) {
                        std::stable_sort(b, e, [](const Span& p, const Span& q) { return p.x0 < q.x0; });
                        continue;
                    }
                    for (Span* i = b + 1; i < e; ++i) {
                        const Span v = *i;
                        Span* j = i;
                        for (; j > b && (j - 1)->x0 > v.x0; --j) *j = *(j - 1);
                        *j = v;
                    }
                }
            }
            const SegmentIndex index(sa, sb, 16.0);
            // Per layer bone: its axis in float with 1/|AB|^2, for the overlap comparisons.
            std::vector<SegF> segf(sa.size());
            // Bones sharing a node (a joint, a fan of leaves) are related: their overlaps go by
            // the nearest axis.
            std::vector<std::array<int, 2>> ends(bones.size());
            for (std::size_t k = 0; k < bones.size(); ++k)
                ends[k] = {rig.bones[static_cast<std::size_t>(bones[k])].from, rig.bones[static_cast<std::size_t>(bones[k])].to};
            for (std::size_t k = 0; k < sa.size(); ++k) segf[k] = SegF::of(sa[k], sb[k]);
            // Per pixel of the current row: the float squared distance to its bone, once it is
            // in a second region (kHaveD), so each further overlap costs one distance.
            std::vector<float> row_d(static_cast<std::size_t>(w));
            // Per column: the last nearest-fill pixel's row and its margin (see the fill below).
            struct FillMargin { int y; double m; };
            std::vector<std::pair<int, int>> cov;  // the current row's labelled pixels (below)
            std::vector<FillMargin> fill_margin(static_cast<std::size_t>(w), FillMargin{-2, 0.0});
            // The full-size maps, sized uninitialised and written row by row: a row is labelled
            // in a scratch row (in L1) and then copied by streaming stores, so every element goes
            // to memory once (a whole-map fill first would send it there twice; labelling in
            // place stalls on the lines' fetches). Scratch rows are background where a row has
            // no label: a row's pixels are reset when its scratch row is next used. Two label
            // rows alternate: the one above is the hint row of the nearest fill.
            m.bone.resize(npx);
            m.in_region.resize(npx);
            std::vector<int> lb_rows(2 * static_cast<std::size_t>(w), kBackground);
            std::vector<std::uint8_t> fl_row(static_cast<std::size_t>(w), 0);
            // The row's working flags (kPlant, kOverlap, kHaveD, kInOwn), set by a pixel's first
            // region before any read; fl_row holds only kIn.
            std::vector<std::uint8_t> fx_row(static_cast<std::size_t>(w));
            std::uint8_t* const fx = fx_row.data();
            std::uint8_t* const fl = fl_row.data();
            for (std::size_t k = 0; k < bones.size(); ++k) local_of[static_cast<std::size_t>(bones[k])] = static_cast<int>(k);
            float* const rd = row_d.data();
            for (int y = 0; y < h; ++y) {
                const int* r_begin = row_begin(y);
                const int* r_end = row_begin(y + 1);
                int* const lb = lb_rows.data() + static_cast<std::size_t>(y & 1) * w;
                if (y >= 2)  // row y - 2's labels, left in this scratch row
                    for (const int* r = row_begin(y - 2); r != row_begin(y - 1); r += 2) std::fill(lb + r[0], lb + r[1] + 1, kBackground);
                const std::size_t row0 = static_cast<std::size_t>(y) * w;
                if (r_begin == r_end) {  // an empty row: background only
                    stream_copy(m.bone.data() + row0, lb, static_cast<std::size_t>(w) * sizeof(int));
                    stream_copy(m.in_region.data() + row0, fl, static_cast<std::size_t>(w));
                    continue;
                }
                const int* const above = y > 0 ? lb_rows.data() + static_cast<std::size_t>((y - 1) & 1) * w : nullptr;
                const float cy = static_cast<float>(y) + 0.5f;
                cov.clear();
                const int* run = r_begin;  // the first run that may meet the current span
                std::size_t cbase = 0;     // the first interval that may meet the current span
                for (int si = row_span[static_cast<std::size_t>(y)]; si < row_span[static_cast<std::size_t>(y) + 1]; ++si) {
                    const Span& sp = by_row[static_cast<std::size_t>(si)];
                    const int b = bones[static_cast<std::size_t>(sp.k)];
                    const SegF sg = segf[static_cast<std::size_t>(sp.k)];
                    const std::uint8_t plant = is_plant[static_cast<std::size_t>(sp.k)];
                    // Where regions overlap, the pixel's primary bone is the one whose axis is
                    // nearest (the lower bone index on ties), by float squared distances (half-
                    // pixel-scale differences are not worth a flip): rects, a side branch's base
                    // across its parent, leaves fanning from one node. Two unrelated plant bones
                    // (no shared node: leaves crossing in one flat layer) instead keep each
                    // pixel within a bone's own outline (its half-width profile) for that bone,
                    // and give their crossing wholly to one of them (the lower bone index): the
                    // nearest-axis rule split a crossing into four triangles, two for each leaf,
                    // which tore off as shards when the leaves moved apart.
                    // The crossing rule needs the owner's outline test only once per pixel
                    // (kInOwn, cached with its distance): inside its owner's outline a pixel
                    // goes only to a lower-indexed bone that also holds it inside its outline,
                    // so most newcomers are turned away without a distance.
                    const std::array<float, 3> hw_b = half_width[static_cast<std::size_t>(sp.k)];
                    auto overlap = [&](int x0, int x1) {
                        // Plain local pointers: through the lambda's captures every store to a
                        // row would make the compiler reload every array's address.
                        std::uint8_t* __restrict const fxp = fx;
                        float* __restrict const rdp = rd;
                        int* __restrict const lbp = lb;
                        const int* const lo = local_of.data();
                        const SegF* const sf = segf.data();
                        const std::array<float, 3>* const hwp = half_width.data();
                        const std::uint8_t* const ip = is_plant.data();
                        const std::array<int, 2>* const en = ends.data();
                        const std::array<int, 2> eb = en[sp.k];
                        long n_overlap = 0, n_crossed = 0;
                        for (int x = x0; x <= x1; ++x) {
                            std::uint8_t f = fxp[x];
                            n_overlap += (f & plant) && !(f & kOverlap) ? 1 : 0;
                            f = static_cast<std::uint8_t>(f | ((f & plant) ? kOverlap : 0) | plant);
                            const float cx = static_cast<float>(x) + 0.5f;
                            const int o = lbp[x];
                            const auto ko = static_cast<std::size_t>(lo[static_cast<std::size_t>(o)]);
                            float ro = rdp[x];
                            if (!(f & kHaveD)) {
                                float to = 0;
                                ro = sf[ko].d2t(cx, cy, to);
                                rdp[x] = ro;
                                f = static_cast<std::uint8_t>(f | kHaveD | (ip[ko] && within_outline(hwp[ko], ro, to) ? kInOwn : 0));
                            }
                            const std::array<int, 2> eo = en[ko];
                            const bool rel = (eo[0] == eb[0]) | (eo[0] == eb[1]) | (eo[1] == eb[0]) | (eo[1] == eb[1]);
                            const bool crossing = plant && ip[ko] && !rel;
                            const bool b_lower = b < o;
                            if (crossing && (f & kInOwn)) {  // painted by its owner, in an unrelated bone's region
                                n_crossed += (f & kCrossed) ? 0 : 1;
                                f = static_cast<std::uint8_t>(f | kCrossed);
                                if (!b_lower) {  // stays with its owner
                                    fxp[x] = f;
                                    continue;
                                }
                            }
                            float tb = 0;
                            const float d = sg.d2t(cx, cy, tb);
                            const bool in_b = plant && within_outline(hw_b, d, tb);
                            const bool nearer = d < ro || (d == ro && b_lower);
                            // Unrelated plant bones: inside one outline only, that one; inside
                            // both, the lower index (b_lower holds here); inside neither, the
                            // nearer axis. Otherwise the nearer axis.
                            const bool take = crossing ? ((f & kInOwn) ? in_b : (in_b || nearer)) : nearer;
                            if (take) {
                                lbp[x] = b;
                                rdp[x] = d;
                                f = static_cast<std::uint8_t>((f & ~kInOwn) | (in_b ? kInOwn : 0));
                            }
                            fxp[x] = f;
                        }
                        overlap_px += n_overlap;
                        crossed_px += n_crossed;
                    };
                    // The pixels' first region: a fill (their distance only when a second comes).
                    auto first = [&](int x0, int x1) {
                        for (int x = x0; x <= x1; ++x) {  // short runs mostly: one loop, no calls
                            lb[x] = b;
                            fl[x] = kIn;
                            fx[x] = plant;
                        }
                        region_px += x1 - x0 + 1;
                    };
                    while (run != r_end && run[1] < sp.x0) run += 2;
                    while (cbase < cov.size() && cov[cbase].second < sp.x0) ++cbase;
                    for (const int* r = run; r != r_end && r[0] <= sp.x1; r += 2) {
                        const int a = std::max(sp.x0, r[0]), e = std::min(sp.x1, r[1]);
                        if (a > e) continue;
                        // The row's labelled pixels are the union of the spans so far, kept as
                        // sorted disjoint intervals: the gaps in [a, e] are filled, the rest
                        // compared pixel by pixel.
                        std::size_t lo = cbase;
                        while (lo < cov.size() && cov[lo].second < a) ++lo;
                        std::size_t hi = lo;
                        int pos = a;
                        for (; hi < cov.size() && cov[hi].first <= e; ++hi) {
                            if (cov[hi].first > pos) first(pos, cov[hi].first - 1);
                            overlap(std::max(cov[hi].first, pos), std::min(cov[hi].second, e));
                            pos = cov[hi].second + 1;
                        }
                        if (pos <= e) first(pos, e);
                        // [a, e] joins the intervals it overlaps or touches.
                        if (lo > 0 && cov[lo - 1].second == a - 1) --lo;
                        if (hi < cov.size() && cov[hi].first == e + 1) ++hi;
                        const std::pair<int, int> u{lo < hi ? std::min(a, cov[lo].first) : a,
                                                    lo < hi ? std::max(e, cov[hi - 1].second) : e};
                        if (hi == lo + 1) {
                            cov[lo] = u;  // grows one interval (the usual case): no shifting
                        } else if (hi == lo && lo == cov.size()) {
                            cov.push_back(u);
                        } else {
                            cov.erase(cov.begin() + static_cast<std::ptrdiff_t>(lo), cov.begin() + static_cast<std::ptrdiff_t>(hi));
                            cov.insert(cov.begin() + static_cast<std::ptrdiff_t>(lo), u);
                        }
                        cbase = std::min(cbase, lo);
                    }
                }
                // Every opaque pixel outside all regions goes to the nearest bone of its layer.
                // The hint bounding the search (SegmentIndex::nearest_from): the bone of a pixel
                // close by (left, above, or a few to the right, labelled by the regions), usually
                // about as near as the nearest. An answer is reused while it provably stays the
                // nearest: every segment's distance is 1-Lipschitz, so within `margin` px of the
                // pixel it was found for (strictly, less a rounding allowance) no other segment
                // can have become as near; a neighbour 1 px away inherits margin - 1. The labels
                // are exactly those of a search at every pixel. The pixels to fill are the runs'
                // gaps between the labelled intervals.
                std::size_t ci = 0;
                // Candidates within the hint's distance + 4 px: margins up to 2 px, enough for a
                // neighbour or two to inherit the answer (wider or narrower cost more, as did
                // 8- or 24-px index cells).
                constexpr double kFillReach = 4.0;
                // `next`: the first labelled pixel right of the gap in its run, or -1.
                auto fill = [&](const int* r, int x0, int x1, int next) {
                    for (int x = x0; x <= x1; ++x) {
                        FillMargin& fm = fill_margin[static_cast<std::size_t>(x)];
                        const bool left = x > r[0] && fill_margin[static_cast<std::size_t>(x) - 1].y == y;
                        const double ml = left ? fill_margin[static_cast<std::size_t>(x) - 1].m - 1 : 0;
                        const double ma = fm.y == y - 1 ? fm.m - 1 : 0;
                        if (ml > 0 || ma > 0) {
                            lb[x] = ml >= ma ? lb[x - 1] : above[x];
                            fm = {y, std::max(ml, ma)};
                            continue;
                        }
                        int hint = x > r[0] ? lb[x - 1] : -1;
                        if (hint < 0 && above) hint = above[x];
                        if (hint < 0 && next >= 0 && next <= x + 8) hint = lb[next];
                        if (hint >= 0) hint = local_of[static_cast<std::size_t>(hint)];
                        double margin = 0;
                        const int k = index.nearest_from({x + 0.5, y + 0.5}, hint, kFillReach, margin);
                        lb[x] = bones[static_cast<std::size_t>(k)];
                        fm = {y, margin * (1 - 1e-9) - 1e-9};
                    }
                };
                for (const int* r = r_begin; r != r_end; r += 2) {
                    int pos = r[0];
                    while (ci < cov.size() && cov[ci].second < r[0]) ++ci;
                    for (; ci < cov.size() && cov[ci].first <= r[1]; ++ci) {
                        if (cov[ci].first > pos) fill(r, pos, cov[ci].first - 1, cov[ci].first);
                        pos = cov[ci].second + 1;
                    }
                    if (pos <= r[1]) fill(r, pos, r[1], -1);
                }
                stream_copy(m.bone.data() + row0, lb, static_cast<std::size_t>(w) * sizeof(int));
                stream_copy(m.in_region.data() + row0, fl, static_cast<std::size_t>(w));
                for (const auto& c : cov) std::fill(fl + c.first, fl + c.second + 1, std::uint8_t{0});
            }
            stream_fence();
            covered = opaque;  // the nearest-bone fill labels every opaque pixel
        }
        if (report) {
            LayerRegionReport& r = (*report)[li];
            r.layer = L.name;
            r.bones = static_cast<int>(bones.size());
            r.branches = count_branches(rig, t, bones);
            r.opaque_pixels = opaque;
            // A layer without bones is carried whole by its static mesh.
            r.covered_pixels = bones.empty() ? opaque : covered;
            r.region_pixels = region_px;
            r.overlap_pixels = overlap_px;
            r.crossing_pixels = crossed_px;
            r.coverage = opaque > 0 ? static_cast<double>(r.covered_pixels) / static_cast<double>(opaque) : 1.0;
            r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        }
    }
    return maps;
}

}  // namespace

}  // namespace dyntex
