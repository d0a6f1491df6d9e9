// examples/full_nelson.cpp — Fig. 12 and 13b of Ho & Komura 2009: wrestling holds against a
// captured partner. The defender moves by captured motion (the shipped CMU excerpt, a boxer's
// punches, examples/data/); the attacker, behind it, re-holds through five holds authored in
// topology space and follows the defender by tracking the holds' topology coordinates.
//
//   full_nelson                 the table and the RESULT line
//   full_nelson --svg PATH      also a picture of the motion
//   full_nelson --frames PATH   also the motion as CSV "frame,chain,point,x,y,z" with a sidecar
// The clip is read from examples/data/ (TOPOCOORDS_EXAMPLES_DATA_DIR, set by
// examples/CMakeLists.txt).
//   full_nelson --quiet         only the RESULT line
//
// The scene (examples/common/full_nelson_scene.hpp, shared with bench_step's full_nelson row; the
// authoring and the topology motion are its full_nelson_keyframes and full_nelson_topology):
// the attacker is the library's humanoid (its arms move: 16 coordinates; trunk and legs frozen),
// the defender the clip scaled to 0.85, 0.32 m in front; paths attacker left arm, right arm,
// torso, defender head top – left hand, head top – right hand, torso (section 4.1's paths).
//
//   authoring   keyframe k (k = 1..5) against the defender's pose at clip frame 35 k, from the
//               rest pose (standing behind, arms down: clear of the defender at every frame), by
//               make_keyframe with writhe targets of the attacker-arm / defender-path pairs
//               (writhe tasks, weight 10 on the targeted ones, 0 on the others, which stay
//               guarded), guards on every other pair that can touch, a soft pull to the rest pose
//               (0.005), joint limits, trust region 0.05 rad, certified on the forward kinematics.
//   topology    rest -> K1 .. K5, 140 steps a segment, 4 per clip frame (the defender linear
//               between its frames); before each step the defender's points are set one clip
//               frame ahead (where it is about to be); the six arm / defender-path pairs' writhes
//               go linearly from keyframe to keyframe (writhe tasks, weight 10: the twist is held,
//               where along the arms it sits is free, so an arm can slide out of the way of a limb
//               the defender moves into it), a soft pose pull to the segment's keyframe
//               (10 t^2), every other pair guarded; guard margin 0.04 m with
//               GuardSettings::recover = 1 (the defender moves in on its own: the attacker steps
//               back out, docs/step.md "Partners that move on their own"); each step certified on
//               the forward kinematics. No snap: each segment starts where the last one ended.
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion (both characters' points moving linearly between
// frames) cannot be certified to keep two capsules apart, over the 10 pairs of
// full_nelson_pairs(); min_distance = the certified minimum clearance; max_keyframe_error = the
// largest |w - w_k| of the six tracked pairs at each keyframe's frame (bar 0.05);
// hold_writhe_min = the smallest |w| of a hold pair over the frames of the segments that begin
// and end holding it (a target of |w| >= 0.3 at both keyframes); synthesis_ms = the whole
// topology motion (all steps), median of 5 runs.
//
// Last line: RESULT full_nelson keyframes=5 reached=.. max_keyframe_error=.. hold_writhe_min=..
//            contacts=.. min_distance=.. synthesis_ms=.. partner=captured
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/full_nelson_scene.hpp"
#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "common/timing.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Coords = topocoords::TopologyCoordinates<double>;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;
namespace ex = topocoords_examples;
using Pairs = std::vector<std::pair<std::size_t, std::size_t>>;

const Pairs kTracked = ex::full_nelson_tracked();
const char* const kTrackedNames[] = {"AL-DL", "AL-DR", "AR-DL", "AR-DR", "AL-DT", "AR-DT"};
constexpr int kSegmentFrames = ex::kNelsonSegmentFrames;  // clip frames between keyframes
constexpr int kSubsteps = ex::kNelsonSubsteps;            // steps per clip frame
constexpr double kHoldTarget = 0.3;                       // a target at least this large is a hold
const std::vector<ex::NelsonHold> kHolds = ex::full_nelson_holds();

std::vector<Coords> tracked_coords(const std::vector<P3>& P) {
  return ex::full_nelson_tracked_coords(P);
}

std::string fmt(const Coords& c) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%+6.3f %+6.3f (%+5.2f,%+5.2f)", c.writhe, c.density, c.center(0),
                c.center(1));
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  ex::FullNelsonPartner partner;
  std::string error;
  if (!partner.load(std::string(TOPOCOORDS_EXAMPLES_DATA_DIR) + "/cmu_002_05_excerpt.bvh", error)) {
    std::fprintf(stderr, "full_nelson: %s\n", error.c_str());
    return 1;
  }
  const Eigen::Index needed = static_cast<Eigen::Index>(kHolds.size()) * kSegmentFrames + 1;
  if (partner.frames() < needed) {
    std::fprintf(stderr, "full_nelson: the clip has %ld frames, %ld needed\n",
                 static_cast<long>(partner.frames()), static_cast<long>(needed));
    return 1;
  }
  ex::FullNelsonBody body(partner.chains(0));
  const Pairs pairs = ex::full_nelson_pairs();
  const std::vector<double> radii = ex::full_nelson_radii();

  // ---- authoring: keyframe k against the defender at clip frame 35 k ----
  const ex::NelsonPartnerAt captured = [&partner](double t) { return partner.chains_at(t); };
  const ex::NelsonKeys nelson_keys = ex::full_nelson_keyframes(body, captured, kHolds);
  const std::vector<VecX>& keys = nelson_keys.q;
  const std::vector<topocoords::KeyframeResult<double>>& authored = nelson_keys.authored;
  const int reached = nelson_keys.reached;

  // ---- topology-space motion against the captured defender, timed: median of 5 runs ----
  ex::NelsonTopology run;
  const double synthesis_ms =
      ex::median_wall_ms(5, [&](int) { run = ex::full_nelson_topology(body, captured, keys); });
  const ex::Motion& topo = run.motion;

  // ---- measurements ----
  const int contacts = topo.count_contacts(pairs, radii);
  const double min_distance = topo.min_swept_clearance(pairs, radii);
  double max_keyframe_error = 0, max_density_error = 0, max_center_error = 0;
  std::vector<std::vector<Coords>> at_key, want_key;
  for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
    body.set_partner(partner.chains(static_cast<Eigen::Index>(k + 1) * kSegmentFrames));
    want_key.push_back(tracked_coords(body.points(keys[k + 1])));
    at_key.push_back(tracked_coords(body.points(run.last_stepped[k])));
    for (std::size_t p = 0; p < kTracked.size(); ++p) {
      max_keyframe_error =
          std::max(max_keyframe_error, std::abs(at_key[k][p].writhe - want_key[k][p].writhe));
      if (std::abs(want_key[k][p].writhe) < 0.1)
        continue;  // no twist axis: density and centre say nothing
      max_density_error = std::max(
          max_density_error,
          std::abs(topocoords::density_difference(at_key[k][p].density, want_key[k][p].density)));
      max_center_error = std::max(
          max_center_error, (at_key[k][p].center - want_key[k][p].center).cwiseAbs().maxCoeff());
    }
  }
  // hold_writhe_min: over the segments whose two keyframes both hold the pair
  const auto target_of = [](std::size_t key, std::size_t pair) {  // key 0 = rest: no target
    if (key == 0) return 0.0;
    for (const auto& t : kHolds[key - 1].targets)
      if (t.first == pair) return t.second;
    return 0.0;
  };
  double hold_writhe_min = std::numeric_limits<double>::infinity();
  for (std::size_t f = 1; f < topo.frames(); ++f) {
    const auto seg = std::min<std::size_t>(
        static_cast<std::size_t>(std::max(0.0, std::ceil(run.clip_time[f]) - 1) / kSegmentFrames),
        kHolds.size() - 1);
    for (std::size_t p = 0; p < kTracked.size(); ++p) {
      if (std::abs(target_of(seg, p)) < kHoldTarget ||
          std::abs(target_of(seg + 1, p)) < kHoldTarget)
        continue;
      const double w =
          topocoords::writhe(topo.chain(f, kTracked[p].first), topo.chain(f, kTracked[p].second));
      hold_writhe_min = std::min(hold_writhe_min, std::abs(w));
    }
  }

  if (!opt.quiet) {
    std::printf(
        "full_nelson: Fig. 12, 13b of Ho & Komura 2009 (attacker: the humanoid, arms moving; "
        "defender: "
        "captured, CMU subject 2 trial 5, %ld frames at 30 fps, scaled 0.85; capsules %.2f / %.2f "
        "m)\n\n",
        static_cast<long>(partner.frames()), ex::kNelsonArmRadius, ex::kNelsonTorsoRadius);
    std::printf(
        "keyframe                        clip frame  targets                    status     frames  "
        "w AL-DL  w AL-DR  w AR-DL  w AR-DR  w AL-DT  w AR-DT\n");
    for (std::size_t k = 0; k <= authored.size(); ++k) {
      body.set_partner(partner.chains(static_cast<Eigen::Index>(k) * kSegmentFrames));
      const auto c = tracked_coords(body.points(keys[k]));
      std::string tw;
      if (k > 0)
        for (const auto& t : kHolds[k - 1].targets) {
          char one[32];
          std::snprintf(one, sizeof one, "%s %+.2f  ", kTrackedNames[t.first], t.second);
          tw += one;
        }
      std::printf(
          "%zu %-30s %5zu     %-26s %-10s %6s  %+6.3f   %+6.3f   %+6.3f   %+6.3f   %+6.3f   "
          "%+6.3f\n",
          k, k == 0 ? "rest (arms down, behind)" : kHolds[k - 1].name,
          k * static_cast<std::size_t>(kSegmentFrames), tw.c_str(),
          k == 0 ? "" : topocoords::to_string(authored[k - 1].status),
          k == 0 ? "" : std::to_string(authored[k - 1].frames).c_str(), c[0].writhe, c[1].writhe,
          c[2].writhe, c[3].writhe, c[4].writhe, c[5].writhe);
    }
    std::printf(
        "\nat each keyframe's last stepped frame of the topology motion (w d c; target = the "
        "keyframe's):\n");
    for (std::size_t k = 0; k < at_key.size(); ++k)
      for (std::size_t p = 0; p < kTracked.size(); ++p)
        if (std::abs(want_key[k][p].writhe) >= 0.1)
          std::printf("  K%zu %s  %s   target %s\n", k + 1, kTrackedNames[p],
                      fmt(at_key[k][p]).c_str(), fmt(want_key[k][p]).c_str());
    const Pairs attacker(pairs.begin(), pairs.begin() + 3), across(pairs.begin() + 3, pairs.end());
    std::printf(
        "\n%zu frames (%zu steps, %d per clip frame); contacts: attacker with itself %d, "
        "with the defender %d; min clearance %+.4f m; %d steps not Solved, %d backtracks\n",
        topo.frames(), topo.frames() - 1, kSubsteps, topo.count_contacts(attacker, radii),
        topo.count_contacts(across, radii), min_distance, run.not_solved, run.backtracks);
    for (std::size_t k = 0; k < run.segments.size(); ++k)
      std::printf("  segment %zu: %d steps, |q - q_k|_inf at its end %.1e rad\n", k + 1,
                  run.segments[k].frames, run.segments[k].max_pose_gap);
    std::printf(
        "keyframe errors (bars: writhe 0.05): writhe %.4f; of the held pairs (|w_k| >= 0.1): "
        "density %.4f rad, "
        "centre %.3f segments; hold writhe >= %.3f; synthesis %.1f ms (median of 5)\n",
        max_keyframe_error, max_density_error, max_center_error, hold_writhe_min, synthesis_ms);
  }
  if (!opt.frames_path.empty()) {
    ex::SidecarInfo info =
        ex::sidecar_for(topo, "full_nelson: topology-space holds against a captured defender",
                        body.names, kTracked, std::vector<bool>(6, false));
    info.radii = radii;
    if (!ex::write_motion(opt.frames_path, topo, info)) return 1;
    if (!opt.quiet) std::printf("wrote %s (and its .json)\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title =
        "Full Nelson: holds authored in topology space, kept against a captured defender (Ho & "
        "Komura 2009, Fig. 12, 13b)";
    char sub[200];
    std::snprintf(
        sub, sizeof sub,
        "rest -> left hook -> both hooks -> left lets go -> both deeper -> the right lets go; the "
        "defender punches (CMU 02_05). %d swept contacts.",
        contacts);
    so.subtitle = sub;
    std::vector<std::size_t> shown = {0};
    std::size_t at = 0;
    for (const auto& sgm : run.segments) {
      at += static_cast<std::size_t>(sgm.frames);
      shown.push_back(at);
    }
    so.row_frames = {shown};
    so.row_titles = {
        "from behind and above the attacker: rest, then each segment's last frame (the defender as "
        "captured then)"};
    so.chain_names = body.names;
    so.view = ex::view_from(35, -150);
    if (!ex::svg_motions({&topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = reached == 5 && contacts == 0 && max_keyframe_error <= 0.05;
  std::printf(
      "RESULT full_nelson keyframes=5 reached=%d max_keyframe_error=%.4f hold_writhe_min=%.3f "
      "contacts=%d "
      "min_distance=%.4f synthesis_ms=%.1f partner=captured\n",
      reached, max_keyframe_error, hold_writhe_min, contacts, min_distance, synthesis_ms);
  return ok ? 0 : 1;
}
