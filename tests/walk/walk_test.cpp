// Walking figure (method.md 4): physical invariants of the GRF model and of the posed rig.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include <glm/geometric.hpp>

#include "dyntex/formats/walk_json.hpp"
#include "dyntex/walk/walk.hpp"

using namespace dyntex;

namespace {

constexpr double kPpm = 300;  // px/m
constexpr double kGround = 1000;

// A person rig with the formats.md names, 1.7 m tall, proportions after Winter (2009) table 4.1.
RigData person(double x = 300) {
    const double H = 1.7 * kPpm;
    RigData rig;
    auto N = [&](const char* n, double px, double py) { rig.nodes.push_back({n, {px, py}, false}); return static_cast<int>(rig.nodes.size()) - 1; };
    const double ah = 0.039 * H, th = 0.245 * H, sh = 0.246 * H;
    const int hip = N("hip", x, kGround - ah - sh - th);
    const int neck = N("neck", x + 4, kGround - 0.818 * H);
    const int head = N("head_top", x + 6, kGround - H);
    auto arm = [&](const char* e, const char* w) {
        const int el = N(e, x + 6, kGround - 0.818 * H + 0.186 * H);
        const int wr = N(w, x + 10, kGround - 0.818 * H + 0.186 * H + 0.146 * H);
        return std::pair{el, wr};
    };
    auto [el_l, wr_l] = arm("elbow_l", "wrist_l");
    auto [el_r, wr_r] = arm("elbow_r", "wrist_r");
    auto leg = [&](const char* k, const char* a, const char* t) {
        const int kn = N(k, x + 3, kGround - ah - sh);
        const int an = N(a, x, kGround - ah);
        const int to = N(t, x + 0.11 * H, kGround);
        return std::array<int, 3>{kn, an, to};
    };
    auto Ll = leg("knee_l", "ankle_l", "toe_l");
    auto Lr = leg("knee_r", "ankle_r", "toe_r");
    auto B = [&](const char* n, int a, int b, double hw) {
        Bone bone{n, a, b, 0, static_cast<int>(rig.bones.size())};
        bone.rect = RectRegion{hw, 6, 6};
        rig.bones.push_back(bone);
        rig.layer_names.push_back(n);
    };
    B("torso", hip, neck, 40); B("head", neck, head, 30);
    B("upper_arm_l", neck, el_l, 12); B("forearm_l", el_l, wr_l, 10);
    B("upper_arm_r", neck, el_r, 12); B("forearm_r", el_r, wr_r, 10);
    B("thigh_l", hip, Ll[0], 22); B("shank_l", Ll[0], Ll[1], 16); B("foot_l", Ll[1], Ll[2], 10);
    B("thigh_r", hip, Lr[0], 22); B("shank_r", Lr[0], Lr[1], 16); B("foot_r", Lr[1], Lr[2], 10);
    rig.groups.push_back(PlantGroup{"body"});
    EXPECT_EQ(build_topology(rig), "");
    return rig;
}

int node(const RigData& r, const std::string& n) {
    for (std::size_t i = 0; i < r.nodes.size(); ++i) if (r.nodes[i].name == n) return static_cast<int>(i);
    return -1;
}

WalkParams straight(double metres = 8) {
    WalkParams w;
    w.path = {{300, kGround}, {300 + metres * kPpm, kGround}};
    w.speed = 1.3;
    return w;
}

WalkParams turning() {
    WalkParams w;
    w.path = {{200, 1000}, {1400, 1000}, {2200, 900}, {2800, 650}};  // bends away from the camera by ~60 degrees
    return w;
}

WalkParams stairs() {
    WalkParams w = straight(7);
    w.profile.kind = GroundProfile::Kind::Steps;
    for (int i = 0; i < 8; ++i) w.profile.points.push_back({2.0 + 0.30 * i, 0.17 * (i + 1)});
    return w;
}

struct WalkRun { Motion m; WalkReport rep; };
WalkRun run(const RigData& rig, const WalkParams& w) {
    WalkReport rep;
    auto r = simulate_walk(rig, w, kPpm, 24, &rep);
    EXPECT_TRUE(r.is_ok()) << (r.is_ok() ? "" : r.error().to_string());
    return {r.is_ok() ? *r : Motion{}, rep};
}

std::vector<glm::dvec2> nodes_at(const RigData& rig, const Motion& m, double t) {
    return node_positions(rig, m.evaluate(t, rig.bones.size(), rig.nodes.size()));
}

// Planted feet move < 0.5 px: the toe over the whole stance (flat, then rolling on it), the ankle
// until mid-stance (foot flat). Checked at frame times and in between samples. With a horizon the
// flat card's scale changes while a foot is down, so the drawn foot's length changes by
// |delta scale| x foot length: the toe is then allowed that much more (the ankle is not).
void expect_no_sliding(const RigData& rig, const WalkRun& r) {
    const double dt = 1.0 / 96;
    for (const Footstep& f : r.rep.footsteps) {
        const char* side = f.foot == 0 ? "_l" : "_r";
        const int toe = node(rig, std::string("toe") + side), ankle = node(rig, std::string("ankle") + side);
        const double a = std::max(f.t_land, 0.0), b = std::min(f.t_off, r.m.period);
        if (b - a < 0.1) continue;
        const auto p0 = nodes_at(rig, r.m, a);
        double toe_move = 0, ankle_move = 0, dscale = 0;
        const int hip = node(rig, "hip");
        const double s0 = r.m.evaluate(a, rig.bones.size(), rig.nodes.size()).roots[hip].scale;
        const double foot_px = glm::length(rig.nodes[toe].pos - rig.nodes[ankle].pos);
        for (double t = a; t <= b; t += dt) {
            const auto p = nodes_at(rig, r.m, t);
            dscale = std::max(dscale, std::abs(r.m.evaluate(t, rig.bones.size(), rig.nodes.size()).roots[hip].scale - s0));
            toe_move = std::max(toe_move, glm::length(p[toe] - p0[toe]));
            if (t < f.t_land + 0.4 * (f.t_off - f.t_land)) ankle_move = std::max(ankle_move, glm::length(p[ankle] - p0[ankle]));
        }
        EXPECT_LT(toe_move, 0.5 + dscale * foot_px) << "step at t=" << f.t_land;
        EXPECT_LT(ankle_move, 0.5) << "step at t=" << f.t_land;
    }
}

}  // namespace

TEST(WalkGrf, FittedShapesMatchPublishedLandmarks) {
    // Vertical double hump ~1.1 BW near 20 % / 80 %, mid-stance valley ~0.7; braking then
    // propulsion about +-0.2 BW; medial ~0.05 BW (sim/walk/data/grf_landmarks.csv).
    EXPECT_NEAR(grf_shape(0.2).y, 1.12, 0.12);
    EXPECT_NEAR(grf_shape(0.8).y, 1.10, 0.12);
    EXPECT_NEAR(grf_shape(0.5).y, 0.75, 0.1);
    EXPECT_NEAR(grf_shape(0.15).x, -0.20, 0.03);
    EXPECT_NEAR(grf_shape(0.85).x, 0.21, 0.03);
    EXPECT_NEAR(grf_shape(0.5).z, 0.04, 0.02);
    EXPECT_EQ(grf_shape(0.0).y, 0.0);
    EXPECT_EQ(grf_shape(1.0).y, 0.0);
}

TEST(WalkGait, DefaultStepFromAlexander) {
    double L = 0, c = 0;
    default_step(0.9, 1.3, L, c);
    // 1.7 m adult at 1.3 m/s: step ~0.6-0.7 m, cadence ~1.8-2.2 steps/s (normal walking)
    EXPECT_GT(L, 0.55); EXPECT_LT(L, 0.75);
    EXPECT_GT(c, 1.7); EXPECT_LT(c, 2.3);
}

TEST(WalkBody, MassesFromRegions) {
    const RigData rig = person();
    WalkParams w;
    const auto m = link_masses(rig, w, kPpm);
    ASSERT_EQ(m.size(), rig.bones.size());
    // torso rect: (length + 12 px) x 80 px at 300 px/m, x 0.2 m x 1000 kg/m^3
    const double len = glm::length(rig.nodes[1].pos - rig.nodes[0].pos);
    EXPECT_NEAR(m[0].mass_kg, (len + 12) / kPpm * 80 / kPpm * 0.2 * 1000, 1e-9);
    w.density_kg_m3 = 500;
    EXPECT_NEAR(link_masses(rig, w, kPpm)[0].mass_kg, 0.5 * m[0].mass_kg, 1e-9);
    w.body_mass_kg = 70;
    double total = 0;
    for (const auto& l : link_masses(rig, w, kPpm)) total += l.mass_kg;
    EXPECT_NEAR(total, 70, 1e-9);
}

TEST(WalkStraight, WeightExcursionConvergenceAndNoSliding) {
    const RigData rig = person();
    const WalkRun r = run(rig, straight());
    ASSERT_GT(r.rep.footsteps.size(), 8u);
    EXPECT_LE(r.rep.max_iterations, 20);
    EXPECT_LT(r.rep.max_com_error_m, 1e-3);
    // one steady cycle (two steps) in the middle
    const double T = 1.0 / r.rep.cadence_hz;
    const double t0 = 4 * T, t1 = 6 * T;
    double fy = 0, ymin = 1e9, ymax = -1e9;
    int n = 0;
    for (const GrfSample& g : r.rep.grf)
        if (g.t >= t0 && g.t < t1) {
            fy += g.left_n.y + g.right_n.y; ++n;
            ymin = std::min(ymin, g.com_m.y); ymax = std::max(ymax, g.com_m.y);
        }
    fy /= n;
    // sideways: the path lies on the ground row of the rig (Z = 0); the COM sways but stays within 5 cm
    double sway = 0;
    for (const GrfSample& g : r.rep.grf) sway = std::max(sway, std::abs(g.com_m.z));
    EXPECT_LT(sway, 0.05);
    EXPECT_GT(sway, 0.005);  // and it does sway towards the stance foot
    const double weight = r.rep.body_mass_kg * 9.81;
    EXPECT_NEAR(fy / weight, 1.0, 0.01);
    EXPECT_GT(ymax - ymin, 0.02);
    EXPECT_LT(ymax - ymin, 0.06);
    EXPECT_NEAR(r.rep.body_height_m, 1.7, 0.01);
    expect_no_sliding(rig, r);
    // walks towards +x: no mirror; moves about speed x duration
    const auto pa = nodes_at(rig, r.m, 0), pb = nodes_at(rig, r.m, r.m.period);
    EXPECT_NEAR((pb[0].x - pa[0].x) / kPpm / r.m.period, 1.3, 0.1);
}

TEST(WalkStraight, BoneLengthsPreserved) {
    const RigData rig = person();
    const WalkRun r = run(rig, straight(4));
    for (double t = 0; t < r.m.period; t += 0.13) {
        const auto p = nodes_at(rig, r.m, t);
        for (const Bone& b : rig.bones)
            EXPECT_NEAR(glm::length(p[b.to] - p[b.from]), glm::length(rig.nodes[b.to].pos - rig.nodes[b.from].pos), 1e-6);
    }
}

TEST(WalkTurn, FollowsPathHeadingAndStaysOnIt) {
    const RigData rig = person();
    const WalkRun r = run(rig, turning());
    EXPECT_LE(r.rep.max_iterations, 20);
    EXPECT_LT(r.rep.max_com_error_m, 1e-3);
    double turned = 0;
    for (const Footstep& f : r.rep.footsteps) {
        EXPECT_LT(std::abs(f.com_lateral_m), 0.05) << f.t_land;
        EXPECT_LT(std::abs(f.heading_rad - f.path_heading_rad) * 180 / std::numbers::pi, 2.0) << f.t_land;
        turned = std::max(turned, std::abs(f.heading_rad - r.rep.footsteps.front().heading_rad));
    }
    EXPECT_GT(turned * 180 / std::numbers::pi, 40);  // it really turned
    for (const GrfSample& g : r.rep.grf) (void)g;
    expect_no_sliding(rig, r);
}

TEST(WalkTurn, TurningBackMirrorsTheCard) {
    const RigData rig = person();
    WalkParams w;
    w.path = {{300, 1000}, {1800, 1000}, {2400, 900}, {2600, 700}, {2400, 500}, {1800, 400}, {600, 400}};
    const WalkRun r = run(rig, w);
    const Pose a = r.m.evaluate(0.5, rig.bones.size(), rig.nodes.size());
    const Pose b = r.m.evaluate(r.m.period - 0.5, rig.bones.size(), rig.nodes.size());
    EXPECT_EQ(a.roots[node(rig, "hip")].mirror, 1.0);
    EXPECT_EQ(b.roots[node(rig, "hip")].mirror, -1.0);
}

TEST(WalkStairs, EveryFootLandsOnATread) {
    const RigData rig = person();
    const WalkParams w = stairs();
    const WalkRun r = run(rig, w);
    EXPECT_LE(r.rep.max_iterations, 20);
    EXPECT_LT(r.rep.max_com_error_m, 1e-3);
    const double foot = 0.11 * 1.7;
    int on_stairs = 0;
    for (const Footstep& f : r.rep.footsteps) {
        for (const auto& p : w.profile.points)  // no riser under the foot (heel 6 cm behind the ankle .. toe)
            EXPECT_FALSE(f.distance_m - 0.06 < p.x && f.distance_m + foot > p.x) << "foot at " << f.distance_m << " straddles riser " << p.x;
        double h = 0;
        for (const auto& p : w.profile.points) if (f.distance_m >= p.x) h = p.y;
        EXPECT_NEAR(f.world_m.y, h, 1e-9);
        if (h > 0) ++on_stairs;
    }
    EXPECT_GE(on_stairs, 6);
    expect_no_sliding(rig, r);
}

// The walk uses the path it is given: with the default step length the last footprint's toe
// ends at the path's end (not up to a step short of it), the step changes from Alexander's by at
// most half a step over the walk, and the speed is kept. A step length the shot sets is kept.
TEST(WalkPath, LastFootprintEndsAtThePathsEnd) {
    const RigData rig = person();
    auto dist = [&](const char* a, const char* b) { return glm::length(rig.nodes[node(rig, a)].pos - rig.nodes[node(rig, b)].pos) / kPpm; };
    const double foot = dist("ankle_l", "toe_l");  // m
    // Alexander's step takes the hip's height: thigh + shank + the ankle's height.
    const double leg = dist("hip", "knee_l") + dist("knee_l", "ankle_l") + 0.039 * 1.7;
    for (const double metres : {3.1, 5.3, 6.0, 7.7})
        for (const double speed : {0.9, 1.3, 2.5}) {
            WalkParams w = straight(metres);
            w.speed = speed;
            const WalkRun r = run(rig, w);
            ASSERT_GE(r.rep.footsteps.size(), 3u) << metres << " m at " << speed << " m/s";
            EXPECT_NEAR(r.rep.footsteps.back().distance_m + foot, metres, 1e-6) << metres << " m at " << speed << " m/s";
            double Ld = 0, cd = 0;
            default_step(leg, speed, Ld, cd);
            const double n = static_cast<double>(r.rep.footsteps.size()) - 1;  // steps after the first footprint
            EXPECT_LE(std::abs(r.rep.step_length_m / Ld - 1), 0.5 / (n + 0.5) + 1e-9) << metres << " m at " << speed << " m/s";
            EXPECT_NEAR(r.rep.step_length_m * r.rep.cadence_hz, speed, 1e-9);
        }
    WalkParams w = straight(6.0);
    w.step_length_m = 0.6;
    const WalkRun r = run(rig, w);
    EXPECT_EQ(r.rep.step_length_m, 0.6);
    EXPECT_LT(r.rep.footsteps.back().distance_m + foot, 6.0);
    EXPECT_GT(r.rep.footsteps.back().distance_m + foot, 6.0 - 0.6);
}

TEST(WalkErrors, ImpossiblePathsAreReported) {
    const RigData rig = person();
    WalkParams w = straight();
    w.step_length_m = 1.6;
    auto r = simulate_walk(rig, w, kPpm, 24);
    ASSERT_FALSE(r.is_ok());
    EXPECT_NE(r.error().message.find("longer than the leg"), std::string::npos) << r.error().message;
    EXPECT_EQ(r.error().where, "/walk/step_length");

    WalkParams z;
    z.path = {{200, 1000}, {1500, 1000}, {300, 1010}};  // hairpin
    auto r2 = simulate_walk(rig, z, kPpm, 24);
    ASSERT_FALSE(r2.is_ok());
    EXPECT_NE(r2.error().message.find("turns too sharply"), std::string::npos) << r2.error().message;
    EXPECT_EQ(r2.error().where.rfind("/walk/path/", 0), 0u);

    // A step of 1e-15 m (a typo) asked for ~1e15 footprints and ran out of memory; 1e-300 hung.
    // Under a tenth of the leg is refused, the figures printed as figures, not as 0.00.
    for (const double tiny : {1e-15, 1e-300, 0.05}) {
        WalkParams shuffle = straight();
        shuffle.step_length_m = tiny;
        auto rs = simulate_walk(rig, shuffle, kPpm, 24);
        ASSERT_FALSE(rs.is_ok()) << tiny;
        EXPECT_EQ(rs.error().where, "/walk/step_length");
        EXPECT_NE(rs.error().message.find("step length " + figure(tiny) + " m is too short to walk"), std::string::npos)
            << rs.error().message;
    }
    WalkParams huge = straight();
    huge.step_length_m = 1e300;
    auto rh = simulate_walk(rig, huge, kPpm, 24);
    ASSERT_FALSE(rh.is_ok());
    EXPECT_NE(rh.error().message.find("step length 1e+300 m is longer than the leg"), std::string::npos) << rh.error().message;

    // A path of 3,300 km (a mistyped coordinate) is refused before anything is sampled.
    WalkParams far = straight();
    far.path.back().x = 1e9;
    auto r4 = simulate_walk(rig, far, kPpm, 24);
    ASSERT_FALSE(r4.is_ok());
    EXPECT_EQ(r4.error().where, "/walk/path");
    EXPECT_NE(r4.error().message.find("at most an hour"), std::string::npos) << r4.error().message;

    RigData bad = person();
    bad.bones[6].name = "leg";
    auto r3 = simulate_walk(bad, straight(), kPpm, 24);
    ASSERT_FALSE(r3.is_ok());
    EXPECT_NE(r3.error().message.find("thigh_l"), std::string::npos);
}

TEST(WalkCycle, LoopsSeamlessly) {
    const RigData rig = person();
    WalkParams w = straight();
    w.cycle = true;
    const WalkRun r = run(rig, w);
    ASSERT_TRUE(r.m.periodic);
    EXPECT_NEAR(r.m.period, 2.0 / r.rep.cadence_hz, 1e-9);
    const auto a = nodes_at(rig, r.m, 0.0), b = nodes_at(rig, r.m, r.m.period - 1e-9);
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(glm::length(a[i] - b[i]), 0.0, 0.5) << rig.nodes[i].name;
}

TEST(WalkPerspective, FigureShrinksTowardsTheHorizon) {
    const RigData rig = person();
    WalkParams w;
    w.path = {{300, 1000}, {2000, 800}};
    w.horizon_y_px = 300;
    const WalkRun r = run(rig, w);
    const Pose a = r.m.evaluate(0, rig.bones.size(), rig.nodes.size());
    const Pose b = r.m.evaluate(r.m.period, rig.bones.size(), rig.nodes.size());
    const int hip = node(rig, "hip");
    EXPECT_LT(b.roots[hip].scale, a.roots[hip].scale);
    EXPECT_NEAR(a.roots[hip].scale, 1.0, 0.05);
    expect_no_sliding(rig, r);
}

TEST(WalkJson, ParsesEveryField) {
    const auto j = nlohmann::json::parse(R"({"path": [[0, 1], [2, 3]], "speed": 1.1, "horizon_y": 200, "step_length": 0.6,
        "cadence": 1.9, "cycle": true, "profile": {"type": "steps", "points": [[1, 0.17], [1.3, 0.34]]}})");
    WalkParams w;
    ASSERT_TRUE(parse_walk(j, "x.shot.json", w).is_ok());
    EXPECT_EQ(w.path.size(), 2u);
    EXPECT_EQ(w.speed, 1.1);
    EXPECT_EQ(w.horizon_y_px, 200);
    EXPECT_EQ(w.cadence_hz, 1.9);
    EXPECT_TRUE(w.cycle);
    EXPECT_EQ(w.profile.kind, GroundProfile::Kind::Steps);
    EXPECT_EQ(w.profile.points[1].y, 0.34);
    const auto bad = nlohmann::json::parse(R"({"path": [[0, 1], [2, 3]], "profile": {"type": "ramp", "points": [[1, 0], [0.5, 1]]}})");
    WalkParams w2;
    const Status s = parse_walk(bad, "x.shot.json", w2);
    ASSERT_FALSE(s.is_ok());
    EXPECT_EQ(s.error().where, "/walk/profile/points/1");
}


// The bundled person example (pipeline_examples/person): every walking shot converges, its feet
// stay planted, it follows its path, and on stairs every foot lands on a tread.
#include "dyntex/formats/shot_json.hpp"

TEST(WalkBundled, PersonShotsWalk) {
    for (const char* name : {"person_walk", "person_stairs", "person"}) {
        SCOPED_TRACE(name);
        const std::string file = std::string(DYNTEX_SOURCE_DIR) + "/pipeline_examples/person/" + name + ".shot.json";
        auto shot = load_shot(file);
        ASSERT_TRUE(shot.is_ok()) << shot.error().to_string();
        if (shot->dynamics != Dynamics::Walk) continue;  // person.shot.json before it walks
        WalkReport rep;
        auto m = simulate_walk(shot->rig, shot->walk, shot->pixels_per_metre, shot->fps, &rep);
        ASSERT_TRUE(m.is_ok()) << m.error().to_string();
        EXPECT_LE(rep.max_iterations, 20);
        EXPECT_LT(rep.max_com_error_m, 1e-3);
        EXPECT_GE(rep.footsteps.size(), 4u);
        for (const Footstep& f : rep.footsteps) {
            EXPECT_LT(std::abs(f.com_lateral_m), 0.05);
            EXPECT_LT(std::abs(f.heading_rad - f.path_heading_rad) * 180 / std::numbers::pi, 2.0);
            if (shot->walk.profile.kind == GroundProfile::Kind::Steps) {
                const int toe = node(shot->rig, "toe_l"), ankle = node(shot->rig, "ankle_l");
                const double foot = glm::length(shot->rig.nodes[toe].pos - shot->rig.nodes[ankle].pos) / shot->pixels_per_metre;
                for (const auto& p : shot->walk.profile.points)
                    EXPECT_FALSE(f.distance_m - 0.06 < p.x && f.distance_m + foot > p.x) << "riser at " << p.x;
            }
        }
        expect_no_sliding(shot->rig, WalkRun{*m, rep});
    }
}
