// WWWalk (method.md 4): footprints from the path (a), COM dynamics under Fourier GRFs with per-step
// Newton solves (b), turning by floor torque (c), joint angles by IK / swing dynamics (d).
#include "dyntex/walk/walk.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <numbers>
#include <sstream>

#include <glm/geometric.hpp>

#include "ground_path.hpp"

namespace dyntex {

using walk_detail::GroundMap;
using walk_detail::GroundPath;
using walk_detail::profile_height;

namespace {

constexpr double kG = 9.81;          // m/s^2
constexpr double kPi = std::numbers::pi;

// Shape coefficients of eqs 7-9, least-squares fit to sim/walk/data/grf_landmarks.csv
// (sim/walk/data/fit_grf.py -> grf_fit.json). Body weights per unit strength.
constexpr std::array<double, 3> kAx{-0.150075, -0.074649, -0.015421};  // sin(2 k pi u)
constexpr std::array<double, 3> kAy{1.142327, 0.019357, 0.476288};     // sin(k pi u)
constexpr std::array<double, 3> kAz{0.055828, -0.000799, 0.021937};    // sin(k pi u)

// A figure in a message: `prec` decimals, or significant digits where decimals would print a
// huge value digit by digit or a tiny one as 0 (a mistyped 1e300 or 1e-9).
std::string fmt(double v, int prec = 2) {
    if (std::abs(v) >= 1e6 || (v != 0 && std::abs(v) < std::pow(10.0, -prec))) return figure(v);
    std::ostringstream o;
    o.setf(std::ios::fixed);
    o.precision(prec);
    o << v;
    return o.str();
}

glm::dvec2 rot(glm::dvec2 v, double a) {
    const double c = std::cos(a), s = std::sin(a);
    return {c * v.x - s * v.y, s * v.x + c * v.y};
}
double signed_angle(glm::dvec2 from, glm::dvec2 to) {
    return std::atan2(from.x * to.y - from.y * to.x, glm::dot(from, to));
}

// ---- the person rig -------------------------------------------------------------------------
struct Body {
    int hip = -1, neck = -1, head_top = -1;
    std::array<int, 2> elbow{}, wrist{}, knee{}, ankle{}, toe{};
    int torso = -1, head = -1;
    std::array<int, 2> upper_arm{}, forearm{}, thigh{}, shank{}, foot{};
    std::array<double, 2> thigh_px{}, shank_px{};  // px, per side (a drawn rig need not be symmetric)
    double ground_y = 0;                // px, rest ground row (lowest foot node)
    double ankle_h_px = 0;              // px, rest ankle height above ground
    double mass = 0;                    // kg
    double com_above_hip_m = 0;         // m, rest COM height above the hip
    double leg_m = 0;                   // m, hip-to-ankle reach (thigh + shank)
    double height_m = 0;                // m
    double foot_m = 0;                  // m, ankle to toe
};

Result<Body> find_body(const RigData& rig, const WalkParams& walk, double ppm) {
    Body b;
    auto node = [&](const char* n, int& out) -> bool {
        for (std::size_t i = 0; i < rig.nodes.size(); ++i)
            if (rig.nodes[i].name == n) { out = static_cast<int>(i); return true; }
        return false;
    };
    auto bone = [&](const char* n, int& out) -> bool {
        for (std::size_t i = 0; i < rig.bones.size(); ++i)
            if (rig.bones[i].name == n) { out = static_cast<int>(i); return true; }
        return false;
    };
    const char* side[2] = {"_l", "_r"};
    std::string missing;
    auto need_node = [&](const std::string& n, int& out) { if (!node(n.c_str(), out)) missing += " node '" + n + "'"; };
    auto need_bone = [&](const std::string& n, int& out) { if (!bone(n.c_str(), out)) missing += " bone '" + n + "'"; };
    need_node("hip", b.hip); need_node("neck", b.neck); need_node("head_top", b.head_top);
    need_bone("torso", b.torso); need_bone("head", b.head);
    for (int s = 0; s < 2; ++s) {
        const std::string sd = side[s];
        need_node("elbow" + sd, b.elbow[s]); need_node("wrist" + sd, b.wrist[s]); need_node("knee" + sd, b.knee[s]);
        need_node("ankle" + sd, b.ankle[s]); need_node("toe" + sd, b.toe[s]);
        need_bone("upper_arm" + sd, b.upper_arm[s]); need_bone("forearm" + sd, b.forearm[s]);
        need_bone("thigh" + sd, b.thigh[s]); need_bone("shank" + sd, b.shank[s]); need_bone("foot" + sd, b.foot[s]);
    }
    if (!missing.empty()) return Error{"", "rig", "a walking figure needs the person rig names of formats.md; missing:" + missing};
    if (std::find(rig.roots.begin(), rig.roots.end(), b.hip) == rig.roots.end())
        return Error{"", "rig", "node 'hip' must be the root of the person rig (no bone may end at it)"};
    const auto P = [&](int n) { return rig.nodes[n].pos; };
    for (int s = 0; s < 2; ++s) {
        b.thigh_px[s] = glm::length(P(b.knee[s]) - P(b.hip));
        b.shank_px[s] = glm::length(P(b.ankle[s]) - P(b.knee[s]));
    }
    b.ground_y = std::max({P(b.toe[0]).y, P(b.toe[1]).y, P(b.ankle[0]).y, P(b.ankle[1]).y});
    b.ankle_h_px = b.ground_y - P(b.ankle[0]).y;
    b.leg_m = std::min(b.thigh_px[0] + b.shank_px[0], b.thigh_px[1] + b.shank_px[1]) / ppm;
    b.height_m = (b.ground_y - P(b.head_top).y) / ppm;
    b.foot_m = glm::length(P(b.toe[0]) - P(b.ankle[0])) / ppm;
    const auto links = link_masses(rig, walk, ppm);
    glm::dvec2 c{0, 0};
    for (const auto& l : links) { b.mass += l.mass_kg; c += l.mass_kg * l.centre_px; }
    if (!(b.mass > 0)) return Error{"", "rig", "the person rig's regions give no mass"};
    c /= b.mass;
    b.com_above_hip_m = (P(b.hip).y - c.y) / ppm;
    if (b.leg_m < 0.2 || b.foot_m <= 0)
        return Error{"", "rig", "the legs of the person rig are implausibly short (" + fmt(b.leg_m) + " m at the shot's pixels_per_metre)"};
    return b;
}

// ---- GRF (eqs 7-9) ----------------------------------------------------------------------------
// Beyond the paper: besides the strengths s (which scale the fitted shapes) each axis gets one
// "tilt" d on an extra basis term -- fore-aft sin(pi u) (net impulse, changes speed), vertical and
// lateral sin(2 pi u) (moves impulse from early to late stance) -- so that a step meets the landing
// velocity as well as the position. Matching position alone (the paper) is only neutrally stable:
// after a stair the vertical speed error would swing on for ever. On a steady level walk d = 0.
struct Strength {
    glm::dvec3 s{1, 1, 1};
    glm::dvec3 d{0, 0, 0};
};

glm::dvec3 shape_tilted(double u, const Strength& k) {
    if (u <= 0 || u >= 1) return {0, 0, 0};
    glm::dvec3 f{0, 0, 0};
    for (int j = 0; j < 3; ++j) {
        const double kk = j + 1;
        f.x += kAx[j] * std::sin(2 * kk * kPi * u);
        f.y += kAy[j] * std::sin(kk * kPi * u);
        f.z += kAz[j] * std::sin(kk * kPi * u);
    }
    return {k.s.x * f.x + k.d.x * std::sin(kPi * u), k.s.y * f.y + k.d.y * std::sin(2 * kPi * u),
            k.s.z * f.z + k.d.z * std::sin(2 * kPi * u)};
}

// ---- planned steps -----------------------------------------------------------------------------
struct Step {
    int foot = 0;                      // 0 left, 1 right
    double t = 0;                      // s, landing
    double sigma = 0;                  // m, footprint arc length
    double height = 0;                 // m, tread height
    glm::dvec2 ground{0, 0};           // m, footprint on the ground (with the step-width offset)
    double sigma_com = 0;              // m, COM arc length at landing
    glm::dvec3 com_target{0, 0, 0};    // m (X, Y, Z)
    glm::dvec3 vel_target{0, 0, 0};    // m/s
    double heading = 0, omega = 0;     // rad, rad/s targets at landing
    Strength k;                        // solved
    double q1 = 0, q2 = 0;             // rad/s^2, yaw acceleration strengths of its window
    int iterations = 0;
    double error = 0;
    glm::dvec2 img_ankle{0, 0};        // px, planted ankle in the picture
    double img_scale = 1;
};

struct ComNode {
    double t;
    glm::dvec3 r, v;
};

struct Plan {
    double T = 0.5, Ts = 0.6, L = 0.6, w = 0.1;
    std::vector<Step> steps;  // index i + 2 holds step i (i = -2 .. N)
    int first = 2;
    Step& at(int i) { return steps[static_cast<std::size_t>(i + first)]; }
    const Step& at(int i) const { return steps[static_cast<std::size_t>(i + first)]; }
    int count() const { return static_cast<int>(steps.size()) - first; }  // real steps 0..count()-1
};

// Medial unit vector (horizontal, ground X,Z) of a foot at heading h: the left foot pushes the
// body to its right, the right foot to its left.
glm::dvec2 medial(int foot, double h) {
    const glm::dvec2 left_normal{std::sin(h), -std::cos(h)};
    return foot == 0 ? -left_normal : left_normal;
}

// Heading at time t inside window i (closed form of theta'' = q1 sin(pi u) + q2 sin(2 pi u)).
double heading_in_window(const Step& s, double T, double t) {
    const double tau = t - s.t;
    return s.heading + s.omega * tau + s.q1 * T / kPi * (tau - T / kPi * std::sin(kPi * tau / T)) +
           s.q2 * T / (2 * kPi) * (tau - T / (2 * kPi) * std::sin(2 * kPi * tau / T));
}

// World force (N) of a step's foot at time t.
glm::dvec3 foot_force(const Step& s, double Ts, double mass, double heading, double t) {
    const double u = (t - s.t) / Ts;
    if (u <= 0 || u >= 1) return {0, 0, 0};
    const glm::dvec3 f = shape_tilted(u, s.k) * (mass * kG);
    const glm::dvec2 fore{std::cos(heading), std::sin(heading)};
    const glm::dvec2 m = medial(s.foot, heading);
    const glm::dvec2 h = f.x * fore + f.z * m;
    return {h.x, f.y, h.y};
}

// Integrates eq 6, M r'' = F_L + F_R - M g, over window i (landing i to landing i+1) by RK4,
// split where the previous foot lifts off. Appends the nodes to `out` when given.
void integrate_window(const Plan& plan, int i, double mass, glm::dvec3& r, glm::dvec3& v, std::vector<ComNode>* out) {
    const Step& cur = plan.at(i);
    const Step& prev = plan.at(i - 1);
    const double t0 = cur.t, t1 = cur.t + plan.T, tb = std::min(prev.t + plan.Ts, t1);
    auto acc = [&](double t) {
        const double h = heading_in_window(cur, plan.T, t);
        const glm::dvec3 F = foot_force(cur, plan.Ts, mass, h, t) + foot_force(prev, plan.Ts, mass, h, t);
        return F / mass - glm::dvec3(0, kG, 0);
    };
    const double seg[3] = {t0, tb, t1};
    for (int sgi = 0; sgi < 2; ++sgi) {
        const double a = seg[sgi], b = seg[sgi + 1];
        if (b <= a) continue;
        const int n = 40;
        const double dt = (b - a) / n;
        for (int k = 0; k < n; ++k) {
            const double t = a + k * dt;
            const glm::dvec3 k1v = acc(t), k1r = v;
            const glm::dvec3 k2v = acc(t + dt / 2), k2r = v + k1v * (dt / 2);
            const glm::dvec3 k3v = k2v, k3r = v + k2v * (dt / 2);
            const glm::dvec3 k4v = acc(t + dt), k4r = v + k3v * dt;
            r += (dt / 6) * (k1r + 2.0 * k2r + 2.0 * k3r + k4r);
            v += (dt / 6) * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
            if (out) out->push_back({t + dt, r, v});
        }
    }
}

// Dense 6x6 solve by Gaussian elimination with partial pivoting; false if singular.
template <std::size_t N>
bool solve(std::array<std::array<double, N>, N> A, std::array<double, N>& b) {
    for (std::size_t c = 0; c < N; ++c) {
        std::size_t p = c;
        for (std::size_t r = c + 1; r < N; ++r) if (std::abs(A[r][c]) > std::abs(A[p][c])) p = r;
        if (std::abs(A[p][c]) < 1e-14) return false;
        std::swap(A[p], A[c]); std::swap(b[p], b[c]);
        for (std::size_t r = c + 1; r < N; ++r) {
            const double f = A[r][c] / A[c][c];
            for (std::size_t k = c; k < N; ++k) A[r][k] -= f * A[c][k];
            b[r] -= f * b[c];
        }
    }
    for (std::size_t c = N; c-- > 0;) {
        for (std::size_t k = c + 1; k < N; ++k) b[c] -= A[c][k] * b[k];
        b[c] /= A[c][c];
    }
    return true;
}

using Vec6 = std::array<double, 6>;
Strength to_strength(const Vec6& p) { return {{p[0], p[1], p[2]}, {p[3], p[4], p[5]}}; }
Vec6 from_strength(const Strength& k) { return {k.s.x, k.s.y, k.s.z, k.d.x, k.d.y, k.d.z}; }

// Newton on F(p) = 0 (6 unknowns), forward-difference Jacobian. Returns iterations used.
template <class Fn>
int newton6(Vec6& p, Fn residual, double tol, int max_it, double& err) {
    Vec6 r = residual(p);
    auto norm = [](const Vec6& x) { double m = 0; for (double e : x) m = std::max(m, std::abs(e)); return m; };
    err = norm(r);
    int it = 0;
    while (err > tol && it < max_it) {
        ++it;
        std::array<Vec6, 6> J{};
        for (std::size_t c = 0; c < 6; ++c) {
            Vec6 q = p;
            const double h = 1e-4;
            q[c] += h;
            const Vec6 rq = residual(q);
            for (std::size_t k = 0; k < 6; ++k) J[k][c] = (rq[k] - r[k]) / h;
        }
        Vec6 dx = r;
        if (!solve<6>(J, dx)) break;
        for (std::size_t c = 0; c < 6; ++c) p[c] -= dx[c];
        r = residual(p);
        err = norm(r);
    }
    return it;
}

// ---- two-link swing leg (d) ----------------------------------------------------------------------
// Absolute angles q1 (thigh), q2 (shank) from the downward vertical in the card's local frame
// (x forward, y down, metres); hip moving with acceleration a (m/s^2). Point masses m1, m2 at
// c1, c2 along the links plus link inertias I1, I2. Lagrange's equations:
//   M(q) q'' + C(q, q') + G(q, a) = Q,   Q = (tau_hip - tau_knee, tau_knee).
struct Leg2 {
    double l1, c1, c2, m1, m2, I1, I2;
    // position of a point at distance c along a link of absolute angle q: (sin q, cos q) * c
    void terms(const glm::dvec2& q, const glm::dvec2& qd, glm::dvec2 a, double M[2][2], glm::dvec2& h) const {
        const double d = q.x - q.y;
        M[0][0] = m1 * c1 * c1 + m2 * l1 * l1 + I1;
        M[0][1] = M[1][0] = m2 * l1 * c2 * std::cos(d);
        M[1][1] = m2 * c2 * c2 + I2;
        const glm::dvec2 geff{-a.x, kG - a.y};  // gravity (y down) minus the hip's acceleration
        // generalized gravity/inertial force = -dV/dq with V = -m (geff . p)
        const double g1 = -(m1 * c1 + m2 * l1) * (geff.x * std::cos(q.x) - geff.y * std::sin(q.x));
        const double g2 = -m2 * c2 * (geff.x * std::cos(q.y) - geff.y * std::sin(q.y));
        h = {m2 * l1 * c2 * std::sin(d) * qd.y * qd.y + g1, -m2 * l1 * c2 * std::sin(d) * qd.x * qd.x + g2};
    }
};

}  // namespace

// ---- public helpers ------------------------------------------------------------------------------
std::vector<LinkMass> link_masses(const RigData& rig, const WalkParams& walk, double ppm) {
    std::vector<LinkMass> out;
    for (const Bone& b : rig.bones) {
        const glm::dvec2 p0 = rig.nodes[b.from].pos, p1 = rig.nodes[b.to].pos;
        const double len = glm::length(p1 - p0);
        const RectRegion r = b.rect.value_or(RectRegion{0.025 * ppm, 0, 0});
        const double lx = (len + r.extend_start_px + r.extend_end_px) / ppm;  // m
        const double ly = 2 * r.half_width_px / ppm;                          // m
        LinkMass m;
        // mass = area x thickness x density; inertia of a uniform rectangle m (lx^2 + ly^2) / 12
        m.mass_kg = lx * ly * walk.thickness_m * walk.density_kg_m3;
        m.inertia_kgm2 = m.mass_kg * (lx * lx + ly * ly) / 12.0;
        const glm::dvec2 dir = len > 0 ? (p1 - p0) / len : glm::dvec2(1, 0);
        m.centre_px = p0 + dir * (0.5 * (len + r.extend_end_px - r.extend_start_px));
        out.push_back(m);
    }
    if (walk.body_mass_kg > 0) {
        double total = 0;
        for (const auto& m : out) total += m.mass_kg;
        if (total > 0)
            for (auto& m : out) { m.mass_kg *= walk.body_mass_kg / total; m.inertia_kgm2 *= walk.body_mass_kg / total; }
    }
    return out;
}

void default_step(double leg, double v, double& step, double& cadence) {
    // Alexander, R. McN. (1984) "The gaits of bipedal and quadrupedal animals", Int. J. Robotics
    // Research 3(2):49-59: stride / leg length = 2.3 (v^2 / (g leg))^0.3; a step is half a stride.
    step = 0.5 * 2.3 * leg * std::pow(v * v / (kG * leg), 0.3);
    cadence = v / step;
}

glm::dvec3 grf_shape(double u) { return shape_tilted(u, Strength{}); }

// ---- the simulation -------------------------------------------------------------------------------
namespace {
constexpr int kReachRetry = 97;  // internal exit code: stance leg out of reach, retry with a lower hip

Result<Motion> simulate_walk_impl(const RigData& rig, const WalkParams& walk, double ppm, double fps, WalkReport* report,
                                  double hip_lower_m) {
    if (!(ppm > 0)) return Error{"", "/scale/pixels_per_metre", "must be positive"};
    if (!(fps > 0)) return Error{"", "/loop/fps", "must be positive"};
    if (walk.path.size() < 2) return Error{"", "/walk/path", "a walk needs a path of at least 2 points"};
    if (!(walk.speed > 0.2 && walk.speed < 3.0))
        return Error{"", "/walk/speed", "walking speed " + fmt(walk.speed) + " m/s: a walk must be faster than 0.2 m/s and slower than 3 m/s (a run)"};
    if (rig.bone_order.size() != rig.bones.size() || rig.root_of_node.size() != rig.nodes.size())
        return Error{"", "rig", "rig topology not built"};
    auto body_r = find_body(rig, walk, ppm);
    if (!body_r) return body_r.error();
    const Body B = *body_r;
    const RigData& R = rig;
    const glm::dvec2 hip_rest = R.nodes[B.hip].pos;

    // Ground mapping.
    GroundMap gm;
    gm.ppm = ppm;
    gm.y_ref = B.ground_y;
    if (!(walk.view_elevation_deg > 1 && walk.view_elevation_deg <= 90))
        return Error{"", "/walk/view_elevation", "must be 1..90 degrees"};
    gm.sin_e = std::sin(walk.view_elevation_deg * kPi / 180);
    if (walk.horizon_y_px >= 0) {
        gm.perspective = true;
        gm.y_h = walk.horizon_y_px;
        gm.f = walk.focal_px;
        gm.x0 = walk.vanishing_x_px.value_or(walk.path.front().x);
        gm.hc = (gm.y_ref - gm.y_h) / ppm;
        if (!(gm.hc > 0)) return Error{"", "/walk/horizon_y", "the horizon must be above the figure's feet"};
        for (std::size_t i = 0; i < walk.path.size(); ++i)
            if (walk.path[i].y <= gm.y_h + 1)
                return Error{"", "/walk/path/" + std::to_string(i), "path point is on or above the horizon"};
    }
    std::vector<glm::dvec2> gpts;
    for (const auto& p : walk.path) gpts.push_back(gm.to_ground(p));
    GroundPath path;
    path.build(gpts);

    // Gait parameters (method.md 4 (a)).
    Plan plan;
    const double reach = 0.985 * B.leg_m;  // m: legs are never straightened fully
    const double total = path.length();
    // A walk is sampled at the frame rate: one of more than an hour is a mistyped path or scale.
    if (!(total / walk.speed <= 3600))
        return Error{"", "/walk/path", "the path is " + fmt(total) + " m on the ground, a walk of " + fmt(total / walk.speed) +
                                           " s at " + fmt(walk.speed) + " m/s; dyntex walks at most an hour (check the path and /scale)"};
    double L = walk.step_length_m, cad = walk.cadence_hz;
    {
        double Ld = 0, cd = 0;
        default_step(B.leg_m + B.ankle_h_px / ppm, walk.speed, Ld, cd);
        if (L <= 0) {
            L = Ld;
            // The drawn path is where the person walks: footprints k = 0..N lie at L/2 + k L
            // (below), and the last one should end at the path's end (toe at `total`), not up to
            // a step short of it. So the default step is stretched or shrunk to the nearest whole
            // number of steps, by at most half a step over the walk. A step length the shot sets
            // is kept as given; a looping gait cycle keeps its natural step (the path only has to
            // be long enough).
            const double usable = total - B.foot_m;
            if (!walk.cycle && usable > 2.5 * Ld) {
                double n = std::max(2.0, std::round(usable / Ld - 0.5));
                while (usable / (n + 0.5) / 2 > 0.62 * reach) n += 1;  // never past the leg's reach
                L = usable / (n + 0.5);
            }
        }
        if (cad <= 0) cad = walk.speed / L;
    }
    plan.L = L;
    plan.T = 1.0 / cad;
    plan.Ts = plan.T * (1.0 + walk.double_support);
    plan.w = walk.step_width_m;
    // A step under a tenth of the leg is a shuffle the gait model does not describe (and a
    // mistyped 1e-15 m asked for ~1e15 footprints).
    if (L < 0.1 * B.leg_m)
        return Error{"", "/walk/step_length", "step length " + fmt(L) + " m is too short to walk (at least " +
                                                  fmt(0.1 * B.leg_m) + " m, a tenth of the leg of " + fmt(B.leg_m) + " m)"};
    if (L / 2 > 0.62 * reach)
        return Error{"", "/walk/step_length", "step length " + fmt(L) + " m is longer than the leg allows (at most " +
                                                  fmt(2 * 0.62 * reach) + " m for a leg of " + fmt(B.leg_m) + " m)"};
    if (walk.double_support < 0.05 || walk.double_support > 0.6)
        return Error{"", "/walk/double_support", "double support must be 0.05..0.6 of a step"};

    // Footprints along the path: left first, alternate; on stairs each foot is moved onto a tread.
    const double heel = 0.06;  // m behind the ankle
    std::vector<double> sig;
    {
        double s = L / 2;
        while (s + B.foot_m <= total + 1e-9) {  // (a fitted last step ends at `total` up to rounding)
            double sp = s;
            if (walk.profile.kind == GroundProfile::Kind::Steps) {
                for (std::size_t j = 0; j < walk.profile.points.size(); ++j) {
                    const double edge = walk.profile.points[j].x;  // riser
                    if (sp - heel < edge && sp + B.foot_m > edge) {  // foot straddles the riser
                        const double back = edge - B.foot_m - 0.01, fwd = edge + heel + 0.01;
                        const double prevs = sig.empty() ? -1e9 : sig.back();
                        sp = (back - prevs > 0.35 * L) ? back : fwd;
                    }
                }
            }
            if (!sig.empty() && sp - sig.back() > 0.62 * reach * 2)
                return Error{"", "/walk/profile", "a stair tread forces a step of " + fmt(sp - sig.back()) +
                                                     " m, longer than the leg allows"};
            sig.push_back(sp);
            s = sp + L;
        }
    }
    if (sig.size() < 3)
        return Error{"", "/walk/path", "the path (" + fmt(total) + " m on the ground) is too short for a walk of steps " + fmt(L) + " m"};
    const int N = static_cast<int>(sig.size()) - 1;  // windows 0..N-1, landing N ends the walk
    // Virtual steps -2, -1 behind the start so the walk begins in steady gait.
    std::vector<double> all_sig{sig[0] - 2 * L, sig[0] - L};
    all_sig.insert(all_sig.end(), sig.begin(), sig.end());
    plan.steps.resize(all_sig.size());
    // m, hip height at landing: the leading leg at full reach, lowered when a stance leg would
    // overstretch later in the step (the COM rises after landing).
    const double hip_land = std::sqrt(reach * reach - (L / 2) * (L / 2)) + B.ankle_h_px / ppm - hip_lower_m;

    auto point_ext = [&](double s) {  // extends the path straight beyond its ends
        if (s < 0) { const double h = path.heading(0); return path.point(0) + s * glm::dvec2(std::cos(h), std::sin(h)); }
        if (s > total) { const double h = path.heading(total); return path.point(total) + (s - total) * glm::dvec2(std::cos(h), std::sin(h)); }
        return path.point(s);
    };
    auto heading_ext = [&](double s) { return path.heading(std::clamp(s, 0.0, total)); };
    auto height_at = [&](double s) { return profile_height(walk.profile, std::max(s, 0.0)); };

    const int first_real = 0;
    for (int i = -2; i <= N; ++i) {
        Step& st = plan.at(i);
        st.foot = ((i % 2) + 2) % 2;
        st.t = i * plan.T;
        st.sigma = all_sig[static_cast<std::size_t>(i + 2)];
        st.height = height_at(st.sigma);
        const double h = heading_ext(st.sigma);
        const glm::dvec2 ln{std::sin(h), -std::cos(h)};
        st.ground = point_ext(st.sigma) + (st.foot == 0 ? 0.5 : -0.5) * plan.w * ln;
        if (i > -2) {
            const Step& pv = plan.at(i - 1);
            st.sigma_com = 0.5 * (pv.sigma + st.sigma);
        } else {
            st.sigma_com = st.sigma - L / 2;
        }
        const double hc = heading_ext(st.sigma_com);
        st.heading = hc;
        const glm::dvec2 cg = point_ext(st.sigma_com);
        const double rise = i > -2 ? 0.5 * (plan.at(i - 1).height + st.height) : st.height;
        st.com_target = {cg.x, hip_land + B.com_above_hip_m + rise, cg.y};
    }
    (void)first_real;
    // Turning: heading rate targets, and the sharpness check (c).
    for (int i = -2; i <= N; ++i) {
        Step& st = plan.at(i);
        const double ds = 0.05;
        st.omega = (heading_ext(st.sigma_com + ds) - heading_ext(st.sigma_com - ds)) / (2 * ds) * walk.speed;
        if (i > -2) {
            const double turn = std::abs(st.heading - plan.at(i - 1).heading) * 180 / kPi;
            if (turn > walk.max_turn_deg)
                return Error{"", "/walk/path/" + std::to_string(path.drawn_index(st.sigma)),
                             "the path turns too sharply to follow: " + fmt(turn, 1) + " degrees within one step (at most " +
                                 fmt(walk.max_turn_deg, 0) + "); round the corner or lower the speed"};
        }
    }
    if (report) {
        *report = WalkReport{};
        report->body_mass_kg = B.mass;
        report->body_height_m = B.height_m;
        report->step_length_m = L;
        report->cadence_hz = cad;
    }

    // Steady periodic gait on a straight level path (unknowns: strengths s and the landing
    // velocity v0): one step must advance L, return to the same height and mirror sideways.
    glm::dvec3 v0{walk.speed, 0, 0};
    double sway_z0 = 0;  // m, COM offset at landing towards the landing foot's medial side
    Strength steady;
    {
        Plan sp = plan;
        sp.steps.assign(3, Step{});
        sp.first = 1;
        sp.at(-1).foot = 1; sp.at(-1).t = -plan.T;
        sp.at(0).foot = 0; sp.at(0).t = 0;
        // Unknowns s_x, s_y, z0 (COM offset at landing along the landing foot's medial direction),
        // v0x, v0y, v0z. v_x(T) = v_x(0) holds for any s_x (eq 7 has no net impulse over a stance)
        // and the lateral equations are homogeneous in (s_z, v0z), so s_x = s_z = 1: the published
        // curves' own magnitudes; the lateral sway then follows.
        Vec6 p{1.0, 1.0, 0.01, walk.speed, 0.0, -0.05};
        auto res = [&](const Vec6& q) {
            Strength k{{q[0], q[1], 1.0}, {0, 0, 0}};
            sp.at(-1).k = k; sp.at(0).k = k;
            glm::dvec3 r{0, 0, q[2]}, v{q[3], q[4], q[5]};
            integrate_window(sp, 0, B.mass, r, v, nullptr);
            return Vec6{r.x - L, r.y, (r.z + q[2]), q[0] - 1.0, (v.y - q[4]) * plan.T, (v.z + q[5]) * plan.T};
        };
        double err = 0;
        newton6(p, res, 1e-10, 20, err);
        steady = Strength{{p[0], p[1], 1.0}, {0, 0, 0}};
        v0 = {p[3], p[4], p[5]};
        sway_z0 = p[2];
        if (!(p[1] > 0) || err > 1e-6) return Error{"", "/walk", "no steady gait exists for this step length and cadence"};
    }
    // Landing velocity targets: steady values turned to the path, plus the rate of climb.
    for (int i = -2; i <= N; ++i) {
        Step& st = plan.at(i);
        const glm::dvec2 fore{std::cos(st.heading), std::sin(st.heading)};
        const glm::dvec2 m = medial(st.foot, st.heading);  // v0.z is along the left foot's medial (+Z)
        const double len_ratio = (i > -2 && i < N) ? (plan.at(i + 1).sigma_com - plan.at(i - 1).sigma_com) / (2 * L) : 1.0;
        const glm::dvec2 h = v0.x * len_ratio * fore + v0.z * m;
        st.com_target.x += sway_z0 * m.x;  // the COM sways: at landing it is still over the other foot's side
        st.com_target.z += sway_z0 * m.y;
        double climb = 0;
        if (i > -2 && i < N) climb = (plan.at(i + 1).com_target.y - plan.at(i - 1).com_target.y) / (2 * plan.T);
        st.vel_target = {h.x, v0.y + climb, h.y};
    }

    // Per-step solves (b), (c).
    std::vector<ComNode> com;
    glm::dvec3 r = plan.at(0).com_target;
    glm::dvec3 v = plan.at(0).vel_target;
    plan.at(-2).k = steady; plan.at(-1).k = steady;
    com.push_back({0.0, r, v});
    for (int i = 0; i < N; ++i) {
        Step& cur = plan.at(i);
        const Step& nxt = plan.at(i + 1);
        // (c) yaw: theta'' = q1 sin(pi u) + q2 sin(2 pi u) over the window; theta and theta' at the
        // next landing are linear in (q1, q2), so Newton converges in one step (closed form).
        const double T = plan.T;
        cur.q1 = (nxt.omega - cur.omega) * kPi / (2 * T);
        cur.q2 = (nxt.heading - cur.heading - cur.omega * T - cur.q1 * T * T / kPi) * 2 * kPi / (T * T);
        // (b) strengths so that the COM meets the next landing's position and velocity.
        Vec6 p = from_strength(i == 0 ? steady : plan.at(i - 1).k);
        const glm::dvec3 r0 = r, vv0 = v;
        auto res = [&](const Vec6& q) {
            cur.k = to_strength(q);
            glm::dvec3 rr = r0, vv = vv0;
            integrate_window(plan, i, B.mass, rr, vv, nullptr);
            const glm::dvec3 er = rr - nxt.com_target, ev = (vv - nxt.vel_target) * T;
            return Vec6{er.x, er.y, er.z, ev.x, ev.y, ev.z};
        };
        double err = 0;
        cur.iterations = newton6(p, res, 1e-5, 20, err);
        cur.k = to_strength(p);
        {
            const Vec6 e = res(p);
            cur.error = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
        }
        if (cur.error > 1e-3 || !(cur.k.s.y > 0))
            return Error{"", "/walk/path/" + std::to_string(path.drawn_index(cur.sigma)),
                         "the walk cannot meet its footprints here (COM misses by " + fmt(cur.error * 1000, 1) + " mm)"};
        integrate_window(plan, i, B.mass, r, v, &com);
    }
    const double duration = N * plan.T;

    // COM at any t: cubic Hermite between integration nodes.
    auto com_at = [&](double t, glm::dvec3* vel = nullptr) {
        t = std::clamp(t, 0.0, duration);
        auto it = std::lower_bound(com.begin(), com.end(), t, [](const ComNode& n, double x) { return n.t < x; });
        if (it == com.begin()) { if (vel) *vel = it->v; return it->r; }
        if (it == com.end()) { if (vel) *vel = com.back().v; return com.back().r; }
        const ComNode& a = *(it - 1);
        const ComNode& b = *it;
        const double h = b.t - a.t, u = (t - a.t) / h;
        const double h00 = 2 * u * u * u - 3 * u * u + 1, h10 = u * u * u - 2 * u * u + u, h01 = -2 * u * u * u + 3 * u * u,
                     h11 = u * u * u - u * u;
        if (vel) *vel = a.v + (b.v - a.v) * u;
        return h00 * a.r + h10 * h * a.v + h01 * b.r + h11 * h * b.v;
    };
    auto window_of = [&](double t) { return std::clamp(static_cast<int>(std::floor(t / plan.T)), 0, N - 1); };
    auto heading_at = [&](double t) {
        const int i = window_of(t);
        return heading_in_window(plan.at(i), plan.T, std::clamp(t, 0.0, duration));
    };
    // Hip in the picture: above the COM's nearest path point, depth-scaled; mirror by heading.
    struct HipState { glm::dvec2 img; double scale, mirror, sigma; };
    auto hip_at = [&](double t) {
        const glm::dvec3 c = com_at(t);
        const int i = window_of(t);
        const double lo = plan.at(i).sigma_com - 0.5, hi = plan.at(std::min(i + 1, N)).sigma_com + 0.5;
        const double sc = path.project({c.x, c.z}, lo, hi);
        const glm::dvec2 g = point_ext(sc);
        HipState h;
        h.sigma = sc;
        h.scale = gm.scale_at(g);
        h.mirror = std::cos(heading_at(t)) < 0 ? -1.0 : 1.0;
        h.img = gm.to_image(g) - glm::dvec2(0, (c.y - B.com_above_hip_m) * ppm * h.scale);
        return h;
    };
    // image -> the card's local frame (rest px, facing +x): local = hip_rest + M^-1 (img - hip) / s
    auto to_local = [&](const HipState& h, glm::dvec2 img) {
        glm::dvec2 d = (img - h.img) / h.scale;
        d.x *= h.mirror;
        return hip_rest + d;
    };
    // Planted ankles in the picture.
    for (int i = -2; i <= N; ++i) {
        Step& st = plan.at(i);
        const glm::dvec2 g = point_ext(st.sigma);  // the card is flat: no step-width offset in the picture
        st.img_scale = gm.scale_at(g);
        st.img_ankle = gm.to_image(g) - glm::dvec2(0, (st.height * ppm + B.ankle_h_px) * st.img_scale);
    }
    if (report) {
        for (int i = 0; i <= N; ++i) {
            const Step& st = plan.at(i);
            Footstep f;
            f.foot = st.foot;
            f.t_land = st.t;
            f.t_off = st.t + plan.Ts;
            f.image_px = st.img_ankle;
            f.world_m = {st.ground.x, st.height, st.ground.y};
            f.distance_m = st.sigma;
            f.heading_rad = heading_in_window(plan.at(std::min(i, N - 1)), plan.T, st.t);
            f.path_heading_rad = heading_ext(st.sigma_com);
            f.com_m = com_at(st.t);
            path.project({f.com_m.x, f.com_m.z}, st.sigma_com - 0.5, st.sigma_com + 0.5, &f.com_lateral_m);
            f.iterations = i < N ? st.iterations : 0;
            f.com_error_m = i < N ? st.error : 0;
            // floor torque = I_z theta''; I_z of the body about the vertical ~ M (0.15 m)^2 (documented)
            f.floor_torque_nm = B.mass * 0.0225 * std::max(std::abs(st.q1) + std::abs(st.q2), 0.0);
            report->max_iterations = std::max(report->max_iterations, f.iterations);
            report->max_com_error_m = std::max(report->max_com_error_m, f.com_error_m);
            report->footsteps.push_back(f);
        }
        report->seconds = duration;
    }

    // ---- joint angles (d) ----
    const glm::dvec2 foot_vec_rest[2] = {R.nodes[B.toe[0]].pos - R.nodes[B.ankle[0]].pos, R.nodes[B.toe[1]].pos - R.nodes[B.ankle[1]].pos};
    auto rest_dir = [&](int bone) { const Bone& b = R.bones[bone]; return glm::normalize(R.nodes[b.to].pos - R.nodes[b.from].pos); };
    double l1 = B.thigh_px[0], l2 = B.shank_px[0];  // px, of the leg being posed (set per side below)
    // Two-link IK, knee forward (+x local). Returns false when out of reach.
    auto ik = [&](glm::dvec2 hip, glm::dvec2 ankle, glm::dvec2& knee) {
        const glm::dvec2 d = ankle - hip;
        const double dist = glm::length(d);
        if (dist > (l1 + l2) * 0.9995 || dist < std::abs(l1 - l2) + 1e-6) return false;
        const double a = std::acos(std::clamp((l1 * l1 + dist * dist - l2 * l2) / (2 * l1 * dist), -1.0, 1.0));
        knee = hip + rot(d / dist, -a) * l1;
        return true;
    };
    const double reach_px = reach * ppm;
    // Stance foot in local px at t: flat with the ankle planted, or rolled about the planted toe once
    // the flat ankle is beyond reach (heel rise). Toe contact point fixed in the picture throughout roll.
    struct FootPose { glm::dvec2 ankle, toe; bool ok; };
    std::map<int, glm::dvec2> roll_toe_img;  // step -> toe image position frozen at heel-off
    std::map<int, double> roll_start;
    auto stance_foot = [&](int si, const HipState& h, double t) {
        const Step& st = plan.at(si);
        const int f = st.foot;
        FootPose fp;
        const glm::dvec2 a = to_local(h, st.img_ankle);
        const glm::dvec2 toe_img_flat = st.img_ankle + st.img_scale * glm::dvec2(h.mirror * foot_vec_rest[f].x, foot_vec_rest[f].y);
        auto rs = roll_start.find(si);
        const bool rolled = rs != roll_start.end() && t >= rs->second;
        if (!rolled && glm::length(a - hip_rest) <= reach_px) {
            fp.ankle = a;
            fp.toe = a + foot_vec_rest[f];
            fp.ok = true;
            return fp;
        }
        if (!rolled) { roll_start[si] = t; roll_toe_img[si] = toe_img_flat; }
        const glm::dvec2 toe = to_local(h, roll_toe_img[si]);
        const glm::dvec2 back = -foot_vec_rest[f];  // toe -> ankle
        // heel rise: rotate toe->ankle upward about the toe (positive angle: +x towards +y, and
        // the ankle lies behind the toe, so this lifts it)
        double lo = 0, hi = 1.4;
        auto dist = [&](double phi) { return glm::length(toe + rot(back, phi) - hip_rest); };
        if (dist(hi) > reach_px) { fp.ok = false; fp.ankle = toe + rot(back, hi); fp.toe = toe; return fp; }
        if (dist(lo) <= reach_px) hi = lo;
        for (int k = 0; k < 36 && hi != lo; ++k) {
            const double mid = 0.5 * (lo + hi);
            if (dist(mid) > reach_px) lo = mid; else hi = mid;
        }
        fp.ankle = toe + rot(back, hi);
        fp.toe = toe;
        fp.ok = true;
        return fp;
    };

    // Output sampling.
    const int over = std::max(1, static_cast<int>(std::ceil(240.0 / fps)));
    const double dts = 1.0 / (fps * over);
    const int ns = static_cast<int>(std::floor(duration / dts + 1e-9)) + 1;
    std::vector<std::vector<double>> ang(R.bones.size(), std::vector<double>(static_cast<std::size_t>(ns), 0.0));
    std::vector<double> rx(ns), ry(ns), rsc(ns), rm(ns);
    std::vector<HipState> hips(ns);
    for (int k = 0; k < ns; ++k) hips[k] = hip_at(k * dts);

    // Which step a foot stands on at t, or -1000 if swinging (then `from`, `to` are its steps).
    auto foot_phase = [&](int f, double t, int& from, int& to) {
        for (int i = -2; i <= N; ++i) {
            const Step& st = plan.at(i);
            if (st.foot != f) continue;
            if (t >= st.t - 1e-12 && t <= st.t + plan.Ts) return i;
        }
        for (int i = -2; i + 2 <= N; ++i) {
            const Step& st = plan.at(i);
            if (st.foot == f && t > st.t + plan.Ts && t < plan.at(i + 2).t) { from = i; to = i + 2; return -1000; }
        }
        from = to = N;
        return N;
    };

    const glm::dvec2 dthigh = rest_dir(B.thigh[0]), dshank = rest_dir(B.shank[0]);
    for (int f = 0; f < 2; ++f) {
        l1 = B.thigh_px[f];
        l2 = B.shank_px[f];
        // Winter (2009) table 4.1 segment fractions: thigh 0.100 M, COM 0.433 from the hip, radius of
        // gyration 0.323; shank + foot 0.061 M, COM 0.606, radius 0.416.
        Leg2 leg{l1 / ppm, 0.433 * l1 / ppm, 0.606 * l2 / ppm, 0.100 * B.mass, 0.061 * B.mass, 0, 0};
        leg.I1 = leg.m1 * std::pow(0.323 * l1 / ppm, 2);
        leg.I2 = leg.m2 * std::pow(0.416 * l2 / ppm, 2);
        // Swing state carried across samples.
        bool swinging = false;
        glm::dvec2 q{0, 0}, qd{0, 0};
        std::map<int, std::pair<glm::dvec2, double>> lift_off;
        for (int k = 0; k < ns; ++k) {
            const double t = k * dts;
            const HipState& h = hips[k];
            int from = 0, to = 0;
            const int si = foot_phase(f, t, from, to);
            glm::dvec2 knee, ankle, toe;
            if (si != -1000) {
                swinging = false;
                const FootPose fp = stance_foot(si, h, t);
                if (!fp.ok || !ik(hip_rest, fp.ankle, knee))
                    return Error{"", "/walk/path/" + std::to_string(path.drawn_index(plan.at(si).sigma)),
                                 "the stance leg cannot reach its footprint at t = " + fmt(t, 3) +
                                     " s: the step is longer than the leg allows", kReachRetry};
                ankle = fp.ankle; toe = fp.toe;
            } else {
                // Swing (d): foot-tip path fixed in advance, from the lift-off ankle to the next
                // footprint with a clearance bump; a two-link leg follows it under computed hip/knee
                // torques (the controller), integrated by RK4 on the leg's equations of motion.
                const Step& s0 = plan.at(from);
                const Step& s1 = plan.at(to);
                const double ta = s0.t + plan.Ts, tb = s1.t;
                const double lift = (walk.clearance_m + std::abs(s1.height - s0.height)) * ppm;
                auto desired_img_rel = [&](double tt, const HipState& hs, double& pitch) {
                    const double u = std::clamp((tt - ta) / (tb - ta), 0.0, 1.0);
                    const double m = u * u * u * (10 - 15 * u + 6 * u * u);  // minimum jerk
                    auto cached = lift_off.find(from);
                    if (cached == lift_off.end()) {  // the lift-off ankle (image) and foot pitch, once per swing
                        const HipState h0 = hip_at(ta);
                        const FootPose off = stance_foot(from, h0, ta);
                        const glm::dvec2 oi = h0.img + h0.scale * glm::dvec2(h0.mirror * (off.ankle - hip_rest).x, (off.ankle - hip_rest).y);
                        cached = lift_off.emplace(from, std::pair{oi, signed_angle(-foot_vec_rest[f], off.ankle - off.toe)}).first;
                    }
                    const glm::dvec2 off_img = cached->second.first;
                    glm::dvec2 p = off_img + m * (s1.img_ankle - off_img);
                    p.y -= lift * hs.scale * 28.935 * u * u * (1 - u) * (1 - u) * (1 - u);  // peak 1 at u = 0.4, no kink at lift-off or landing
                    pitch = cached->second.second * std::max(0.0, 1 - 2 * u);
                    return to_local(hs, p);
                };
                auto q_des = [&](double tt) {
                    const HipState hs = hip_at(tt);
                    double pitch = 0;
                    glm::dvec2 a = desired_img_rel(tt, hs, pitch);
                    // the hip runs ahead of a slowly lifting foot: keep the tip path within reach
                    // (the knee bends instead), as the stance foot's heel rise does
                    if (glm::length(a - hip_rest) > reach_px) a = hip_rest + glm::normalize(a - hip_rest) * reach_px;
                    glm::dvec2 kn;
                    if (!ik(hip_rest, a, kn)) kn = hip_rest + glm::normalize(a - hip_rest) * l1;
                    const glm::dvec2 u1 = (kn - hip_rest) / l1, u2 = glm::normalize(a - kn);
                    return glm::dvec2(std::atan2(u1.x, u1.y), std::atan2(u2.x, u2.y));
                };
                auto hip_acc = [&](double tt) {  // m/s^2 in the local frame
                    const double e = 2e-3;
                    const glm::dvec2 a = (hip_at(tt + e).img - 2.0 * hip_at(tt).img + hip_at(tt - e).img) / (e * e);
                    return glm::dvec2(a.x * h.mirror, a.y) / (ppm * h.scale);
                };
                if (!swinging) {
                    swinging = true;
                    q = q_des(t);
                    qd = (q_des(t + 1e-4) - q_des(t - 1e-4)) / 2e-4;
                } else {
                    // RK4 from t - dts to t with the computed-torque controller
                    const double kp = 2500, kd = 100;  // 1/s^2, 1/s: critically damped at 50 rad/s
                    auto accel = [&](double tt, glm::dvec2 qq, glm::dvec2 qqd) {
                        const double e = 1e-3;
                        const glm::dvec2 qa = q_des(tt - e), qb = q_des(tt), qc = q_des(tt + e);
                        const glm::dvec2 qdd_d = (qa - 2.0 * qb + qc) / (e * e), qd_d = (qc - qa) / (2 * e);
                        double M[2][2];
                        glm::dvec2 hh;
                        const glm::dvec2 acc_h = hip_acc(tt);
                        leg.terms(qq, qqd, acc_h, M, hh);
                        const glm::dvec2 want = qdd_d + kd * (qd_d - qqd) + kp * (qb - qq);
                        // generalized torques the controller commands: Q = M want + h
                        const glm::dvec2 Q{M[0][0] * want.x + M[0][1] * want.y + hh.x, M[1][0] * want.x + M[1][1] * want.y + hh.y};
                        // plant: M q'' = Q - h
                        const glm::dvec2 rhs = Q - hh;
                        const double det = M[0][0] * M[1][1] - M[0][1] * M[1][0];
                        return glm::dvec2((M[1][1] * rhs.x - M[0][1] * rhs.y) / det, (M[0][0] * rhs.y - M[1][0] * rhs.x) / det);
                    };
                    const double t0 = t - dts;
                    const glm::dvec2 a1 = accel(t0, q, qd), v1 = qd;
                    const glm::dvec2 a2 = accel(t0 + dts / 2, q + v1 * (dts / 2), qd + a1 * (dts / 2)), v2 = qd + a1 * (dts / 2);
                    const glm::dvec2 a3 = accel(t0 + dts / 2, q + v2 * (dts / 2), qd + a2 * (dts / 2)), v3 = qd + a2 * (dts / 2);
                    const glm::dvec2 a4 = accel(t, q + v3 * dts, qd + a3 * dts), v4 = qd + a3 * dts;
                    q += (dts / 6) * (v1 + 2.0 * v2 + 2.0 * v3 + v4);
                    qd += (dts / 6) * (a1 + 2.0 * a2 + 2.0 * a3 + a4);
                }
                // Over the last fifth of the swing the dynamic result is blended into the planned
                // landing pose so that the foot lands exactly on its footprint.
                const double ub = std::clamp(((t - ta) / (tb - ta) - 0.8) / 0.2, 0.0, 1.0);
                const double wb = ub * ub * (3 - 2 * ub);
                const glm::dvec2 qs = wb > 0 ? q + wb * (q_des(t) - q) : q;
                knee = hip_rest + l1 * glm::dvec2(std::sin(qs.x), std::cos(qs.x));
                ankle = knee + l2 * glm::dvec2(std::sin(qs.y), std::cos(qs.y));
                double pitch = 0;
                (void)desired_img_rel(t, h, pitch);
                toe = ankle + rot(foot_vec_rest[f], pitch);
            }
            (void)dthigh; (void)dshank;
            const glm::dvec2 hip = hip_rest;
            ang[B.thigh[f]][k] = signed_angle(rest_dir(B.thigh[f]), knee - hip);
            ang[B.shank[f]][k] = signed_angle(rest_dir(B.shank[f]), ankle - knee);
            ang[B.foot[f]][k] = signed_angle(rest_dir(B.foot[f]), toe - ankle);
        }
    }
    // Arms from the legs (opposite thigh), small torso and head motion.
    for (int k = 0; k < ns; ++k) {
        const double t = k * dts;
        const double phase = 2 * kPi * t / (2 * plan.T);
        for (int s = 0; s < 2; ++s) {
            const double sw = 0.6 * ang[B.thigh[1 - s]][k];
            ang[B.upper_arm[s]][k] = sw;
            ang[B.forearm[s]][k] = sw + 0.6 * std::min(0.0, sw) - 0.15;  // elbow bends more on the forward swing
        }
        const double torso = 0.04 + 0.012 * std::cos(2 * phase);   // rad forward lean, twice per cycle
        ang[B.torso][k] = torso;
        ang[B.head][k] = 0.5 * (0.04 - torso);                       // head keeps the gaze level
        const HipState& h = hips[k];
        rx[k] = h.img.x - hip_rest.x;
        ry[k] = h.img.y - hip_rest.y;
        rsc[k] = h.scale;
        rm[k] = h.mirror;
    }
    if (report) {
        for (int k = 0; k < ns; ++k) {
            const double t = k * dts;
            GrfSample g;
            g.t = t;
            const int i = window_of(t);
            const double hd = heading_at(t);
            for (int j = std::max(-2, i - 1); j <= std::min(N, i + 1); ++j) {
                const glm::dvec3 F = foot_force(plan.at(j), plan.Ts, B.mass, hd, t);
                (plan.at(j).foot == 0 ? g.left_n : g.right_n) += F;
            }
            g.com_m = com_at(t);
            report->grf.push_back(g);
        }
    }

    Motion m;
    m.source = "walk";
    m.fps = fps;
    auto add = [&](ChannelKind kind, int index, std::vector<double> samples) {
        Channel c;
        c.kind = kind;
        c.index = index;
        c.t0 = 0;
        c.dt = dts;
        c.samples = std::move(samples);
        m.channels.push_back(std::move(c));
    };
    if (walk.cycle) {
        // One gait cycle (two steps) from the middle of the walk, walked on the spot: the forward
        // progression is removed so that the root loops. Only for straight level paths.
        const double turn = std::abs(plan.at(N).heading - plan.at(0).heading);
        if (turn > 1e-3 || walk.profile.kind != GroundProfile::Kind::Flat)
            return Error{"", "/walk/cycle", "a looping gait cycle needs a straight, level path"};
        const int ca = static_cast<int>(std::round((N / 2 / 2) * 2 * plan.T / dts));
        const int per = static_cast<int>(std::round(2 * plan.T / dts));
        if (ca + per >= ns)
            return Error{"", "/walk/path",
                         "the path gives " + count(N, "step", "steps") + " of " + fmt(plan.L) +
                             " m, too few for a gait cycle: the cycle is cut from the middle of the walk, after its "
                             "first steps, so draw a path of at least 5 steps (about " + fmt(5.5 * plan.L) + " m)"};
        const double cdt = 2 * plan.T / per;  // exact so that the loop closes
        m.period = 2 * plan.T;
        m.periodic = true;
        auto cut = [&](const std::vector<double>& s, bool detrend) {
            std::vector<double> o(static_cast<std::size_t>(per));
            const double drift = s[ca + per] - s[ca];
            for (int k = 0; k < per; ++k) o[k] = s[ca + k] - (detrend ? drift * k / per + s[ca] : 0.0);
            return o;
        };
        for (std::size_t b = 0; b < R.bones.size(); ++b) add(ChannelKind::BoneAngle, static_cast<int>(b), cut(ang[b], false));
        add(ChannelKind::RootX, B.hip, cut(rx, true));
        add(ChannelKind::RootY, B.hip, cut(ry, false));
        add(ChannelKind::RootScale, B.hip, cut(rsc, false));
        add(ChannelKind::RootMirror, B.hip, cut(rm, false));
        for (auto& c : m.channels) c.dt = cdt;
        return m;
    }
    m.period = duration;
    m.periodic = false;
    for (std::size_t b = 0; b < R.bones.size(); ++b) add(ChannelKind::BoneAngle, static_cast<int>(b), ang[b]);
    add(ChannelKind::RootX, B.hip, rx);
    add(ChannelKind::RootY, B.hip, ry);
    add(ChannelKind::RootScale, B.hip, rsc);
    add(ChannelKind::RootMirror, B.hip, rm);
    return m;
}

}  // namespace

Result<Motion> simulate_walk(const RigData& rig, const WalkParams& walk, double ppm, double fps, WalkReport* report) {
    // The hip is lowered in 1 cm steps (at most 12 cm, a visibly crouched gait) until every stance
    // leg reaches its footprint; beyond that the path asks for steps the leg cannot make.
    for (int k = 0;; ++k) {
        auto r = simulate_walk_impl(rig, walk, ppm, fps, report, 0.01 * k);
        if (r.is_ok() || r.error().exit_code != kReachRetry) return r;
        if (k == 12) {
            Error e = r.error();
            e.exit_code = 1;
            return e;
        }
    }
}

}  // namespace dyntex
