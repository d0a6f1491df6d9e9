// examples/chair.cpp — Fig. 14 (left) and 15 of Ho & Komura 2009: a character holding a chair
// and re-holding it. The chair is 18 pipes (constant chains); five keyframes of the arms are
// authored in topology space by changing the writhes of arm–pipe pairs (make_keyframe), then
// interpolated in topology space (track_keyframes: the full coordinates of every arm–pipe,
// arm–arm and arm–torso pair) and, for comparison, in joint space.
//
//   chair                     the table and the RESULT line
//   chair --svg PATH          also a picture: one row per motion
//   chair --frames PATH       also both motions as CSV "frame,chain,point,x,y,z": PATH with its
//                             stem suffixed _joint and _topology, each with a sidecar
//   chair --quiet             only the RESULT line
//
// The scene (examples/common/chair_scene.hpp, shared with bench_step's chair row): the
// library's humanoid (42 coordinates, pelvis fixed, trunk and legs frozen by step limits: the
// arms move, 16 coordinates), paths left arm, right arm (shoulder -> hand tip, capsules 0.04 m)
// and torso (pelvis -> head top, 0.09 m); the chair held in front of the body at hip height,
// its back towards the character, pipes of radius 0.015 m as objects of the same Paths.
//
//   authoring   keyframe k from keyframe k - 1 (the first from the rest pose) by make_keyframe:
//               one writhe task per arm–pipe pair (weight 10 on the pairs a keyframe targets,
//               0 on the others, which stay guarded), guards arm–arm and arm–torso, a soft pull
//               towards the rest pose (weight 0.005), joint limits, trust region 0.05 rad, each
//               step certified on the forward kinematics.
//   topology    track_keyframes rest -> K1 .. K5, 60 steps a segment plus up to 40 settling
//               steps; pair tracking (weight 10) of all 39 pairs with the keyframes' own writhe
//               matrices, a soft pose pull towards the segment's keyframe (weight 10 t^2).
//   joint       interpolate_joints between the same keyframes, 60 frames a segment.
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion cannot be certified to keep two capsules apart, over
// the 39 pairs; min_distance = the certified minimum clearance (surface to surface) over the
// topology motion; max_keyframe_error = the largest |w - w_k| over the 39 pairs at each
// keyframe's last stepped frame (before the segment's snap), bar 0.05 (density and centre
// errors are printed); synthesis_ms = the topology motion's computation, median of 5 runs.
//
// Last line: RESULT chair keyframes=5 reached=.. max_keyframe_error=.. contacts=..
//            joint_contacts=.. min_distance=.. synthesis_ms=.. pipes=18
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/chair_motion.hpp"
#include "common/chair_scene.hpp"
#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "common/timing.hpp"
#include "topocoords/coordinates.hpp"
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

/// Pairs with |w| at least this at a keyframe count as held: their density and centre errors
/// are reported (a pair with w near 0 has no twist axis, its density is arbitrary).
constexpr double kHeld = 0.1;

ex::SidecarInfo sidecar(const ex::Motion& m, const std::string& title, const ex::ChairBody& body, const Pairs& pairs) {
  ex::SidecarInfo s = ex::sidecar_for(m, title, body.names, pairs, std::vector<bool>(body.path.size(), false));
  s.radii = ex::chair_radii(body.num_pipes());
  return s;
}


}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  ex::ChairBody body(ex::make_chair());
  const std::size_t pipes = body.num_pipes();
  const Pairs pairs = ex::chair_pairs(pipes);
  const std::vector<double> radii = ex::chair_radii(pipes);

  // ---- authoring: five keyframes, each from the one before, from arm–pipe writhe targets ----
  const ex::ChairKeyframes authoring = ex::author_chair_keyframes(body);
  const std::vector<VecX>& keys = authoring.q;
  const std::vector<topocoords::KeyframeResult<double>>& authored = authoring.authored;
  const int reached = authoring.reached;

  // ---- joint-space motion ----
  ex::Motion joint;
  const int segment_frames = 60;
  joint.add_frame(body.points(keys[0]));
  for (std::size_t k = 0; k + 1 < keys.size(); ++k)
    for (int f = 1; f <= segment_frames; ++f)
      joint.add_frame(body.points(topocoords::interpolate_joints(keys[k], keys[k + 1], static_cast<double>(f) / segment_frames)));

  // ---- topology-space motion, timed: median of 5 runs ----
  ex::ChairTopologyRun run;
  const double synthesis_ms =
      ex::median_wall_ms(5, [&](int) { run = ex::run_chair_topology(body, keys, pairs); });
  const ex::Motion& topo = run.motion;

  // ---- measurements ----
  const Pairs body_pairs(pairs.begin(), pairs.begin() + 3), pipe_pairs(pairs.begin() + 3, pairs.end());
  const int contacts = topo.count_contacts(pairs, radii);
  const int joint_contacts = joint.count_contacts(pairs, radii);
  const double min_distance = topo.min_swept_clearance(pairs, radii);
  const double joint_min = joint.min_swept_clearance(pairs, radii);
  double max_keyframe_error = 0, max_density_error = 0, max_center_error = 0;
  std::size_t worst_pair = 0;
  for (std::size_t k = 0; k < run.last_stepped.size(); ++k) {
    const auto want = ex::chair_pair_coords(body.points(keys[k + 1]), pairs);
    const auto got = ex::chair_pair_coords(body.points(run.last_stepped[k]), pairs);
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const double e = std::abs(got[p].writhe - want[p].writhe);
      if (e > max_keyframe_error) max_keyframe_error = e, worst_pair = p;
      if (std::abs(want[p].writhe) < kHeld) continue;  // no axis: density and centre say nothing
      max_density_error = std::max(max_density_error, std::abs(topocoords::density_difference(got[p].density, want[p].density)));
      max_center_error = std::max(max_center_error, (got[p].center - want[p].center).cwiseAbs().maxCoeff());
    }
  }

  if (!opt.quiet) {
    std::printf("chair: Fig. 14 (left), 15 of Ho & Komura 2009 (the humanoid, 42 DOF, arms moving; a chair of %zu "
                "pipes; capsules r = %.2f (arms), %.2f (torso), %.3f (pipes) m)\n\n",
                pipes, ex::kChairArmRadius, ex::kChairTorsoRadius, ex::kChairPipeRadius);
    std::printf("keyframe                           targets (arm / pipe: w)                        status   frames  "
                "reached        largest |w| of each arm with a pipe\n");
    for (std::size_t k = 0; k <= authored.size(); ++k) {
      const auto P = body.points(keys[k]);
      std::string tw, st = "", fr = "";
      if (k > 0) {
        for (const auto& target : ex::kChairHolds[k - 1].targets) {
          char one[64];
          std::snprintf(one, sizeof one, "%s/%s %+.2f  ", target.first.first == 0 ? "L" : "R",
                        body.names[3 + static_cast<std::size_t>(target.first.second)].c_str(), target.second);
          tw += one;
        }
        st = topocoords::to_string(authored[k - 1].status);
        fr = std::to_string(authored[k - 1].frames);
      }
      // what the targets reached, then each arm's largest |w| with any pipe
      std::string got;
      if (k > 0)
        for (std::size_t i = 0; i < authored[k - 1].reached.size(); ++i) {
          char one[16];
          std::snprintf(one, sizeof one, "%+.3f ", authored[k - 1].reached[i].writhe);
          got += one;
        }
      std::string largest;
      for (std::size_t arm = 0; arm < 2; ++arm) {
        std::size_t best = 0;
        double bw = 0;
        for (std::size_t i = 0; i < pipes; ++i) {
          const double w = topocoords::writhe(P[arm], P[3 + i]);
          if (std::abs(w) > std::abs(bw)) bw = w, best = i;
        }
        char one[64];
        std::snprintf(one, sizeof one, "%s %s %+.3f  ", arm == 0 ? "L" : "R", body.names[3 + best].c_str(), bw);
        largest += one;
      }
      std::printf("%zu %-34s %-46s %-8s %6s  %-14s %s\n", k, k == 0 ? "rest (arms down)" : ex::kChairHolds[k - 1].name, tw.c_str(),
                  st.c_str(), fr.c_str(), got.c_str(), largest.c_str());
    }
    std::printf("\n                 frames  contacts (body, arm-pipe)  min clearance (swept)\n");
    std::printf("joint space     %6zu  %4d %4d                  %+.4f m\n", joint.frames(),
                joint.count_contacts(body_pairs, radii), joint.count_contacts(pipe_pairs, radii), joint_min);
    std::printf("topology space  %6zu  %4d %4d                  %+.4f m   (%d steps not Solved, %d backtracks)\n",
                topo.frames(), topo.count_contacts(body_pairs, radii), topo.count_contacts(pipe_pairs, radii),
                min_distance, run.not_solved, run.backtracks);
    std::printf("  joint space: contacts between frames %s (keyframes at 60, 120, ..., 300)\n",
                joint.contact_runs(pairs, radii).c_str());
    for (std::size_t k = 0; k < run.segments.size(); ++k)
      std::printf("  segment %zu: %d steps (%d settling), gap to the keyframe before its snap %.1e rad\n", k + 1,
                  run.segments[k].frames, run.segments[k].settle_frames, run.segments[k].max_pose_gap);
    std::printf("keyframe errors over the %zu pairs (bars: writhe 0.05): writhe %.4f (%s / %s); of the held pairs "
                "(|w_k| >= %.1f): density %.4f rad, centre %.3f segments; synthesis %.1f ms (median of 5)\n",
                pairs.size(), max_keyframe_error, body.names[pairs[worst_pair].first].c_str(),
                body.names[pairs[worst_pair].second].c_str(), kHeld, max_density_error, max_center_error, synthesis_ms);
  }
  if (!opt.frames_path.empty()) {
    const std::string jp = ex::frames_path_with_suffix(opt.frames_path, "_joint");
    const std::string tp = ex::frames_path_with_suffix(opt.frames_path, "_topology");
    if (!ex::write_motion(jp, joint, sidecar(joint, "chair: joint-space interpolation", body, pairs)) ||
        !ex::write_motion(tp, topo, sidecar(topo, "chair: topology-space interpolation", body, pairs)))
      return 1;
    if (!opt.quiet) std::printf("wrote %s, %s (and their .json)\n", jp.c_str(), tp.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "Chair: re-holding a chair of 18 pipes, keyframes authored in topology space (Ho & Komura 2009, Fig. 14, 15)";
    char sub[200];
    std::snprintf(sub, sizeof sub, "rest -> top rail -> left upright -> right upright -> middle rail (left, right). "
                  "Joint space: %d contacts; topology space: %d.", joint_contacts, contacts);
    so.subtitle = sub;
    // Frame 0, in each segment the joint motion's deepest contact (the middle if it has none)
    // and the topology motion's frame at the same fraction of its segment, and the last frame.
    std::vector<std::size_t> joint_keys = {0}, topo_keys = {0};
    std::size_t topo_start = 0;
    for (std::size_t k = 0; k < run.segments.size(); ++k) {
      const std::size_t j0 = k * static_cast<std::size_t>(segment_frames);
      std::size_t pick = j0 + static_cast<std::size_t>(segment_frames) / 2;
      double deepest = 1e300;
      for (const auto& p : pairs)
        for (const auto& e : joint.contact_events(p.first, p.second, radii[p.first] + radii[p.second]))
          if (e.frame >= j0 && e.frame < j0 + static_cast<std::size_t>(segment_frames) && e.distance < deepest)
            deepest = e.distance, pick = e.frame;
      joint_keys.push_back(pick);
      const double frac = static_cast<double>(pick - j0) / segment_frames;
      topo_keys.push_back(topo_start + static_cast<std::size_t>(std::lround(frac * run.segments[k].frames)));
      topo_start += static_cast<std::size_t>(run.segments[k].frames) + 1;  // the steps and the snap
    }
    joint_keys.push_back(joint.frames() - 1);
    topo_keys.push_back(topo.frames() - 1);
    so.row_frames = {joint_keys, topo_keys};
    so.row_titles = {"joint-space linear interpolation: in each segment its deepest contact (arm through pipe)",
                     "topology-space interpolation (eq. 9 steps), the same fraction of each segment: around the pipes"};
    so.chain_names = body.names;
    so.chain_names[3] = "chair (18 pipes)";
    so.colours = {0, 1, 2};
    so.colours.resize(body.path.size(), 8);
    so.view = ex::view_from(20, -55);  // from the front right, a little above
    if (!ex::svg_motions({&joint, &topo}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = reached == 5 && contacts == 0 && joint_contacts > 0 && max_keyframe_error <= 0.05;
  std::printf("RESULT chair keyframes=5 reached=%d max_keyframe_error=%.4f contacts=%d joint_contacts=%d "
              "min_distance=%.4f synthesis_ms=%.1f pipes=%zu\n",
              reached, max_keyframe_error, contacts, joint_contacts, min_distance, synthesis_ms, pipes);
  return ok ? 0 : 1;
}
