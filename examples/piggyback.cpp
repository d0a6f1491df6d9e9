// examples/piggyback.cpp — Fig. 13c of Ho & Komura 2009: one character carries another on its
// back. Four keyframes are authored in topology space (make_keyframe: only writhes of named
// pairs are given), one character at a time (topocoords::Characters, section 4.1: the other is
// constrained), then interpolated in topology space with both characters moving
// (track_keyframes: the full coordinates of 48 path pairs) and, for comparison, in joint space.
//
//   piggyback                     the table and the RESULT line
//   piggyback --svg PATH          also a picture: one row per motion
//   piggyback --frames PATH       also both motions as CSV "frame,chain,point,x,y,z": PATH with
//                                 its stem suffixed _joint and _topology, each with a sidecar
//   piggyback --quiet             only the RESULT line
//
// The scene (examples/common/piggyback_scene.hpp, shared with a planner comparison): two
// library humanoids in one q (84 coordinates), the carrier's pelvis fixed at (0, 0, 0.95), the
// rider's at (-0.25, 0, 1.20), both facing +x. Moving: the carrier's arms, the rider's arms and
// legs (44 coordinates); trunks, heads, the carrier's legs and the toes are frozen. Paths: each
// arm (shoulder -> hand tip, 0.04 m), the carrier's trunk (pelvis -> neck base) and neck / head
// (neck base -> head top, 0.09 m), the rider's torso (pelvis -> head top, 0.09 m), the
// carrier's legs (hip -> toe tip, 0.06 m), the rider's thighs (hip -> knee) and shins (knee ->
// toe tip, 0.06 m); 48 pairs that can touch (piggy_pair_groups).
//
//   authoring   K1 .. K4 each from the one before (K1 from the rest pose) by make_keyframe: one
//               writhe task per pair (weight 10 on the pairs the keyframe targets, 0 on the
//               others, which stay guarded), a soft pull towards the rest pose (weight 0.005),
//               joint limits, trust region 0.05 rad, each step certified on the forward
//               kinematics; only the keyframe's active character moves (Characters::set_active).
//   topology    track_keyframes rest -> K1 .. K4, both characters moving, 60 steps a segment
//               plus up to 40 settling steps; pair tracking (weight 10) of the 48 pairs with the
//               keyframes' own writhe matrices, a soft pose pull to the keyframe (weight 10 t^2).
//   joint       interpolate_joints between the same keyframes, 60 frames a segment.
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion cannot be certified to keep two capsules apart (48
// pairs); min_distance = the certified minimum clearance of the topology motion; max_keyframe_error
// = the largest |w - w_k| over the 48 pairs at each keyframe's last stepped frame (before the
// segment's snap), bar 0.05 (density and centre errors printed for pairs with |w_k| >= 0.1);
// hold_writhe_min = the smallest |w| of the hold pairs (piggy_holds) over the frames where they
// hold (the carrier's arms - the rider's thighs K2 .. K4, the rider's left arm - the carrier's
// neck K1 .. K4, its right arm - the neck K1 .. K2 and - the chest K3 .. K4); synthesis_ms = the
// topology motion's computation (all steps), median of 5 runs.
//
// Last line: RESULT piggyback keyframes=4 reached=.. max_keyframe_error=.. hold_writhe_min=..
//            contacts=.. min_distance=.. synthesis_ms=.. joint_contacts=.. joint_hold_writhe_min=..
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/piggyback_scene.hpp"
#include "common/sidecar.hpp"
#include "common/timing.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/writhe.hpp"

namespace {

using Coords = topocoords::TopologyCoordinates<double>;
using VecX = Eigen::VectorXd;
namespace ex = topocoords_examples;
using Pairs = ex::PiggyPairs;

/// Pairs with |w| at least this at a keyframe: their density and centre errors are reported.
constexpr double kHeld = 0.1;

std::vector<Coords> pair_coords(const std::vector<Eigen::Matrix3Xd>& P, const Pairs& pairs) {
  std::vector<Coords> c;
  for (const auto& p : pairs)
    c.push_back(
        topocoords::topology_coordinates(topocoords::writhe_matrix(P[p.first], P[p.second])));
  return c;
}

/// The smallest |w| of each hold over the frames [key[from - 1], key[to - 1]] of m (key: the
/// motion's frame of each keyframe), and over all holds.
std::vector<double> hold_minima(const ex::Motion& m, const std::vector<std::size_t>& key) {
  std::vector<double> out;
  for (const ex::PiggyHold& h : ex::piggy_holds()) {
    double lo = 1e9;
    for (std::size_t f = key[static_cast<std::size_t>(h.from - 1)];
         f <= key[static_cast<std::size_t>(h.to - 1)]; ++f)
      lo = std::min(
          lo, std::abs(topocoords::writhe(m.chain(f, h.pair.first), m.chain(f, h.pair.second))));
    out.push_back(lo);
  }
  return out;
}


ex::SidecarInfo sidecar(const ex::Motion& m, const std::string& title) {
  ex::SidecarInfo s = ex::sidecar_for(m, title, ex::piggy_chain_names(), ex::piggy_hold_pairs(),
                                      std::vector<bool>(ex::kPiggyChains, false));
  s.radii = ex::piggy_radii();
  return s;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  ex::PiggyScene scene;
  const Pairs pairs = ex::piggy_pairs();
  const std::vector<double> radii = ex::piggy_radii();
  const std::vector<std::string> names = ex::piggy_chain_names();
  const std::vector<ex::PiggyKeySpec> specs = ex::piggy_key_specs();

  // ---- authoring: four keyframes, one character at a time ----
  const auto t_author = std::chrono::steady_clock::now();
  const ex::PiggyKeys keys = ex::piggy_keyframes(scene);
  const double authoring_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_author)
          .count();

  // ---- joint-space motion ----
  ex::Motion joint;
  const int segment_frames = 60;
  joint.add_frame(scene.points(keys.q[0]));
  for (std::size_t k = 0; k + 1 < keys.q.size(); ++k)
    for (int f = 1; f <= segment_frames; ++f)
      joint.add_frame(scene.points(topocoords::interpolate_joints(
          keys.q[k], keys.q[k + 1], static_cast<double>(f) / segment_frames)));
  std::vector<std::size_t> joint_key;
  for (std::size_t k = 1; k < keys.q.size(); ++k)
    joint_key.push_back(k * static_cast<std::size_t>(segment_frames));

  // ---- topology-space motion, timed: median of 5 runs ----
  ex::PiggyTopology run;
  const double synthesis_ms =
      ex::median_wall_ms(5, [&](int) { run = ex::piggy_topology(scene, keys.q); });
  const ex::Motion& topo = run.motion;

  // ---- measurements ----
  const int contacts = topo.count_contacts(pairs, radii);
  const int joint_contacts = joint.count_contacts(pairs, radii);
  const double min_distance = topo.min_swept_clearance(pairs, radii);
  const double joint_min = joint.min_swept_clearance(pairs, radii);
  double max_keyframe_error = 0, max_density_error = 0, max_center_error = 0;
  std::size_t worst_pair = 0, worst_key = 0;
  std::vector<std::vector<Coords>> want, got;
  for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
    want.push_back(pair_coords(scene.points(keys.q[k + 1]), pairs));
    got.push_back(pair_coords(scene.points(run.last_stepped[k]), pairs));
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const double e = std::abs(got[k][p].writhe - want[k][p].writhe);
      if (e > max_keyframe_error) max_keyframe_error = e, worst_pair = p, worst_key = k;
      if (std::abs(want[k][p].writhe) < kHeld) continue;  // no axis: density and centre say nothing
      max_density_error =
          std::max(max_density_error,
                   std::abs(topocoords::density_difference(got[k][p].density, want[k][p].density)));
      max_center_error =
          std::max(max_center_error, (got[k][p].center - want[k][p].center).cwiseAbs().maxCoeff());
    }
  }
  const std::vector<double> holds = hold_minima(topo, run.key_frame),
                            joint_holds = hold_minima(joint, joint_key);
  const double hold_writhe_min = *std::min_element(holds.begin(), holds.end());
  const double joint_hold_min = *std::min_element(joint_holds.begin(), joint_holds.end());

  if (!opt.quiet) {
    std::printf(
        "piggyback: Fig. 13c of Ho & Komura 2009 (two humanoids, 84 coordinates, 44 moving; the "
        "rider's "
        "pelvis fixed 0.25 m behind and 0.25 m above the carrier's; 13 paths, 48 pairs)\n\n");
    std::printf(
        "keyframe                                       moved    target w                          "
        "authored: status  frames  reached w\n");
    for (std::size_t k = 0; k < specs.size(); ++k) {
      std::string tw, rw;
      for (std::size_t t = 0; t < specs[k].targets.size(); ++t) {
        const auto& target = specs[k].targets[t];
        char one[96];
        std::snprintf(one, sizeof one, "%s%s/%s %+.2f", t ? ", " : "",
                      names[target.first.first].c_str() + (target.first.first < 6 ? 8 : 6),
                      names[target.first.second].c_str() + (target.first.second < 6 ? 8 : 6),
                      target.second);
        tw += one;
        std::snprintf(one, sizeof one, "%s%+.3f", t ? " " : "", keys.authored[k].reached[t].writhe);
        rw += one;
      }
      std::printf("K%zu %-44s %-7s  %s\n   %-44s %-7s  %-33s %-16s %6d  %s\n", k + 1, specs[k].name,
                  specs[k].active == 0 ? "carrier" : "rider", tw.c_str(), "", "", "",
                  topocoords::to_string(keys.authored[k].status), keys.authored[k].frames,
                  rw.c_str());
    }
    std::printf(
        "\nat each keyframe's last stepped frame of the topology motion (held pairs, |w_k| >= "
        "%.1f):\n",
        kHeld);
    for (std::size_t k = 0; k < got.size(); ++k)
      for (std::size_t p = 0; p < pairs.size(); ++p) {
        if (std::abs(want[k][p].writhe) < kHeld) continue;
        std::printf("  K%zu %-17s / %-17s  w %+.3f (target %+.3f)  d err %.3f rad  c err %.2f\n",
                    k + 1, names[pairs[p].first].c_str(), names[pairs[p].second].c_str(),
                    got[k][p].writhe, want[k][p].writhe,
                    std::abs(topocoords::density_difference(got[k][p].density, want[k][p].density)),
                    (got[k][p].center - want[k][p].center).cwiseAbs().maxCoeff());
      }
    std::printf("\ncontacts (swept, frame pairs)     pairs   joint space   topology space\n");
    for (const auto& g : ex::piggy_pair_groups())
      std::printf("  %-33s %3zu   %11d   %14d\n", g.first.c_str(), g.second.size(),
                  joint.count_contacts(g.second, radii), topo.count_contacts(g.second, radii));
    std::printf("  %-33s %3zu   %11d   %14d\n", "all", pairs.size(), joint_contacts, contacts);
    std::printf("  min clearance (swept)                   %+.4f m      %+.4f m\n", joint_min,
                min_distance);
    std::printf(
        "  frames                                  %6zu          %6zu   (%d steps not Solved, %d "
        "backtracks)\n",
        joint.frames(), topo.frames(), run.not_solved, run.backtracks);
    std::printf("  joint space: contacts between frames %s (keyframes at 60, 120, 180, 240)\n",
                joint.contact_runs(pairs, radii).c_str());
    for (const auto& p : pairs) {
      const int n = joint.count_contacts(p.first, p.second, radii[p.first] + radii[p.second]);
      if (n > 0)
        std::printf("    %-17s / %-17s %3d  frames %s\n", names[p.first].c_str(),
                    names[p.second].c_str(), n, joint.contact_runs({p}, radii).c_str());
    }
    std::printf(
        "\nholds: smallest |w| over the frames where they hold   joint space   topology space\n");
    const std::vector<ex::PiggyHold> hl = ex::piggy_holds();
    for (std::size_t h = 0; h < hl.size(); ++h)
      std::printf("  %-17s / %-17s K%d..K%d      %.3f          %.3f\n",
                  names[hl[h].pair.first].c_str(), names[hl[h].pair.second].c_str(), hl[h].from,
                  hl[h].to, joint_holds[h], holds[h]);
    for (std::size_t k = 0; k < run.segments.size(); ++k)
      std::printf(
          "  segment %zu: %d steps (%d settling), gap to the keyframe before its snap %.1e rad\n",
          k + 1, run.segments[k].frames, run.segments[k].settle_frames,
          run.segments[k].max_pose_gap);
    std::printf(
        "keyframe errors (bar: writhe 0.05): writhe %.4f (K%zu %s / %s), density %.4f rad, centre "
        "%.3f "
        "segments; synthesis %.1f ms (median of 5); authoring the four keyframes %.1f ms (one "
        "run)\n",
        max_keyframe_error, worst_key + 1, names[pairs[worst_pair].first].c_str(),
        names[pairs[worst_pair].second].c_str(), max_density_error, max_center_error, synthesis_ms,
        authoring_ms);
  }
  if (!opt.frames_path.empty()) {
    const std::string jp = ex::frames_path_with_suffix(opt.frames_path, "_joint");
    const std::string tp = ex::frames_path_with_suffix(opt.frames_path, "_topology");
    if (!ex::write_motion(jp, joint, sidecar(joint, "piggyback: joint-space interpolation")) ||
        !ex::write_motion(tp, topo, sidecar(topo, "piggyback: topology-space interpolation")))
      return 1;
    if (!opt.quiet) std::printf("wrote %s, %s (and their .json)\n", jp.c_str(), tp.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title =
        "Piggyback: two characters authored one at a time in topology space (Ho & Komura 2009, "
        "Fig. 13c)";
    char sub[240];
    std::snprintf(
        sub, sizeof sub,
        "rest -> rider's arms round the neck -> carrier's arms round the thighs -> rider's "
        "right arm to the chest -> carrier's hands under the knees. Joint space: %d contacts; "
        "topology space: %d.",
        joint_contacts, contacts);
    so.subtitle = sub;
    auto key_frames = [](const std::vector<std::size_t>& ends) {
      std::vector<std::size_t> f = {0};
      std::size_t prev = 0;
      for (std::size_t e : ends) {
        f.push_back((prev + e) / 2);
        f.push_back(e);
        prev = e;
      }
      return f;
    };
    so.row_frames = {key_frames(joint_key), key_frames(run.key_frame)};
    so.row_titles = {"joint-space linear interpolation of the keyframes",
                     "topology-space interpolation (eq. 9 steps, both characters moving)"};
    // one colour per body part of each character (the legend names each colour once)
    so.chain_names = {"carrier arms",
                      "",
                      "carrier trunk, neck",
                      "",
                      "carrier legs",
                      "",
                      "rider arms",
                      "",
                      "rider torso",
                      "rider legs",
                      "",
                      "",
                      ""};
    so.colours = {0, 0, 5, 5, 8, 8, 1, 1, 4, 3, 3, 3, 3};
    so.view = ex::view_from(20, -75);  // from the right side and a little in front, above
    so.panel = 190;
    so.trail = 2;  // 13 chains, 18 panels: fewer trails keep the picture light
    if (!ex::svg_motions({&joint, &topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  // the claims: every keyframe reached and met, no contact, every hold wrapped where it holds
  // (|w| >= 0.1), and the joint-space comparison not contact-free
  const bool ok = keys.reached == 4 && contacts == 0 && joint_contacts > 0 &&
                  max_keyframe_error <= 0.05 && hold_writhe_min >= kHeld;
  std::printf(
      "RESULT piggyback keyframes=4 reached=%d max_keyframe_error=%.4f hold_writhe_min=%.3f "
      "contacts=%d "
      "min_distance=%.4f synthesis_ms=%.1f joint_contacts=%d joint_hold_writhe_min=%.3f\n",
      keys.reached, max_keyframe_error, hold_writhe_min, contacts, min_distance, synthesis_ms,
      joint_contacts, joint_hold_min);
  return ok ? 0 : 1;
}
