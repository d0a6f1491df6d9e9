// examples/shirt.cpp — Fig. 2d and Fig. 14 (right) of Ho & Komura 2009: a character putting on
// a shirt. Six rings inside and at the fringe of a shirt that moves (the armholes and cuffs of
// the sleeves, the hem and the collar); both arms and the head pass through their rings, one
// LoopSequence (eq. (10), topocoords/loops.hpp) per limb, the three running together in one
// step. The scene (body, paths, the shirt's scripted motion, the step and its guards) is
// examples/common/shirt_scene.hpp, shared with bench/bench_step.cpp (BM_Step_shirt).
//
//   shirt                     the table and the RESULT line
//   shirt --svg PATH          also a picture: snapshots of the shirt coming on
//   shirt --frames PATH       also the motion as CSV "frame,chain,point,x,y,z" and its sidecar
//   shirt --quiet             only the RESULT line
//
// Measured from the recorded frames (examples/common/motion.hpp), never from the step's report:
// contacts = frame pairs whose swept motion (every point, ring points included, moving linearly
// between frames) cannot be certified to keep two capsules apart, over the 18 limb-ring pairs
// and the 3 limb-limb pairs; min_distance = the certified minimum clearance (surface to
// surface) over the same pairs; synthesis_ms = the whole motion (every step), median of 5 runs.
// A run stops 20 frames after both the six rings are passed and the cloth's script has ended
// (frame 700), or after kMaxFrames (1200) frames: then the stalled rings and their writhes are
// printed. For comparison, the same shirt motion is also played against the body frozen at its
// rest pose (the cloth alone): the largest writhe of every ring and the swept contacts.
//
// Last line: RESULT shirt rings=6 passed=.. contacts=.. min_distance=.. synthesis_ms=..
//            frames=.. min_writhe_at_switch=.. frozen_passed=.. frozen_contacts=..
// Exit code 0 only if passed == 6 and contacts == 0.

#include <algorithm>
#include <cstdio>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/shirt_scene.hpp"
#include "common/sidecar.hpp"
#include "common/timing.hpp"
#include "topocoords/distance.hpp"
#include "topocoords/writhe.hpp"

namespace {

namespace ex = topocoords_examples;
namespace sh = topocoords_examples::shirt;

/// One run of the scene: the recorded motion and what the sequences did.
struct Run {
  ex::Motion motion;
  std::unique_ptr<sh::Scene> scene;
  std::vector<long> table_frames;  // frames of the table's rows
  std::vector<std::vector<double>> table_writhe;
  std::vector<double> table_min_distance;
  std::vector<std::string> table_note;
};

const char* kRingName[sh::kRings] = {"left armhole", "left cuff", "right armhole", "right cuff", "hem", "collar"};

/// The table's row of frame f (limbs and rings P, the sequences' writhes of that frame).
void add_row(Run& run, long f, const std::vector<Eigen::Matrix3Xd>& P, std::string note) {
  const sh::Scene& s = *run.scene;
  std::vector<double> w;
  for (std::size_t l = 0; l < sh::kLimbs; ++l)
    for (std::size_t k = 0; k < 2; ++k)
      w.push_back(topocoords::writhe(P[l], P[sh::kLimbs + 2 * l + k]));
  double dmin = std::numeric_limits<double>::infinity();
  for (std::size_t l = 0; l < sh::kLimbs; ++l)
    for (std::size_t k = 0; k < sh::kRings; ++k)
      dmin = std::min(dmin, topocoords::chain_distance(P[l], P[sh::kLimbs + k]) - sh::radii()[l]);
  for (std::size_t l = 0; l < sh::kLimbs; ++l) {
    const auto& sq = s.seq[l];
    if (sq.passed() > 0 && sq.switch_frame().back() == f)
      note += std::string(note.empty() ? "" : ", ") + kRingName[2 * l + sq.passed() - 1] + " passed";
  }
  run.table_frames.push_back(f);
  run.table_writhe.push_back(w);
  run.table_min_distance.push_back(dmin);
  run.table_note.push_back(note);
}

/// The scene from frame 0 until the six rings are passed and the cloth's script has ended (plus
/// 20 frames), or kMaxFrames; table: rows every 50 frames, at the switches and at the end.
Run run_scene(bool table) {
  Run run;
  run.scene = std::make_unique<sh::Scene>();
  sh::Scene& s = *run.scene;
  long stop = sh::kMaxFrames;
  while (s.frame < stop) {
    const auto P = s.current_points();
    run.motion.add_frame(P);
    const long f = s.frame;
    const int switched = s.advance();
    if (table && (f % 50 == 0 || switched > 0)) add_row(run, f, P, "");
    if (s.done() && stop == sh::kMaxFrames) stop = std::min<long>(stop, std::max<long>(s.frame, sh::kScriptEnd) + 20);
  }
  const auto P = s.current_points();
  run.motion.add_frame(P);
  if (table) add_row(run, s.frame, P, s.done() ? "end" : "stopped: kMaxFrames");
  return run;
}

/// The same shirt motion with the body frozen at its rest pose: what the cloth's script alone
/// does to the writhes (their largest value over the motion) and how often it runs into a limb.
struct Frozen {
  std::vector<double> max_writhe;
  int contacts = 0;
};
Frozen run_frozen(const std::vector<std::pair<std::size_t, std::size_t>>& pairs) {
  sh::Scene s;
  ex::Motion m;
  Frozen fr;
  fr.max_writhe.assign(sh::kRings, -1e300);
  for (long f = 0; f <= sh::kScriptEnd + 20; ++f) {
    s.frame = f;
    const auto P = s.current_points();
    for (std::size_t k = 0; k < sh::kRings; ++k)
      fr.max_writhe[k] = std::max(fr.max_writhe[k], topocoords::writhe(P[sh::limb_of_ring(k)], P[sh::kLimbs + k]));
    m.add_frame(P);
  }
  fr.contacts = m.count_contacts(pairs, sh::radii());
  return fr;
}

std::vector<std::pair<std::size_t, std::size_t>> measured_pairs() {
  std::vector<std::pair<std::size_t, std::size_t>> p;
  for (std::size_t l = 0; l < sh::kLimbs; ++l)
    for (std::size_t k = 0; k < sh::kRings; ++k) p.emplace_back(l, sh::kLimbs + k);
  p.emplace_back(0, 1);
  p.emplace_back(0, 2);
  p.emplace_back(1, 2);
  return p;
}

}  // namespace

int main(int argc, char** argv) {
  const ex::Options opt = ex::parse_options(argc, argv, "[--frames PATH] [--svg PATH] [--quiet]");
  if (opt.help) return 0;
  if (!opt.ok) return 2;

  // ---- the motion, timed: median of 5 runs (the first one records the table) ----
  Run run;
  const double synthesis_ms = ex::median_wall_ms(5, [&](int r) {
    Run one = run_scene(r == 0 && !opt.quiet);
    if (r == 0) run = std::move(one);
  });
  const sh::Scene& s = *run.scene;
  const ex::Motion& m = run.motion;

  // ---- measurements ----
  const auto pairs = measured_pairs();
  const std::vector<double> radii = sh::radii();
  const int contacts = m.count_contacts(pairs, radii);
  const double min_distance = m.min_swept_clearance(pairs, radii);
  const std::size_t passed = s.passed();
  double min_switch = passed > 0 ? std::numeric_limits<double>::infinity() : 0.0;
  for (const auto& sq : s.seq)
    for (double w : sq.switch_writhe()) min_switch = std::min(min_switch, w);
  const Frozen frozen = run_frozen(pairs);
  std::size_t frozen_passed = 0;
  for (std::size_t k = 0; k < sh::kRings; ++k)
    if (frozen.max_writhe[k] >= s.seq[sh::limb_of_ring(k)].settings().threshold) ++frozen_passed;

  if (!opt.quiet) {
    std::printf("shirt: Fig. 2d / 14 right of Ho & Komura 2009 (the humanoid, 42 DOF; limbs: left arm, right arm, "
                "head path; six rings of a moving shirt)\n\n");
    std::printf("%6s %8s %8s %8s %8s %8s %8s %9s  %s\n", "frame", "L hole", "L cuff", "R hole", "R cuff", "hem",
                "collar", "min_gap", "");
    for (std::size_t i = 0; i < run.table_frames.size(); ++i) {
      std::printf("%6ld", run.table_frames[i]);
      for (double w : run.table_writhe[i]) std::printf(" %+8.4f", w);
      std::printf(" %9.4f  %s\n", run.table_min_distance[i], run.table_note[i].c_str());
    }
    std::printf("\n%-14s %-10s %8s %10s\n", "ring", "limb", "frame", "writhe");
    for (std::size_t l = 0; l < sh::kLimbs; ++l) {
      const auto& sq = s.seq[l];
      for (std::size_t k = 0; k < 2; ++k) {
        if (k < sq.passed())
          std::printf("%-14s %-10s %8ld %10.4f\n", kRingName[2 * l + k], sh::chain_names()[l].c_str(),
                      sq.switch_frame()[k], sq.switch_writhe()[k]);
        else
          std::printf("%-14s %-10s %8s %10.4f  (stalled: not passed)\n", kRingName[2 * l + k],
                      sh::chain_names()[l].c_str(), "-", sq.writhe(k));
      }
    }
    std::printf("\n%zu frames; %d steps not Solved (%d of them StartsInContact: a ring moved into a limb's padded "
                "capsule, which the step pushes back out), %d shortened by the certification, %d backtracks\n",
                m.frames(), s.not_solved, s.starts_in_contact, s.shortened, s.backtracks);
    std::printf("swept contacts %d (18 limb-ring pairs, 3 limb-limb pairs); min clearance (swept, certified) "
                "%.4f m; synthesis %.1f ms (median of 5)\n", contacts, min_distance, synthesis_ms);
    std::printf("\nthe same shirt motion with the body frozen at its rest pose (the cloth alone): largest writhe\n");
    for (std::size_t k = 0; k < sh::kRings; ++k)
      std::printf("  %-14s %+.4f%s\n", kRingName[k], frozen.max_writhe[k],
                  frozen.max_writhe[k] >= s.seq[sh::limb_of_ring(k)].settings().threshold ? "  (reaches the threshold)" : "");
    std::printf("  %zu of 6 rings reach their threshold; swept contacts %d\n", frozen_passed, frozen.contacts);
  }
  if (!opt.frames_path.empty()) {
    std::vector<std::pair<std::size_t, std::size_t>> tracked;
    for (std::size_t k = 0; k < sh::kRings; ++k) tracked.emplace_back(sh::limb_of_ring(k), sh::kLimbs + k);
    ex::SidecarInfo info = ex::sidecar_for(m, "shirt: putting on a shirt (six moving rings)", sh::chain_names(),
                                           tracked, {false, false, false, true, true, true, true, true, true});
    info.radii = radii;
    if (!ex::write_motion(opt.frames_path, m, info)) return 1;
    if (!opt.quiet) std::printf("wrote %s (and its .json)\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "shirt: a character putting on a shirt (Ho & Komura 2009, Fig. 2d / 14 right)";
    char sub[200];
    std::snprintf(sub, sizeof sub, "six moving rings; both arms and the head pass through theirs (LoopSequence, "
                  "eq. (10)); %zu of 6 passed, %d contacts", passed, contacts);
    so.subtitle = sub;
    const std::size_t last = m.frames() - 1;
    // the start, the armholes and the cuffs passed, the shirt's body lifted in front of the face,
    // coming down over the head, the end
    auto at = [&](std::size_t l, std::size_t k) {
      return k < s.seq[l].passed() ? static_cast<std::size_t>(s.seq[l].switch_frame()[k]) : last;
    };
    so.row_frames = {{0, at(0, 0), at(0, 1), 470, 610, last}};
    so.panel = 200;
    so.trail = 1;  // one faint frame between snapshots (the rings make every frame heavy)
    so.row_titles = {"topology-space control: the sleeves pulled up the arms, the shirt's body over the head"};
    so.chain_names = sh::chain_names();
    so.view = ex::view_from(25, -60);  // from the front left, a little above: the arms in their length, the rings open
    if (!ex::svg_motions({&m}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }
  const bool ok = passed == 6 && contacts == 0;
  std::printf("RESULT shirt rings=6 passed=%zu contacts=%d min_distance=%.4f synthesis_ms=%.1f frames=%zu "
              "min_writhe_at_switch=%.4f frozen_passed=%zu frozen_contacts=%d\n",
              passed, contacts, min_distance, synthesis_ms, m.frames(), min_switch, frozen_passed, frozen.contacts);
  return ok ? 0 : 1;
}
