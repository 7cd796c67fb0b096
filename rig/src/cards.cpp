// Card meshes on the regions (method.md 5, Fig. 8): cells, split strips, weights.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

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
    const int g = std::max(1, static_cast<int>(std::lround(opt.grid_px)));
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
        const bool rigged = std::any_of(t.stack_layer.begin(), t.stack_layer.end(),
                                        [&](int sl) { return sl == static_cast<int>(li); });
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
        // Sub-cell bones of a split cell: the pixel's label; transparent pixels (-1) are not drawn.
        auto split_cell = [&](int cx, int cy) {
            sub_off[static_cast<std::size_t>(cy) * cw + cx] = static_cast<int>(sub.size());
            for (int y = cy * g; y < cy * g + g; ++y)
                for (int x = cx * g; x < cx * g + g; ++x) sub.push_back(x < w && y < h ? m.at(x, y) : -1);
        };
        if (!bones.empty()) {
            std::vector<std::uint8_t> ragged(cell.size(), 0);
            std::vector<std::pair<int, int>> hist;  // (bone, count)
            for (int cy = 0; cy < ch; ++cy)
                for (int cx = 0; cx < cw; ++cx) {
                    const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
                    if (!cell[ci]) continue;
                    hist.clear();
                    const int xe = std::min(w, (cx + 1) * g), ye = std::min(h, (cy + 1) * g);
                    for (int y = cy * g; y < ye; ++y)
                        for (int x = cx * g; x < xe; ++x) {
                            const int lb = m.at(x, y);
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
                    if (mixed) split_cell(cx, cy);
                    else if (total < (xe - cx * g) * (ye - cy * g)) ragged[ci] = 1;
                }
            // A ragged cell (partly transparent) beside an unrelated bone's cell is split too: it
            // would otherwise drag transparent texels over the neighbour when they separate.
            for (int cy = 0; cy < ch; ++cy)
                for (int cx = 0; cx < cw; ++cx) {
                    const std::size_t ci = static_cast<std::size_t>(cy) * cw + cx;
                    if (!ragged[ci]) continue;
                    bool near_unrelated = false;
                    for (int dy = -1; dy <= 1 && !near_unrelated; ++dy)
                        for (int dx = -1; dx <= 1 && !near_unrelated; ++dx) {
                            const int x = cx + dx, y = cy + dy;
                            if (x < 0 || y < 0 || x >= cw || y >= ch) continue;
                            const int nb = cell_bone[static_cast<std::size_t>(y) * cw + x];
                            near_unrelated = nb >= 0 && !related(nb, cell_bone[ci]);
                        }
                    if (near_unrelated) split_cell(cx, cy);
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
            return cornerx && cornery ? cell_bone[ci] : -1;
        };
        auto make_vertex = [&](int fx, int fy, const std::array<int, 4>& group_bones, int ng) -> int {
            CardVertex v;
            const glm::dvec2 q(fx, fy);  // image px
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
                            const int lb = m.at(x, y);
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
                    make_vertex(fx, fy, gb[static_cast<std::size_t>(gi)], gn[static_cast<std::size_t>(gi)]);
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
