// Card meshes on the regions (method.md 5, Fig. 8): cells, split strips, weights.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <tuple>

#include <glm/common.hpp>

#include "dyntex/rig/opaque_masks.hpp"
#include "dyntex/rig/regions.hpp"
#include "geometry.hpp"
#include "rig_topology.hpp"

namespace dyntex {

using rig_detail::dir;
using rig_detail::opaque_mask;
using rig_detail::SegmentIndex;
using rig_detail::smoothstep01;
using rig_detail::Topo;
using rig_detail::topology;

bool mesh_is_static(const CardMesh& mesh) {
    for (const auto& v : mesh.vertices)
        for (float wt : v.weights)
            if (wt != 0) return false;
    return true;
}

glm::dvec2 skin_vertex(const CardVertex& v, const std::vector<glm::dmat3>& m) {
    glm::dvec3 acc(0);
    double total = 0;
    for (int k = 0; k < kMaxInfluences; ++k) {
        if (v.weights[k] == 0) continue;
        const auto b = static_cast<std::size_t>(v.bones[k]);
        if (b >= m.size()) continue;
        acc += static_cast<double>(v.weights[k]) * (m[b] * glm::dvec3(v.rest, 1.0));
        total += v.weights[k];
    }
    if (total == 0) return v.rest;
    return glm::dvec2(acc) / total;
}

namespace {

// Pieces of a bone's label that do not touch its own axis are islands: where leaves of one layer
// overlap, a region polygon reaches across into the other leaf and the nearest-axis rule hands it
// patches of that leaf (bamboo: ~13 % of the leaf pixels in ~2,700 patches). Bound to the
// far-away bone they would tear off and float with it. Each island joins the label it shares the
// longest border with (4-neighbours); pieces that touch the axis, even several (a leaf cut in two
// by a crossing one), keep their bone. Repeated until nothing changes (islands next to islands).
// `axes`: per bone of the layer, (bone, from, to) in layer px. Returns the relabelled map.
std::vector<int> join_islands(const RegionMap& m, const std::vector<std::tuple<int, glm::dvec2, glm::dvec2>>& axes) {
    std::vector<int> lab(m.bone.begin(), m.bone.end());
    const int w = m.width, h = m.height;
    if (lab.empty()) return lab;
    std::vector<int> comp(lab.size()), stack;
    for (int pass = 0; pass < 4; ++pass) {
        // Components: 4-connected pixels of one label.
        std::fill(comp.begin(), comp.end(), -1);
        std::vector<int> comp_label;
        for (std::size_t i = 0; i < lab.size(); ++i) {
            if (lab[i] < 0 || comp[i] >= 0) continue;
            const int c = static_cast<int>(comp_label.size());
            comp_label.push_back(lab[i]);
            comp[i] = c;
            stack.assign(1, static_cast<int>(i));
            while (!stack.empty()) {
                const int j = stack.back();
                stack.pop_back();
                const int x = j % w, y = j / w;
                const int nb[4] = {x > 0 ? j - 1 : -1, x + 1 < w ? j + 1 : -1, y > 0 ? j - w : -1, y + 1 < h ? j + w : -1};
                for (int q : nb)
                    if (q >= 0 && comp[static_cast<std::size_t>(q)] < 0 && lab[static_cast<std::size_t>(q)] == lab[i]) {
                        comp[static_cast<std::size_t>(q)] = c;
                        stack.push_back(q);
                    }
            }
        }
        // Anchored: a component its own bone's axis passes over (sampled every 1/2 px).
        std::vector<std::uint8_t> anchored(comp_label.size(), 0);
        for (const auto& [bone, a, b] : axes) {
            const double len = glm::length(b - a);
            const int n = std::max(1, static_cast<int>(std::ceil(len * 2)));
            for (int k = 0; k <= n; ++k) {
                const glm::dvec2 q = a + (b - a) * (static_cast<double>(k) / n);
                const int x = static_cast<int>(std::floor(q.x)), y = static_cast<int>(std::floor(q.y));
                if (x < 0 || y < 0 || x >= w || y >= h) continue;
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                if (lab[i] == bone) anchored[static_cast<std::size_t>(comp[i])] = 1;
            }
        }
        // A bone whose axis lies on none of its pixels keeps its largest piece.
        std::vector<long> size(comp_label.size(), 0);
        for (int c : comp)
            if (c >= 0) ++size[static_cast<std::size_t>(c)];
        {
            std::vector<int> best_of;  // per label seen: largest component (labels are bone ids)
            std::vector<std::uint8_t> has_anchor;
            for (std::size_t c = 0; c < comp_label.size(); ++c) {
                const auto L = static_cast<std::size_t>(comp_label[c]);
                if (L >= best_of.size()) { best_of.resize(L + 1, -1); has_anchor.resize(L + 1, 0); }
                if (anchored[c]) has_anchor[L] = 1;
                if (best_of[L] < 0 || size[c] > size[static_cast<std::size_t>(best_of[L])]) best_of[L] = static_cast<int>(c);
            }
            for (std::size_t L = 0; L < best_of.size(); ++L)
                if (best_of[L] >= 0 && !has_anchor[L]) anchored[static_cast<std::size_t>(best_of[L])] = 1;
        }
        // Border counts of every island with its neighbouring labels; the longest wins (ties: the
        // lower bone index, for a deterministic answer).
        std::vector<std::vector<std::pair<int, int>>> border(comp_label.size());
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * w + x;
                const int c = comp[i];
                if (c < 0 || anchored[static_cast<std::size_t>(c)]) continue;
                const int nb[4] = {x > 0 ? static_cast<int>(i) - 1 : -1, x + 1 < w ? static_cast<int>(i) + 1 : -1,
                                   y > 0 ? static_cast<int>(i) - w : -1, y + 1 < h ? static_cast<int>(i) + w : -1};
                for (int q : nb) {
                    if (q < 0) continue;
                    const int L = lab[static_cast<std::size_t>(q)];
                    if (L < 0 || L == lab[i]) continue;
                    auto& bl = border[static_cast<std::size_t>(c)];
                    std::size_t k = 0;
                    while (k < bl.size() && bl[k].first != L) ++k;
                    if (k == bl.size()) bl.push_back({L, 0});
                    ++bl[k].second;
                }
            }
        std::vector<int> target(comp_label.size(), -1);
        bool changed = false;
        for (std::size_t c = 0; c < comp_label.size(); ++c) {
            int best = -1, bc = 0;
            for (const auto& [L, cnt] : border[c])
                if (cnt > bc || (cnt == bc && L < best)) { bc = cnt; best = L; }
            if (best >= 0) { target[c] = best; changed = true; }
        }
        if (!changed) break;
        for (std::size_t i = 0; i < lab.size(); ++i)
            if (comp[i] >= 0 && target[static_cast<std::size_t>(comp[i])] >= 0) lab[i] = target[static_cast<std::size_t>(comp[i])];
    }
    return lab;
}

// A clipping mask's cards: its base's, textured from the clipped layer. Its opaque pixels lie
// inside the base's (its alpha is the base's times its own), whose cards draw every one of them
// exactly once at rest; and the two layers' pixels at one canvas point share vertices, bones and
// weights, so they move as one and the shading never leaves its base. Triangles whose rest box
// holds no paint of this layer are dropped (fewer to draw; they would draw nothing).
CardMesh clipped_mesh(const CardMesh& base, const Layer& L, const std::vector<std::uint8_t>& mask, int layer) {
    const int w = L.image.width, h = L.image.height;
    // Summed-area table of the paint, (w + 1) x (h + 1).
    std::vector<long> sat(static_cast<std::size_t>(w + 1) * (h + 1), 0);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
            sat[static_cast<std::size_t>(y + 1) * (w + 1) + x + 1] = mask[static_cast<std::size_t>(y) * w + x] +
                                                                     sat[static_cast<std::size_t>(y) * (w + 1) + x + 1] +
                                                                     sat[static_cast<std::size_t>(y + 1) * (w + 1) + x] -
                                                                     sat[static_cast<std::size_t>(y) * (w + 1) + x];
    auto paint_in = [&](int x0, int y0, int x1, int y1) {  // [x0, x1) x [y0, y1), image px
        x0 = std::clamp(x0, 0, w), x1 = std::clamp(x1, 0, w), y0 = std::clamp(y0, 0, h), y1 = std::clamp(y1, 0, h);
        if (x0 >= x1 || y0 >= y1) return false;
        auto at = [&](int x, int y) { return sat[static_cast<std::size_t>(y) * (w + 1) + x]; };
        return at(x1, y1) - at(x0, y1) - at(x1, y0) + at(x0, y0) > 0;
    };
    const glm::dvec2 off(L.x, L.y);
    std::vector<std::array<int, 3>> kept;
    std::vector<int> remap(base.vertices.size(), -1);
    for (const auto& tri : base.triangles) {
        glm::dvec2 lo(1e300), hi(-1e300);
        for (int v : tri) {
            lo = glm::min(lo, base.vertices[static_cast<std::size_t>(v)].rest - off);
            hi = glm::max(hi, base.vertices[static_cast<std::size_t>(v)].rest - off);
        }
        if (!paint_in(static_cast<int>(std::floor(lo.x)), static_cast<int>(std::floor(lo.y)),
                      static_cast<int>(std::ceil(hi.x)), static_cast<int>(std::ceil(hi.y))))
            continue;
        kept.push_back(tri);
        for (int v : tri) remap[static_cast<std::size_t>(v)] = 0;
    }
    CardMesh m;
    m.layer = layer;
    for (std::size_t v = 0; v < base.vertices.size(); ++v) {
        if (remap[v] < 0) continue;
        remap[v] = static_cast<int>(m.vertices.size());
        CardVertex cv = base.vertices[v];
        const glm::dvec2 q = cv.rest - off;  // this layer's image px (integer offsets: exact)
        cv.uv = {q.x / w, q.y / h};
        m.vertices.push_back(cv);
    }
    for (auto tri : kept) {
        for (int& v : tri) v = remap[static_cast<std::size_t>(v)];
        m.triangles.push_back(tri);
    }
    return m;
}

}  // namespace

Result<CardSet> build_cards(const RigData& rig, const LayerStack& stack, const RegionOptions& opt,
                            std::vector<LayerRegionReport>* report) {
    auto regions = compute_regions(rig, stack, opt, report);
    if (!regions) return regions.error();
    return build_cards(rig, stack, opt, *regions);
}

Result<CardSet> build_cards(const RigData& rig, const LayerStack& stack, const RegionOptions& opt,
                            const std::vector<RegionMap>& regions) {
    auto topo_r = topology(rig, stack);
    if (!topo_r) return topo_r.error();
    const Topo& t = *topo_r;
    if (regions.size() != stack.layers.size())
        return Error{"", "", "regions do not match the layer stack", 1};
    const double blend = std::max(opt.blend_px, 1e-3);
    CardSet out;
    for (std::size_t li = 0; li < stack.layers.size(); ++li) {
        const Layer& L = stack.layers[li];
        const RegionMap& m = regions[li];
        const int w = L.image.width, h = L.image.height;
        if (m.width != w || m.height != h) return Error{"", "layer '" + L.name + "'", "region map size mismatch", 1};
        long opaque = 0;
        const std::vector<std::uint8_t> mask = opaque_mask(L.image, opt.alpha_threshold, &opaque);
        if (opaque == 0) continue;  // nothing to draw
        const bool rigged = std::any_of(t.stack_layer.begin(), t.stack_layer.end(),
                                        [&](int sl) { return sl == static_cast<int>(li); });
        if (!rigged && L.clip_base >= 0 && static_cast<std::size_t>(L.clip_base) < li) {
            const auto base = std::find_if(out.meshes.begin(), out.meshes.end(),
                                           [&](const CardMesh& bm) { return bm.layer == L.clip_base; });
            if (base != out.meshes.end()) {
                out.meshes.push_back(clipped_mesh(*base, L, mask, static_cast<int>(li)));
                continue;
            }
        }
        // A still layer moves nowhere: coarse cells are enough (fewer vertices to export).
        const int g = std::max(1, static_cast<int>(std::lround(rigged ? opt.grid_px : std::max(opt.grid_px, opt.still_grid_px))));
        const int cw = (w + g - 1) / g, ch = (h + g - 1) / g;
        std::vector<std::uint8_t> cell(static_cast<std::size_t>(cw) * ch, 0), use(cell.size(), 0);
        for (int y = 0; y < h; ++y)
            for (int x = 0; x < w; ++x)
                if (mask[static_cast<std::size_t>(y) * w + x]) cell[static_cast<std::size_t>(y / g) * cw + x / g] = 1;
        // A static layer's cells are dilated by one cell so bilinear lookups at its border see
        // the transparent fringe. A rigged layer's are not: its pieces move over one another,
        // and the renderer averages the coverage of overlapping triangles of a layer, so a
        // transparent fringe over another piece would fade it (its opaque texels' squares are
        // inside the undilated cells, so the rest pose is still exact).
        for (int cy = 0; cy < ch; ++cy)
            for (int cx = 0; cx < cw; ++cx) {
                bool any = false;
                for (int dy = rigged ? 0 : -1; dy <= (rigged ? 0 : 1) && !any; ++dy)
                    for (int dx = rigged ? 0 : -1; dx <= (rigged ? 0 : 1) && !any; ++dx) {
                        const int x = cx + dx, y = cy + dy;
                        any = x >= 0 && y >= 0 && x < cw && y < ch && cell[static_cast<std::size_t>(y) * cw + x];
                    }
                use[static_cast<std::size_t>(cy) * cw + cx] = any ? 1 : 0;
            }
        // Bones of this layer, for vertices that see no labelled pixel nearby.
        std::vector<int> bones;
        std::vector<glm::dvec2> sa, sb;
        const glm::dvec2 off(L.x, L.y);
        for (std::size_t b = 0; b < rig.bones.size(); ++b)
            if (t.stack_layer[b] == static_cast<int>(li)) {
                bones.push_back(static_cast<int>(b));
                sa.push_back(rig.nodes[rig.bones[b].from].pos - off);
                sb.push_back(rig.nodes[rig.bones[b].to].pos - off);
            }
        const SegmentIndex index(sa, sb, 32.0);
        std::vector<std::tuple<int, glm::dvec2, glm::dvec2>> axes;
        for (std::size_t k = 0; k < bones.size(); ++k) axes.emplace_back(bones[k], sa[k], sb[k]);
        // What each pixel moves with: its region-map bone, islands joined to their surroundings.
        const std::vector<int> lab = join_islands(m, axes);
        auto label = [&](int x, int y) { return lab.empty() ? -1 : lab[static_cast<std::size_t>(y) * w + x]; };

        // Two bones may share mesh vertices when they are the same bone or meet at a joint
        // (parent/child, or siblings leaving the same node): only then do they move together
        // where they touch. Elsewhere (two leaves side by side, a leaf over an unrelated branch)
        // each side gets its own copy of the corner, so the parts separate instead of stretching
        // triangles across the gap. Copies coincide at rest and every cell is still drawn once.
        auto related = [&](int a, int b) {
            return a == b || t.parent[a] == b || t.parent[b] == a || rig.bones[a].from == rig.bones[b].from;
        };
        // Each used cell's bone: the most frequent label among its opaque pixels. A cell
        // holding pixels of two unrelated bones is "split": drawn as 1 px high strips over its
        // opaque pixels, each bound to its own pixels' bone, so the tear follows the region map
        // pixel for pixel.
        std::vector<int> cell_bone(cell.size(), -1), sub_off(cell.size(), -1), sub;
        // A split cell whose labels fall into exactly two classes of related bones is "cut"
        // instead: one straight line, the best separator of the two classes' pixels, splits the
        // cell square into two convex pieces, each bound to its class's most frequent bone. A
        // few pixels next to the line go with the other side, but the pieces are a handful of
        // large triangles instead of dozens of 1 px strips (the renderer's cost is per triangle
        // and per outline pixel). At rest both pieces map texels exactly, so the cell is still
        // reproduced exactly; cut points are vertices of their own, one copy per side.
        struct Cut {
            glm::dvec2 n{0, 0};  // unit normal: side 0 where dot(n, q) < d
            double d = 0;
            int bone[2] = {-1, -1};
        };
        std::vector<int> cut_of(cell.size(), -1);
        std::vector<Cut> cuts;
        // Tries to cut cell (cx, cy); false when its labels are not two classes.
        auto cut_cell = [&](int cx, int cy) -> bool {
            const int xe = std::min(w, (cx + 1) * g), ye = std::min(h, (cy + 1) * g);
            // Classes: greedy by relatedness to the class's first label (deterministic scan order).
            std::array<int, 2> first{-1, -1};
            std::array<std::vector<std::pair<int, int>>, 2> hist;  // per class: (bone, count)
            std::array<glm::dvec2, 2> sum{glm::dvec2(0), glm::dvec2(0)};
            std::array<int, 2> count{0, 0};
            for (int y = cy * g; y < ye; ++y)
                for (int x = cx * g; x < xe; ++x) {
                    const int lb = label(x, y);
                    if (lb < 0) continue;
                    int c = 0;
                    for (; c < 2; ++c) {
                        if (first[static_cast<std::size_t>(c)] < 0) { first[static_cast<std::size_t>(c)] = lb; break; }
                        if (related(lb, first[static_cast<std::size_t>(c)])) break;
                    }
                    if (c == 2) return false;  // a third class
                    auto& hc = hist[static_cast<std::size_t>(c)];
                    std::size_t k = 0;
                    while (k < hc.size() && hc[k].first != lb) ++k;
                    if (k == hc.size()) hc.push_back({lb, 0});
                    ++hc[k].second;
                    sum[static_cast<std::size_t>(c)] += glm::dvec2(x + 0.5, y + 0.5);
                    ++count[static_cast<std::size_t>(c)];
                }
            if (count[1] == 0) return false;
            // Class members must be related to every other member, or the piece would bind
            // unrelated bones together.
            for (const auto& hc : hist)
                for (std::size_t i = 0; i < hc.size(); ++i)
                    for (std::size_t j = 0; j < i; ++j)
                        if (!related(hc[i].first, hc[j].first)) return false;
            Cut cut;
            const glm::dvec2 c0 = sum[0] / double(count[0]), c1 = sum[1] / double(count[1]);
            const glm::dvec2 dd = c1 - c0;
            if (glm::length(dd) < 1e-9) return false;
            cut.n = glm::normalize(dd);
            // Threshold with the fewest pixels on the wrong side, among midpoints of the sorted
            // projections (ties: nearest the centroids' midpoint).
            std::vector<std::pair<double, int>> proj;
            for (int y = cy * g; y < ye; ++y)
                for (int x = cx * g; x < xe; ++x) {
                    const int lb = label(x, y);
                    if (lb < 0) continue;
                    proj.push_back({glm::dot(cut.n, glm::dvec2(x + 0.5, y + 0.5)), related(lb, first[0]) ? 0 : 1});
                }
            std::sort(proj.begin(), proj.end());
            const double mid = glm::dot(cut.n, 0.5 * (c0 + c1));
            int wrong = count[0];  // threshold below everything: all of class 0 on side 1
            int best_wrong = std::numeric_limits<int>::max();
            double best_d = mid;
            for (std::size_t i = 0; i <= proj.size(); ++i) {
                if (i > 0) wrong += proj[i - 1].second == 0 ? -1 : 1;
                if (i > 0 && i < proj.size() && proj[i].first == proj[i - 1].first) continue;
                const double d = i == 0 ? proj[0].first - 0.5 : i == proj.size() ? proj.back().first + 0.5
                                                                                : 0.5 * (proj[i - 1].first + proj[i].first);
                if (wrong < best_wrong || (wrong == best_wrong && std::abs(d - mid) < std::abs(best_d - mid))) {
                    best_wrong = wrong;
                    best_d = d;
                }
            }
            cut.d = best_d;
            // Keep the line off the cell's corners (a corner on it would belong to both pieces).
            for (int k = 0; k < 4; ++k) {
                const glm::dvec2 q(k % 2 ? xe : cx * g, k / 2 ? ye : cy * g);
                if (std::abs(glm::dot(cut.n, q) - cut.d) < 1e-3) cut.d += 2e-3;
            }
            for (int c = 0; c < 2; ++c) {
                const auto& hc = hist[static_cast<std::size_t>(c)];
                int bc = 0;
                for (const auto& [bn, cnt] : hc)
                    if (cnt > bc || (cnt == bc && bn < cut.bone[c])) { bc = cnt; cut.bone[c] = bn; }
            }
            // Both pieces must hold a corner-side area: the line crosses the square.
            int side0 = 0;
            for (int k = 0; k < 4; ++k) {
                const glm::dvec2 q(k % 2 ? xe : cx * g, k / 2 ? ye : cy * g);
                side0 += glm::dot(cut.n, q) < cut.d ? 1 : 0;
            }
            if (side0 == 0 || side0 == 4) return false;
            cut_of[static_cast<std::size_t>(cy) * cw + cx] = static_cast<int>(cuts.size());
            cuts.push_back(cut);
            return true;
        };
        // Sub-cell bones of a split cell: the pixel's label; transparent pixels (-1) are not drawn.
        auto split_cell = [&](int cx, int cy) {
            sub_off[static_cast<std::size_t>(cy) * cw + cx] = static_cast<int>(sub.size());
            for (int y = cy * g; y < cy * g + g; ++y)
                for (int x = cx * g; x < cx * g + g; ++x) sub.push_back(x < w && y < h ? label(x, y) : -1);
        };
        if (!bones.empty()) {
            std::vector<std::pair<int, int>> hist;  // (bone, count)
            for (int cy = 0; cy < ch; ++cy)
                for (int cx = 0; cx < cw; ++cx) {
                    const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
                    if (!cell[ci]) continue;
                    hist.clear();
                    const int xe = std::min(w, (cx + 1) * g), ye = std::min(h, (cy + 1) * g);
                    for (int y = cy * g; y < ye; ++y)
                        for (int x = cx * g; x < xe; ++x) {
                            const int lb = label(x, y);
                            if (lb < 0) continue;
                            std::size_t k = 0;
                            while (k < hist.size() && hist[k].first != lb) ++k;
                            if (k == hist.size()) hist.push_back({lb, 0});
                            ++hist[k].second;
                        }
                    int best = -1, bc = 0, total = 0;
                    bool mixed = false;
                    for (std::size_t k = 0; k < hist.size(); ++k) {
                        const auto [bn, c] = hist[k];
                        total += c;
                        if (c > bc || (c == bc && bn < best)) { bc = c; best = bn; }
                        for (std::size_t j = 0; j < k && !mixed; ++j) mixed = !related(bn, hist[j].first);
                    }
                    cell_bone[ci] = best;
                    if (mixed && !cut_cell(cx, cy)) split_cell(cx, cy);
                }
            for (int cy = 0; cy < ch; ++cy)
                for (int cx = 0; cx < cw; ++cx) {
                    const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
                    if (!use[ci] || cell_bone[ci] >= 0) continue;
                    // Opaque pixels without labels (a map not from compute_regions): nearest bone.
                    const glm::dvec2 c((cx + 0.5) * g, (cy + 0.5) * g);
                    cell_bone[ci] = bones[static_cast<std::size_t>(index.nearest(c))];
                }
        }

        CardMesh mesh;
        mesh.layer = static_cast<int>(li);
        // Corners live on the 1 px lattice (fx, fy), 0..w x 0..h; quadrant k of a corner is the
        // pixel (fx - 1 + k % 2, fy - 1 + k / 2). The bone of the cell there that has a vertex at
        // this corner, or -1: a split cell's strip at its ends, a whole cell at its corners.
        auto quadrant_bone = [&](int fx, int fy, int k) -> int {
            const int px = fx - 1 + k % 2, py = fy - 1 + k / 2;
            if (px < 0 || py < 0 || px >= w || py >= h) return -1;
            const int cx = px / g, cy = py / g;
            const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
            if (!use[ci]) return -1;
            if (bones.empty()) return 0;
            if (sub_off[ci] >= 0) {
                // Split cell: drawn as 1 px high strips, runs of one bone along each row; a strip
                // has vertices only at its two ends.
                const int* row = sub.data() + sub_off[ci] + (py - cy * g) * g;
                const int lb = row[px - cx * g];
                if (lb < 0) return -1;
                int a = px - cx * g, b = a;
                while (a > 0 && row[a - 1] == lb) --a;
                while (b + 1 < g && row[b + 1] == lb) ++b;
                return fx == cx * g + a || fx == cx * g + b + 1 ? lb : -1;
            }
            const bool cornerx = fx == cx * g || fx == std::min((cx + 1) * g, w);
            const bool cornery = fy == cy * g || fy == std::min((cy + 1) * g, h);
            if (!(cornerx && cornery)) return -1;
            if (cut_of[ci] >= 0) {
                // A cut cell's corner belongs to the piece on its side of the line.
                const Cut& cut = cuts[static_cast<std::size_t>(cut_of[ci])];
                return cut.bone[glm::dot(cut.n, glm::dvec2(fx, fy)) < cut.d ? 0 : 1];
            }
            return cell_bone[ci];
        };
        auto make_vertex = [&](glm::dvec2 q, const std::array<int, 4>& group_bones, int ng) -> int {
            CardVertex v;
            // q: image px (a lattice corner, or a cut point on a cell edge); the search for the
            // nearest labelled pixel is centred on its nearest lattice corner.
            const int fx = static_cast<int>(std::lround(q.x)), fy = static_cast<int>(std::lround(q.y));
            v.rest = q + off;
            v.uv = {q.x / w, q.y / h};
            if (bones.empty()) {
                v.weights = {0, 0, 0, 0};  // static layer: no influence, stays at rest
            } else {
                // Primary bone: label of the nearest labelled pixel around the corner among the
                // bones related to every cell sharing this copy (else the first cell's bone).
                // The four pixels touching the corner are searched first: any of them is nearer
                // (0.71 px) than every other pixel (>= 1.58 px), and the scan order is the same.
                int prim = -1;
                double bd = std::numeric_limits<double>::infinity();
                for (int r = 1; prim < 0 && r <= g + 1; r += g) {
                    for (int y = std::max(0, fy - r); y < std::min(h, fy + r); ++y)
                        for (int x = std::max(0, fx - r); x < std::min(w, fx + r); ++x) {
                            const int lb = label(x, y);
                            if (lb < 0) continue;
                            const double d = (x + 0.5 - q.x) * (x + 0.5 - q.x) + (y + 0.5 - q.y) * (y + 0.5 - q.y);
                            if (d >= bd) continue;
                            bool ok = true;
                            for (int k = 0; k < ng && ok; ++k) ok = related(lb, group_bones[static_cast<std::size_t>(k)]);
                            if (ok) { bd = d; prim = lb; }
                        }
                }
                if (prim < 0) prim = group_bones[0];
                // Blend across joints (smoothstep over blend_px) as ratios to the primary's weight:
                // main-child joints blend symmetrically about the bisector edge (0.5/0.5 on it);
                // a side branch takes its parent's weight at its base, fading out over 2*blend_px.
                std::array<std::pair<int, double>, 3> wts{{{prim, 1.0}, {-1, 0.0}, {-1, 0.0}}};
                const glm::dvec2 qc = v.rest;
                const int p = t.parent[prim];
                if (p >= 0) {
                    const glm::dvec2 J = rig.nodes[rig.bones[prim].from].pos;
                    double f;  // primary's share in the two-bone blend
                    if (t.main_child[p] == prim) {
                        const glm::dvec2 mdir = glm::normalize(dir(rig, p) + dir(rig, prim));
                        f = smoothstep01((glm::dot(qc - J, mdir) + blend) / (2 * blend));
                    } else {
                        f = smoothstep01(glm::dot(qc - J, dir(rig, prim)) / (2 * blend));
                    }
                    wts[1] = {p, f > 0 ? std::min((1 - f) / f, 1e6) : 1e6};
                }
                const int c = t.main_child[prim];
                if (c >= 0) {
                    const glm::dvec2 J = rig.nodes[rig.bones[prim].to].pos;
                    const glm::dvec2 mdir = glm::normalize(dir(rig, prim) + dir(rig, c));
                    const double f = smoothstep01((glm::dot(qc - J, mdir) + blend) / (2 * blend));  // child's share
                    wts[2] = {c, std::min(f / std::max(1 - f, 1e-12), 1.0)};
                }
                std::sort(wts.begin(), wts.end(), [](auto& a, auto& b2) { return a.second > b2.second; });
                double sum = 0;
                for (auto& [bi, wt] : wts) if (bi >= 0 && wt > 1e-4) sum += wt;
                int k = 0;
                v.bones = {0, 0, 0, 0};
                v.weights = {0, 0, 0, 0};
                for (auto& [bi, wt] : wts)
                    if (bi >= 0 && wt > 1e-4) { v.bones[k] = bi; v.weights[k] = static_cast<float>(wt / sum); ++k; }
                float rest = 1.0f;
                for (int j = 1; j < k; ++j) rest -= v.weights[j];
                v.weights[0] = rest;  // exact sum 1 in float
            }
            const int id = static_cast<int>(mesh.vertices.size());
            mesh.vertices.push_back(v);
            return id;
        };
        // The vertex copies of one corner: a cell joins the first copy whose cells' bones are
        // all related to its own (greedy in quadrant order: deterministic). Per quadrant: vertex id.
        auto corner_copies = [&](int fx, int fy) {
            std::array<std::array<int, 4>, 4> gb{};  // per copy: bones of its cells
            std::array<int, 4> gn{}, slot_group{-1, -1, -1, -1}, out_vid{-1, -1, -1, -1};
            int ngroups = 0;
            for (int k = 0; k < 4; ++k) {
                const int b = quadrant_bone(fx, fy, k);
                if (b < 0) continue;
                int gi = 0;
                for (; gi < ngroups; ++gi) {
                    bool ok = true;
                    for (int j = 0; j < gn[static_cast<std::size_t>(gi)] && ok; ++j)
                        ok = bones.empty() || related(b, gb[static_cast<std::size_t>(gi)][static_cast<std::size_t>(j)]);
                    if (ok) break;
                }
                if (gi == ngroups) ++ngroups;
                gb[static_cast<std::size_t>(gi)][static_cast<std::size_t>(gn[static_cast<std::size_t>(gi)]++)] = b;
                slot_group[static_cast<std::size_t>(k)] = gi;
            }
            std::array<int, 4> gvid{-1, -1, -1, -1};
            for (int gi = 0; gi < ngroups; ++gi)
                gvid[static_cast<std::size_t>(gi)] =
                    make_vertex(glm::dvec2(fx, fy), gb[static_cast<std::size_t>(gi)], gn[static_cast<std::size_t>(gi)]);
            for (std::size_t k = 0; k < 4; ++k)
                if (slot_group[k] >= 0) out_vid[k] = gvid[static_cast<std::size_t>(slot_group[k])];
            return out_vid;
        };
        // Cell-lattice corners (gx, gy) in a dense table, 1 px corners inside split cells (and on
        // their edges) in a map, made on first use.
        std::vector<std::array<int, 4>> vid(static_cast<std::size_t>(cw + 1) * (ch + 1));
        for (int gy = 0; gy <= ch; ++gy)
            for (int gx = 0; gx <= cw; ++gx)
                vid[static_cast<std::size_t>(gy) * (cw + 1) + gx] = corner_copies(std::min(gx * g, w), std::min(gy * g, h));
        // A 1 px corner's copies are kept by the first split cell (in quadrant order) around it,
        // in that cell's (g + 1)^2 table.
        const std::size_t fine_n = static_cast<std::size_t>(g + 1) * (g + 1);
        std::vector<std::array<int, 4>> fine_vid(sub.size() / static_cast<std::size_t>(g * g) * fine_n);
        std::vector<std::uint8_t> fine_done(fine_vid.size(), 0);
        auto corner = [&](int fx, int fy, int slot) -> int {
            const bool lx = fx % g == 0 || fx == w, ly = fy % g == 0 || fy == h;
            if (lx && ly)
                return vid[static_cast<std::size_t>((fy + g - 1) / g) * (cw + 1) + (fx + g - 1) / g][static_cast<std::size_t>(slot)];
            std::size_t e = 0;
            for (int k = 0; k < 4; ++k) {
                const int px = fx - 1 + k % 2, py = fy - 1 + k / 2;
                if (px < 0 || py < 0 || px >= w || py >= h) continue;
                const int cx = px / g, cy = py / g;
                const int so = sub_off[static_cast<std::size_t>(cy) * cw + cx];
                if (so < 0) continue;
                e = static_cast<std::size_t>(so / (g * g)) * fine_n +
                    static_cast<std::size_t>((fy - cy * g) * (g + 1) + (fx - cx * g));
                break;
            }
            if (!fine_done[e]) { fine_vid[e] = corner_copies(fx, fy); fine_done[e] = 1; }
            return fine_vid[e][static_cast<std::size_t>(slot)];
        };
        auto quad = [&](int x0, int y0, int x1, int y1) {
            // This cell is quadrant 3 of its top-left corner, 2 of top-right, 0 of bottom-right, 1 of bottom-left.
            const int v00 = corner(x0, y0, 3), v10 = corner(x1, y0, 2), v11 = corner(x1, y1, 0), v01 = corner(x0, y1, 1);
            mesh.triangles.push_back({v00, v10, v11});
            mesh.triangles.push_back({v00, v11, v01});
        };
        for (int cy = 0; cy < ch; ++cy)
            for (int cx = 0; cx < cw; ++cx) {
                const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
                if (!use[ci]) continue;
                const int xe = std::min(w, (cx + 1) * g), ye = std::min(h, (cy + 1) * g);
                if (cut_of[ci] >= 0) {
                    // The two pieces: the cell square clipped by each side of the line, fanned.
                    const Cut& cut = cuts[static_cast<std::size_t>(cut_of[ci])];
                    const int x0 = cx * g, y0 = cy * g;
                    const std::array<glm::ivec2, 4> sq{{{x0, y0}, {xe, y0}, {xe, ye}, {x0, ye}}};
                    const std::array<int, 4> slot{3, 2, 0, 1};  // this cell's quadrant at each corner
                    for (int side = 0; side < 2; ++side) {
                        std::vector<int> poly;
                        for (int k = 0; k < 4; ++k) {
                            const glm::dvec2 a(sq[static_cast<std::size_t>(k)]), b(sq[static_cast<std::size_t>((k + 1) % 4)]);
                            const double fa = glm::dot(cut.n, a) - cut.d, fb = glm::dot(cut.n, b) - cut.d;
                            const bool ina = side == 0 ? fa < 0 : fa >= 0, inb = side == 0 ? fb < 0 : fb >= 0;
                            if (ina) poly.push_back(corner(sq[static_cast<std::size_t>(k)].x, sq[static_cast<std::size_t>(k)].y, slot[static_cast<std::size_t>(k)]));
                            if (ina != inb) {
                                const glm::dvec2 q = a + (fa / (fa - fb)) * (b - a);
                                poly.push_back(make_vertex(q, {cut.bone[side], 0, 0, 0}, 1));
                            }
                        }
                        for (std::size_t k = 1; k + 1 < poly.size(); ++k) {
                            const glm::dvec2 p0 = mesh.vertices[static_cast<std::size_t>(poly[0])].rest;
                            const glm::dvec2 p1 = mesh.vertices[static_cast<std::size_t>(poly[k])].rest;
                            const glm::dvec2 p2 = mesh.vertices[static_cast<std::size_t>(poly[k + 1])].rest;
                            const double area = (p1.x - p0.x) * (p2.y - p0.y) - (p1.y - p0.y) * (p2.x - p0.x);
                            if (std::abs(area) > 1e-9) mesh.triangles.push_back({poly[0], poly[k], poly[k + 1]});
                        }
                    }
                    continue;
                }
                if (sub_off[ci] < 0) {
                    quad(cx * g, cy * g, xe, ye);
                    continue;
                }
                for (int y = cy * g; y < ye; ++y) {
                    const int* row = sub.data() + sub_off[ci] + (y - cy * g) * g;
                    for (int a = 0; a < xe - cx * g;) {
                        int b = a;
                        while (b + 1 < g && row[b + 1] == row[a]) ++b;
                        if (row[a] >= 0) quad(cx * g + a, y, cx * g + b + 1, y + 1);
                        a = b + 1;
                    }
                }
            }
        out.meshes.push_back(std::move(mesh));
    }
    return out;
}

}  // namespace dyntex
