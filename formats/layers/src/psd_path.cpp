#include "psd_path.hpp"

#include <algorithm>
#include <cmath>

namespace dyntex::detail {

namespace {

std::uint32_t be(const std::string& d, std::size_t at, int n) {
    std::uint32_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 8) | static_cast<unsigned char>(d[at + static_cast<std::size_t>(i)]);
    return v;
}
// 8.24 signed fixed point.
double fixed(const std::string& d, std::size_t at) {
    return static_cast<double>(static_cast<std::int32_t>(be(d, at, 4))) / 16777216.0;
}

struct Pt { double x, y; };

// Chord error of a cubic cut into n equal steps: at most (1/8) max|B''| / n^2 with
// |B''| <= 6 max(|p0 - 2 p1 + p2|, |p1 - 2 p2 + p3|); n makes it at most kFlatness px.
constexpr double kFlatness = 0.01;
constexpr int kMaxSteps = 1000;

void flatten_cubic(Pt p0, Pt p1, Pt p2, Pt p3, std::vector<Pt>& out) {
    const double ax = p0.x - 2 * p1.x + p2.x, ay = p0.y - 2 * p1.y + p2.y;
    const double bx = p1.x - 2 * p2.x + p3.x, by = p1.y - 2 * p2.y + p3.y;
    const double l = std::sqrt(std::max(ax * ax + ay * ay, bx * bx + by * by));
    const double want = std::ceil(std::sqrt(0.75 * l / kFlatness));
    const int n = std::isfinite(want) ? std::clamp(static_cast<int>(want), 1, kMaxSteps) : 1;
    for (int i = 1; i <= n; ++i) {
        const double t = static_cast<double>(i) / n, u = 1 - t;
        const double a = u * u * u, b = 3 * u * u * t, c = 3 * u * t * t, e = t * t * t;
        out.push_back({a * p0.x + b * p1.x + c * p2.x + e * p3.x, a * p0.y + b * p1.y + c * p2.y + e * p3.y});
    }
}

// The subpath as a closed polygon in pixels of the grid (its origin at canvas (x0, y0)). An open
// subpath is filled as if closed by a straight line, as Photoshop fills one.
std::vector<Pt> polygon(const PsdSubpath& sp, int doc_w, int doc_h, int x0, int y0) {
    std::vector<Pt> out;
    const auto px = [&](double fx, double fy) { return Pt{fx * doc_w - x0, fy * doc_h - y0}; };
    const std::size_t n = sp.knots.size();
    if (n < 2) return out;
    out.push_back(px(sp.knots[0].x, sp.knots[0].y));
    const std::size_t curves = sp.closed ? n : n - 1;
    for (std::size_t i = 0; i < curves; ++i) {
        const PsdKnot& a = sp.knots[i];
        const PsdKnot& b = sp.knots[(i + 1) % n];
        flatten_cubic(px(a.x, a.y), px(a.post_x, a.post_y), px(b.pre_x, b.pre_y), px(b.x, b.y), out);
    }
    return out;
}

// Signed-area accumulation (the scheme of font rasterisers): every edge adds, per row it crosses,
// its share dy of the row split between the cells it passes (the area to its right within them)
// and, through a running sum along the row, the whole dy to every cell right of it. The sum at a
// pixel is then the area-weighted winding number of the pixel: exact where one edge or none
// crosses it. acc holds w + 2 cells a row.
class Accumulator {
public:
    Accumulator(int w, int h) : w_(w), h_(h), acc_(static_cast<std::size_t>(w + 2) * static_cast<std::size_t>(h), 0.0) {}

    // Edge a -> b; x is clipped to [0, w]: what lies left of the grid counts at its left edge
    // (it covers every pixel to its right), what lies right of it covers none.
    void edge(Pt a, Pt b) {
        if (!(std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(b.x) && std::isfinite(b.y))) return;
        // Split where the edge crosses x = 0 and x = w, so each piece lies on one side.
        Pt pts[4] = {a, {}, {}, b};
        int n = 1;
        double ts[2];
        int nt = 0;
        for (const double xv : {0.0, static_cast<double>(w_)}) {
            if ((a.x - xv) * (b.x - xv) < 0) ts[nt++] = (xv - a.x) / (b.x - a.x);
        }
        if (nt == 2 && ts[0] > ts[1]) std::swap(ts[0], ts[1]);
        for (int i = 0; i < nt; ++i) pts[n++] = {a.x + ts[i] * (b.x - a.x), a.y + ts[i] * (b.y - a.y)};
        pts[n++] = b;
        for (int i = 0; i + 1 < n; ++i) {
            Pt p = pts[i], q = pts[i + 1];
            p.x = std::clamp(p.x, 0.0, static_cast<double>(w_));
            q.x = std::clamp(q.x, 0.0, static_cast<double>(w_));
            line(p, q);
        }
    }

    // Coverage: the running sum, folded into 0..1 by the even-odd rule (a winding of 2 is outside).
    [[nodiscard]] std::vector<float> coverage() const {
        std::vector<float> out(static_cast<std::size_t>(w_) * static_cast<std::size_t>(h_));
        for (int y = 0; y < h_; ++y) {
            double s = 0;
            const double* row = &acc_[static_cast<std::size_t>(y) * static_cast<std::size_t>(w_ + 2)];
            for (int x = 0; x < w_; ++x) {
                s += row[x];
                double f = std::fmod(std::abs(s), 2.0);
                if (f > 1) f = 2 - f;
                out[static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) + static_cast<std::size_t>(x)] =
                    static_cast<float>(std::clamp(f, 0.0, 1.0));
            }
        }
        return out;
    }

private:
    void add(int y, int x, double v) {
        if (x < 0) x = 0;
        if (x > w_ + 1) return;
        acc_[static_cast<std::size_t>(y) * static_cast<std::size_t>(w_ + 2) + static_cast<std::size_t>(x)] += v;
    }
    // One edge with 0 <= x <= w at both ends.
    void line(Pt p, Pt q) {
        if (p.y == q.y) return;
        double dir = 1;
        if (p.y > q.y) { std::swap(p, q); dir = -1; }
        const double dxdy = (q.x - p.x) / (q.y - p.y);
        const int ya = std::max(0, static_cast<int>(std::floor(p.y)));
        const int yb = std::min(h_, static_cast<int>(std::ceil(q.y)));
        for (int y = ya; y < yb; ++y) {
            const double top = std::max(static_cast<double>(y), p.y), bot = std::min(static_cast<double>(y + 1), q.y);
            if (bot <= top) continue;
            const double d = dir * (bot - top);
            const double xa = p.x + (top - p.y) * dxdy, xb = p.x + (bot - p.y) * dxdy;
            const double lo = std::min(xa, xb), hi = std::max(xa, xb);
            const int i0 = static_cast<int>(std::floor(lo));
            const int i1 = static_cast<int>(std::floor(hi));
            if (i0 == i1 || hi - lo < 1e-12) {
                // Within one cell: the area right of the piece there is d (1 - mean x in the cell).
                const double m = 0.5 * (lo + hi) - i0;
                add(y, i0, d * (1 - m));
                add(y, i0 + 1, d * m);
                continue;
            }
            // Across cells i0..i1: the piece rises evenly along x, share_i of d in column i, of
            // which area_i lies inside cell i (the part right of the piece). Cell j's sum must be
            // area_j plus every share left of it: increments of share_(i-1) + area_i - area_(i-1),
            // and after the last cell the rest of d.
            const double s = d / (hi - lo);
            double prev_share = 0, prev_area = 0;
            for (int i = i0; i <= i1; ++i) {
                const double ca = std::max(lo, static_cast<double>(i)), cb = std::min(hi, static_cast<double>(i + 1));
                const double share = (cb - ca) * s;
                const double area = share * (i + 1 - 0.5 * (ca + cb));
                add(y, i, prev_share + area - prev_area);
                prev_share = share;
                prev_area = area;
            }
            add(y, i1 + 1, prev_share - prev_area);
        }
    }

    int w_, h_;
    std::vector<double> acc_;
};

}  // namespace

Result<PsdVectorMask> parse_psd_vector_mask(const std::string& d) {
    PsdVectorMask m;
    if (d.size() < 8) return Error{"", "", "the block is shorter than its header (damaged file?)"};
    const std::uint32_t version = be(d, 0, 4), flags = be(d, 4, 4);
    if (version != 3) return Error{"", "", "version " + std::to_string(version) + ", where 3 is expected"};
    m.invert = (flags & 1u) != 0;
    m.disabled = (flags & 4u) != 0;
    PsdSubpath* open = nullptr;  // the subpath whose knots are being read
    std::size_t left = 0;        // knots it still expects
    for (std::size_t at = 8; at + 26 <= d.size(); at += 26) {
        const std::uint32_t sel = be(d, at, 2);
        switch (sel) {
            case 0:
            case 3: {  // closed / open subpath length record: knot count, then the operation
                m.paths.push_back({});
                PsdSubpath& sp = m.paths.back();
                sp.closed = sel == 0;
                left = be(d, at + 2, 2);
                sp.operation = static_cast<std::int16_t>(be(d, at + 4, 2));
                if (sp.operation < -1 || sp.operation > 3) sp.operation = 1;
                open = &sp;
                break;
            }
            case 1: case 2: case 4: case 5: {  // Bezier knot (linked or not)
                if (!open || left == 0)
                    return Error{"", "", "a path knot outside any subpath (damaged file?)"};
                PsdKnot k;
                k.pre_y = fixed(d, at + 2), k.pre_x = fixed(d, at + 6);
                k.y = fixed(d, at + 10), k.x = fixed(d, at + 14);
                k.post_y = fixed(d, at + 18), k.post_x = fixed(d, at + 22);
                open->knots.push_back(k);
                --left;
                break;
            }
            case 8: m.fill_all = be(d, at + 2, 2) == 1; break;  // initial fill rule
            case 6: case 7: break;  // path fill rule (always even-odd), clipboard
            default:
                return Error{"", "", "a path record of unknown type " + std::to_string(sel) +
                                         " (damaged file?)"};
        }
    }
    if (open && left > 0) return Error{"", "", "its last subpath is cut short (damaged file?)"};
    return m;
}

std::vector<float> psd_vector_mask_coverage(const PsdVectorMask& mask, int doc_w, int doc_h, int x0, int y0, int w,
                                            int h) {
    const std::size_t n = static_cast<std::size_t>(std::max(0, w)) * static_cast<std::size_t>(std::max(0, h));
    if (n == 0) return {};
    // Components: a subpath and the ones after it marked -1 are one even-odd fill; as polygons in
    // px of the box, and the box of them all (a flattened curve stays inside its control points).
    struct Comp { int op; std::vector<std::vector<Pt>> polys; };
    std::vector<Comp> comps;
    double lo_x = 1e300, lo_y = 1e300, hi_x = -1e300, hi_y = -1e300;
    for (const PsdSubpath& sp : mask.paths) {
        if (sp.operation != -1 || comps.empty()) comps.push_back({sp.operation == -1 ? 1 : sp.operation, {}});
        comps.back().polys.push_back(polygon(sp, doc_w, doc_h, x0, y0));
        for (const Pt& q : comps.back().polys.back())
            if (std::isfinite(q.x) && std::isfinite(q.y))
                lo_x = std::min(lo_x, q.x), hi_x = std::max(hi_x, q.x), lo_y = std::min(lo_y, q.y), hi_y = std::max(hi_y, q.y);
    }
    // Outside that box every component covers nothing: the masks' combination of zeros, one value.
    const auto combine = [](int op, bool first, float a, float b) {
        if (first && (op == 2 || op == 3)) a = 1 - a;  // a first subtract or intersect acts on a full plane (psd-tools too)
        switch (op) {
            case 0: return a + b - 2 * a * b;     // exclude
            case 1: return a + b - a * b;         // combine
            case 2: return std::max(0.0f, a - b); // subtract
            default: return a * b;                // intersect
        }
    };
    const float start = mask.fill_all && comps.empty() ? 1.0f : 0.0f;
    float outside = start;
    for (std::size_t k = 0; k < comps.size(); ++k) outside = combine(comps[k].op, k == 0, outside, 0.0f);
    const auto finish = [&](float v) {
        v = std::clamp(v, 0.0f, 1.0f);
        return mask.invert ? 1 - v : v;
    };
    std::vector<float> m(n, finish(outside));
    // Only the part of the box the paths reach is rasterised.
    const int bx0 = std::max(0, static_cast<int>(std::floor(std::max(lo_x, -1.0))));
    const int by0 = std::max(0, static_cast<int>(std::floor(std::max(lo_y, -1.0))));
    const int bx1 = std::min(w, static_cast<int>(std::ceil(std::min(hi_x, w + 1.0))));
    const int by1 = std::min(h, static_cast<int>(std::ceil(std::min(hi_y, h + 1.0))));
    if (bx1 <= bx0 || by1 <= by0) return m;
    const int bw = bx1 - bx0, bh = by1 - by0;
    std::vector<float> sub(static_cast<std::size_t>(bw) * static_cast<std::size_t>(bh), start);
    for (std::size_t k = 0; k < comps.size(); ++k) {
        Accumulator acc(bw, bh);
        for (const std::vector<Pt>& poly : comps[k].polys) {
            const auto at = [&](std::size_t i) { return Pt{poly[i].x - bx0, poly[i].y - by0}; };
            for (std::size_t i = 0; i + 1 < poly.size(); ++i) acc.edge(at(i), at(i + 1));
            if (poly.size() > 1) acc.edge(at(poly.size() - 1), at(0));
        }
        const std::vector<float> p = acc.coverage();
        for (std::size_t i = 0; i < sub.size(); ++i) sub[i] = combine(comps[k].op, k == 0, sub[i], p[i]);
    }
    for (int y = 0; y < bh; ++y)
        for (int x = 0; x < bw; ++x)
            m[static_cast<std::size_t>(y + by0) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x + bx0)] =
                finish(sub[static_cast<std::size_t>(y) * static_cast<std::size_t>(bw) + static_cast<std::size_t>(x)]);
    return m;
}

}  // namespace dyntex::detail
